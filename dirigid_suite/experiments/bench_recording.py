"""Recording overhead per control step: a rope task and a 20 x 20 cloth, with and without Rerun.

For each case, the same steps are run from the same seed plain and recorded to an ``.rrd`` file,
alternately ``repeats`` times. Reported per step [ms]: the median of the plain step (controller +
simulation), the median of the recorded step (each the smallest over the repeats: on a shared
machine the smallest is the least disturbed), their difference (what recording costs the loop,
Rerun's writer thread included; the goal applies to it), and the median and mean of the
:class:`~dirigid_suite.recording.Recorder`'s call alone (the mean includes the batches sent every 20
steps). Goals: <= 1 ms for the rope, <= 3 ms for the 20 x 20 cloth. The command line is
``tools/bench_recording.py``.
"""

from __future__ import annotations

import dataclasses
import pathlib
import tempfile

import numpy as np

import controllers
import dirigid_suite
from dirigid_suite import cloth, parts
from dirigid_suite.experiments import progress
from dirigid_suite.experiments.instruments import StepClock, Watched
from dirigid_suite.experiments.io import write_json
from dirigid_suite.recording import Recorder
from dirigid_suite.rollout import run_episode
from dirigid_suite.spec import ObjectSpec

GOALS_MS = {"rope.wrapping_cylinder": 1.0, "cloth 20x20 pull_turn": 3.0}


def cloth_20x20_spec():
    """``cloth.pull_turn`` with a 0.475 x 0.475 m cloth of 20 x 20 points (the 2.5 cm spacing)."""
    base = cloth.pull_turn()
    obj = ObjectSpec("cloth", size=(0.475, 0.475), count=(20, 20), center=base.object.center)
    grippers = (
        parts.cloth_corner_gripper("left", obj, (0.2375, -0.2375)),
        parts.cloth_corner_gripper("right", obj, (0.2375, 0.2375)),
    )
    return dataclasses.replace(base, name="cloth.pull_turn_20x20", object=obj, grippers=grippers)


def cases():
    """``(name, make_env, controller)`` of each case."""
    yield "rope.wrapping_cylinder", lambda: dirigid_suite.load("rope", "wrapping_cylinder",
                                                               task_kwargs={"random": 0}), "zero"
    yield "cloth 20x20 pull_turn", lambda: dirigid_suite.load_scene(cloth_20x20_spec(), random=0), "scripted"


def step_times(make_env, controller: str, steps: int, rrd_path=None) -> tuple[np.ndarray, np.ndarray]:
    """Per-step wall times [s] of the whole step and of the recorder's call alone (zeros when not
    recording). The recorder observes between two clocks; its first call also logs the reset state."""
    env = make_env()
    ctrl = controllers.make(controller)
    clock = StepClock()
    watched = Watched(ctrl, on_reset=clock.start)
    if rrd_path is None:
        run_episode(env, watched, steps=steps, observers=(clock,))
        return clock.wall, np.zeros(len(clock.wall))
    logged = StepClock()  # its stamps: when the recorder's call began
    with Recorder(rrd_path, env, ctrl) as recorder:
        run_episode(env, watched, steps=steps, observers=(logged, recorder, clock))
    return clock.wall, np.asarray(clock.stamps) - np.asarray(logged.stamps)


def bench_case(name: str, make_env, controller: str, steps: int, repeats: int, rrd: pathlib.Path) -> dict:
    """One case's record: plain and recorded runs alternately, ``repeats`` of each."""
    plain, recorded, logging = [], [], []
    for _ in range(max(repeats, 1)):
        plain.append(np.median(step_times(make_env, controller, steps)[0]))
        total, log_times = step_times(make_env, controller, steps, rrd_path=rrd)
        recorded.append(np.median(total))
        logging.append(log_times)
    logging = np.concatenate(logging)
    return {
        "case": name,
        "points": int(make_env().task.scene.num_points),
        "steps": steps,
        "repeats": len(plain),
        "plain_step_ms": 1e3 * float(min(plain)),
        "recorded_step_ms": 1e3 * float(min(recorded)),
        "overhead_ms": 1e3 * float(min(recorded) - min(plain)),
        "log_step_ms": 1e3 * float(np.median(logging)),
        "log_step_mean_ms": 1e3 * float(np.mean(logging)),
        "file_kb_per_step": rrd.stat().st_size / 1024 / (steps + 1),
        "goal_ms": GOALS_MS[name],
    }


def bench_recording(out_dir, steps: int = 200, repeats: int = 3) -> dict:
    """One row per case of :func:`cases` (recordings in a temporary folder) into
    ``out_dir/bench_recording.json``: ``{"steps": steps, "cases": rows}``."""
    with tempfile.TemporaryDirectory() as tmp:
        rows = [bench_case(name, make_env, ctrl, steps, repeats, pathlib.Path(tmp) / "bench.rrd")
                for name, make_env, ctrl in progress.each(cases(), "bench_recording", "case", lambda c: c[0])]
    out = pathlib.Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    return write_json({"steps": steps, "cases": rows}, out / "bench_recording.json")


def bench_recording_table(data: dict) -> str:
    """One line per case of :func:`bench_recording`'s result, against its goal."""
    header = f"{'case':<24} {'P':>4} {'plain':>8} {'recorded':>9} {'overhead':>9} {'log_step':>9} " \
             f"{'mean':>7} {'kB/step':>8} {'goal':>5}"
    lines = [header, "-" * len(header)]
    for r in data["cases"]:
        ok = "ok" if max(r["overhead_ms"], r["log_step_mean_ms"]) <= r["goal_ms"] else "OVER"
        lines.append(f"{r['case']:<24} {r['points']:>4} {r['plain_step_ms']:>8.3f} {r['recorded_step_ms']:>9.3f} "
                     f"{r['overhead_ms']:>9.3f} {r['log_step_ms']:>9.3f} {r['log_step_mean_ms']:>7.3f} "
                     f"{r['file_kb_per_step']:>8.1f} {r['goal_ms']:>4.0f}  {ok}")
    lines.append("(per step, ms; overhead = median recorded - median plain step; log_step = median of the "
                 "recorder call alone, mean = its mean, batches included)")
    return "\n".join(lines)
