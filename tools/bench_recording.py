"""Recording overhead per control step: a rope task and a 20 x 20 cloth, with and without Rerun.

    python tools/bench_recording.py --out bench/ [--steps 200]

For each case, the same steps are run from the same seed plain and recorded to an ``.rrd`` file,
alternately ``--repeats`` times. Reported per step [ms]: the median of the plain step (controller +
simulation), the median of the recorded step (each the smallest over the repeats: on a shared
machine the smallest is the least disturbed), their difference (what recording costs the loop,
Rerun's writer thread included; the goal applies to it), and the median and mean of
``Recorder.log_step`` alone (the mean includes the batches sent every 20 steps). Goals: <= 1 ms for
the rope, <= 3 ms for the 20 x 20 cloth. Prints a table and writes ``bench_recording.json``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import pathlib
import tempfile
import time

# One BLAS thread (as in bench_sim): on a shared machine a woken second BLAS thread would measure the
# scheduler rather than the recording.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

import controllers  # noqa: E402
import dirigid_suite  # noqa: E402
from dirigid_suite import cloth, scene_parts  # noqa: E402
from dirigid_suite.spec import ObjectSpec  # noqa: E402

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
    parser.add_argument("--repeats", type=int, default=3, help="plain and recorded runs per case")
    args = parser.parse_args(argv)
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for name, make_env, ctrl in _cases():
            rrd = pathlib.Path(tmp) / "bench.rrd"
            plain, recorded, logging = [], [], []
            for _ in range(max(args.repeats, 1)):
                plain.append(np.median(_run(make_env, ctrl, args.steps)[0]))
                total, log_times = _run(make_env, ctrl, args.steps, rrd_path=rrd)
                recorded.append(np.median(total))
                logging.append(log_times)
            logging = np.concatenate(logging)
            rows.append({
                "case": name,
                "points": int(make_env().task.scene.num_points),
                "steps": args.steps,
                "repeats": len(plain),
                "plain_step_ms": 1e3 * float(min(plain)),
                "recorded_step_ms": 1e3 * float(min(recorded)),
                "overhead_ms": 1e3 * float(min(recorded) - min(plain)),
                "log_step_ms": 1e3 * float(np.median(logging)),
                "log_step_mean_ms": 1e3 * float(np.mean(logging)),
                "file_kb_per_step": rrd.stat().st_size / 1024 / (args.steps + 1),
                "goal_ms": GOALS_MS[name],
            })
    header = f"{'case':<24} {'P':>4} {'plain':>8} {'recorded':>9} {'overhead':>9} {'log_step':>9} " \
             f"{'mean':>7} {'kB/step':>8} {'goal':>5}"
    print(header + "\n" + "-" * len(header))
    for r in rows:
        ok = "ok" if max(r["overhead_ms"], r["log_step_mean_ms"]) <= r["goal_ms"] else "OVER"
        print(f"{r['case']:<24} {r['points']:>4} {r['plain_step_ms']:>8.3f} {r['recorded_step_ms']:>9.3f} "
              f"{r['overhead_ms']:>9.3f} {r['log_step_ms']:>9.3f} {r['log_step_mean_ms']:>7.3f} "
              f"{r['file_kb_per_step']:>8.1f} "
              f"{r['goal_ms']:>4.0f}  {ok}")
    print("(per step, ms; overhead = median recorded - median plain step; log_step = median of the "
          "recorder call alone, mean = its mean, batches included)")
    (out / "bench_recording.json").write_text(json.dumps({"steps": args.steps, "cases": rows}, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
