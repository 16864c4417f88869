"""Simulation speed of every task: wall time per control step, real-time factor, reset time.

Single process. Per task and gripper mode (``floating``; ``iiwa`` when the task supports it), the
environment is reset and stepped ``--steps`` times with a small random action; a mode that is not
available is listed with the reason instead.

    python tools/bench_sim.py --out results/bench [--steps N] [--seed S]

Real-time factor = control period / wall time per control step. Goals for the record: rope >= 20x
real time, cloth >= 1x.
"""

from __future__ import annotations

import argparse
import os
import pathlib
import sys
import time

# One BLAS thread (as in bench_models): the task's observations use small products, and on a
# shared machine a woken second BLAS thread measures the scheduler rather than the simulation.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402
from bench_io import write_results  # noqa: E402  (tools/ is the script's own folder)

import dirigid_suite  # noqa: E402

GRIPPER_MODES = ("floating", "iiwa")
GOALS = {"rope": 20.0, "cloth": 1.0}  # real-time factor to reach, per object kind
ACTION_SCALE = 0.2  # std of each action component, as a fraction of the task's d_max
PART_STEPS = 50  # further steps on which physics and observations are timed apart


def load_env(domain: str, task: str, gripper: str, seed: int):
    """The environment, or the reason it is not available (a string) for this gripper mode."""
    kwargs = {"random": seed, "gripper": gripper, "time_limit_steps": 10**9, "terminate_on_tear": False}
    try:
        return dirigid_suite.load(domain, task, task_kwargs=kwargs)
    except NotImplementedError as exc:
        return f"not implemented: {exc}"
    except ModuleNotFoundError as exc:
        if gripper == "floating" or not (exc.name or "").startswith("dirigid_suite"):
            raise
        return f"not available: {exc}"


def small_action(rng: np.random.Generator, scene) -> np.ndarray:
    """``(6G,)`` random command, each component of std ``ACTION_SCALE * d_max`` [m, rad]."""
    return rng.normal(0.0, ACTION_SCALE * scene.d_max, size=scene.action_size)


def time_steps(env, steps: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """``(steps,)`` wall and CPU (this process) times [s] of ``env.step`` with small random actions
    (std ``ACTION_SCALE * d_max`` per component); an episode that ends is reset, untimed.

    On a shared machine the CPU time shows what the step costs when it has a core to itself."""
    wall, cpu = np.empty(steps), np.empty(steps)
    for k in range(steps):
        action = small_action(rng, env.task.scene)
        t0, c0 = time.perf_counter(), time.process_time()
        ts = env.step(action)
        wall[k], cpu[k] = time.perf_counter() - t0, time.process_time() - c0
        if ts.last():
            env.reset()
    return wall, cpu


def time_parts(env, steps: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """``(steps,)`` wall times [s] of the physics of a control step (``task.step_physics``) and of
    the observations after it (``task.get_observation``), timed separately on further steps."""
    task, physics = env.task, env.physics
    phys, obs = np.empty(steps), np.empty(steps)
    for k in range(steps):
        action = task.validate_action(small_action(rng, task.scene))
        t0 = time.perf_counter()
        task.step_physics(physics, action)
        t1 = time.perf_counter()
        task.get_observation(physics)
        phys[k], obs[k] = t1 - t0, time.perf_counter() - t1
    return phys, obs


def bench(domain: str, task: str, gripper: str, steps: int, seed: int) -> dict:
    """Timing record of one task and gripper mode (``{"skipped": reason}`` if unavailable)."""
    built = time.perf_counter()
    env = load_env(domain, task, gripper, seed)
    if isinstance(env, str):
        return {"skipped": env}
    build_s = time.perf_counter() - built
    t0 = time.perf_counter()
    env.reset()
    reset_s = time.perf_counter() - t0
    rng = np.random.default_rng(seed)
    wall, cpu = time_steps(env, steps, rng)
    phys, obs = time_parts(env, min(steps, PART_STEPS), rng)
    dt = env.control_timestep
    median, mean = float(np.median(wall)), float(np.mean(wall))
    return {
        "kind": env.task.scene.kind,
        "num_points": env.task.scene.num_points,
        "control_dt_s": dt,
        "physics_substeps": env.task.substeps,
        "steps": steps,
        "build_s": build_s,
        "reset_s": reset_s,
        "step_median_ms": 1e3 * median,
        "step_mean_ms": 1e3 * mean,
        "step_p90_ms": 1e3 * float(np.percentile(wall, 90)),
        "step_cpu_median_ms": 1e3 * float(np.median(cpu)),
        "rtf_cpu_median": dt / float(np.median(cpu)),
        "physics_median_ms": 1e3 * float(np.median(phys)),
        "observation_median_ms": 1e3 * float(np.median(obs)),
        "rtf_median": dt / median,
        "rtf_physics_only": dt / float(np.median(phys)),
        "rtf_mean": dt / mean,
        "goal_rtf": GOALS[env.task.scene.kind],
        "meets_goal": bool(dt / median >= GOALS[env.task.scene.kind]),
    }


def table(results: dict) -> str:
    """One row per task and gripper mode."""
    head = (f"{'task':<29} {'gripper':<8} {'P':>4} {'reset s':>8} {'median ms':>10} {'mean ms':>8} "
            f"{'RTF med':>8} {'RTF mean':>8} {'goal':>5} {'RTF cpu':>8} {'phys ms':>8} {'obs ms':>7} "
            f"{'RTF phys':>8}")
    lines = ["wall time per control step (single process); RTF = control dt / wall time (RTF cpu: on the "
             "process's CPU time); phys / obs: the physics and the observations of a step, timed apart",
             head, "-" * len(head)]
    for task, modes in results.items():
        for mode, r in modes.items():
            if "skipped" in r:
                lines.append(f"{task:<29} {mode:<8} skipped ({r['skipped']})")
                continue
            ok = "ok" if r["meets_goal"] else "MISS"
            lines.append(
                f"{task:<29} {mode:<8} {r['num_points']:>4} {r['reset_s']:8.2f} {r['step_median_ms']:10.2f} "
                f"{r['step_mean_ms']:8.2f} {r['rtf_median']:8.2f} {r['rtf_mean']:8.2f} "
                f"{ok:>5} {r['rtf_cpu_median']:8.2f} {r['physics_median_ms']:8.2f} {r['observation_median_ms']:7.2f} "
                f"{r['rtf_physics_only']:8.2f}"
            )
    lines.append("goal: rope >= 20x real time, cloth >= 1x (on the median)")
    return "\n".join(lines)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", required=True, type=pathlib.Path, help="output folder (created)")
    parser.add_argument("--steps", type=int, default=200, help="timed control steps per task (default 200)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--grippers", nargs="+", choices=GRIPPER_MODES, default=list(GRIPPER_MODES))
    return parser


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    if args.steps < 1:
        raise SystemExit("--steps must be >= 1")
    args.out.mkdir(parents=True, exist_ok=True)
    results: dict[str, dict] = {}
    for domain, task in dirigid_suite.ALL_TASKS:
        name = f"{domain}.{task}"
        results[name] = {}
        for mode in args.grippers:
            sys.stderr.write(f"bench_sim: {name} ({mode}) ...\n")
            results[name][mode] = bench(domain, task, mode, args.steps, args.seed)
    meta = {"steps": args.steps, "seed": args.seed, "action_std_fraction_of_d_max": ACTION_SCALE,
            "goals_rtf": GOALS}
    write_results(args.out, "bench_sim.json", meta, results, table(results))
    return 0


if __name__ == "__main__":
    sys.exit(main())
