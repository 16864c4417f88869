"""Recording overhead per control step: a rope task and a 20 x 20 cloth, with and without Rerun.

    python tools/bench_recording.py --out bench/ [--steps 200]

For each case, the same steps are run twice from the same seed: once plain, once recorded to an
``.rrd`` file. Reported per step [ms]: the median of the plain step (controller + simulation), the
median of the recorded step, their difference (what recording costs the loop, background writer
thread included), and the median of ``Recorder.log_step`` alone. Goals: <= 1 ms for the rope,
<= 3 ms for the 20 x 20 cloth. Prints a table and writes ``bench_recording.json`` into ``--out``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import pathlib
import tempfile
import time

import numpy as np

import controllers
import dirigid_suite
from dirigid_suite import cloth, scene_parts
from dirigid_suite.spec import ObjectSpec

GOALS_MS = {"rope.wrapping_cylinder": 1.0, "cloth 20x20 pull_turn": 3.0}


def cloth_20x20_spec():
    """``cloth.pull_turn`` with a 0.475 x 0.475 m cloth of 20 x 20 points (the 2.5 cm spacing)."""
    base = cloth.pull_turn_scene()
    obj = ObjectSpec("cloth", size=(0.475, 0.475), count=(20, 20), center=base.object.center)
    grippers = (
        scene_parts.cloth_corner_gripper("left", obj, (0.2375, -0.2375)),
        scene_parts.cloth_corner_gripper("right", obj, (0.2375, 0.2375)),
    )
    return dataclasses.replace(base, name="cloth.pull_turn_20x20", object=obj, grippers=grippers)


def _cases():
    yield "rope.wrapping_cylinder", lambda: dirigid_suite.load("rope", "wrapping_cylinder",
                                                               task_kwargs={"random": 0}), "zero"
    yield "cloth 20x20 pull_turn", lambda: dirigid_suite.load_scene(cloth_20x20_spec(), random=0), "scripted"


def _run(make_env, controller: str, steps: int, rrd_path=None) -> tuple[np.ndarray, np.ndarray]:
    """Per-step wall times [s] of the whole step and of the recorder call alone."""
    env = make_env()
    ctrl = controllers.make(controller)
    recorder = None
    if rrd_path is not None:
        from dirigid_suite.recording import Recorder

        recorder = Recorder(rrd_path, env, ctrl)
    ts = env.reset()
    ctrl.reset(env.task.scene)
    if recorder is not None:
        recorder.log_step(0, ts.observation, None, ctrl)
    total, logging = [], []
    try:
        for k in range(steps):
            t0 = time.perf_counter()
            before = ts.observation
            action = ctrl(before)
            ts = env.step(action)
            t1 = time.perf_counter()
            if recorder is not None:
                recorder.log_step(k + 1, ts.observation, action, ctrl, before=before)
            t2 = time.perf_counter()
            total.append(t2 - t0)
            logging.append(t2 - t1)
            if ts.last():
                break
    finally:
        if recorder is not None:
            recorder.close()
    return np.asarray(total), np.asarray(logging)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="bench", help="output folder for bench_recording.json")
    parser.add_argument("--steps", type=int, default=200, help="control steps per run")
    args = parser.parse_args(argv)
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for name, make_env, ctrl in _cases():
            plain, _ = _run(make_env, ctrl, args.steps)
            rrd = pathlib.Path(tmp) / "bench.rrd"
            recorded, logging = _run(make_env, ctrl, args.steps, rrd_path=rrd)
            rows.append({
                "case": name,
                "points": int(make_env().task.scene.num_points),
                "steps": int(len(recorded)),
                "plain_step_ms": 1e3 * float(np.median(plain)),
                "recorded_step_ms": 1e3 * float(np.median(recorded)),
                "overhead_ms": 1e3 * float(np.median(recorded) - np.median(plain)),
                "log_step_ms": 1e3 * float(np.median(logging)),
                "file_kb_per_step": rrd.stat().st_size / 1024 / max(len(recorded), 1),
                "goal_ms": GOALS_MS[name],
            })
    header = f"{'case':<24} {'P':>4} {'plain':>8} {'recorded':>9} {'overhead':>9} {'log_step':>9} " \
             f"{'kB/step':>8} {'goal':>5}"
    print(header + "\n" + "-" * len(header))
    for r in rows:
        ok = "ok" if r["log_step_ms"] <= r["goal_ms"] else "OVER"
        print(f"{r['case']:<24} {r['points']:>4} {r['plain_step_ms']:>8.3f} {r['recorded_step_ms']:>9.3f} "
              f"{r['overhead_ms']:>9.3f} {r['log_step_ms']:>9.3f} {r['file_kb_per_step']:>8.1f} "
              f"{r['goal_ms']:>4.0f}  {ok}")
    print("(per step, ms; overhead = median recorded - median plain; log_step = the recorder call alone)")
    (out / "bench_recording.json").write_text(json.dumps({"steps": args.steps, "cases": rows}, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
