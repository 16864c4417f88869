"""Simulation speed: wall time per control step, real-time factor and reset time of every task.

:func:`bench` is ``dirigid bench`` (the ``zero`` controller, a few numbers per task);
:func:`bench_sim` is ``tools/bench_sim.py`` (small random commands, both gripper modes, median,
mean, p90 and CPU time of a step, its physics and observations timed apart, against the goals).
Both time episodes of :func:`~dirigid_suite.rollout.run_episode` with a
:class:`~dirigid_suite.experiments.instruments.StepClock`: a step's time is the controller call,
the simulation with its observations and the loop's per-step metrics (under 0.1 ms).

Real-time factor = control period / wall time per control step.
"""

from __future__ import annotations

import dataclasses
import pathlib
import time
from collections.abc import Sequence

import numpy as np

import controllers
import dirigid_suite
from dirigid_suite.experiments import progress
from dirigid_suite.experiments.compare import split_task
from dirigid_suite.experiments.instruments import StepClock, Watched
from dirigid_suite.experiments.io import machine_state, write_json
from dirigid_suite.rollout import run_episode

GRIPPER_MODES = ("floating", "iiwa")
GOALS = {"rope": 20.0, "cloth": 1.0}  # real-time factor to reach, per object kind
ACTION_SCALE = 0.2  # std of each action component, as a fraction of the task's d_max
PART_STEPS = 50  # further steps on which physics and observations are timed apart


@dataclasses.dataclass(frozen=True)
class StepTimes:
    """Times of the steps of one or more episodes on one environment."""

    reset_s: float  # the first episode's reset: the environment's and the controller's [s]
    wall: np.ndarray  # (T,) wall time of each step [s]
    cpu: np.ndarray  # (T,) CPU time of this process in each step [s]


def time_steps(env, controller, steps: int, label: str) -> StepTimes:
    """``steps`` timed steps of ``controller`` on ``env``: episodes of ``run_episode`` one after the
    other until that many steps ran (an episode that ends is followed by another; resets untimed)."""
    wall, cpu, reset_s = [], [], None
    with progress.steps(steps, label) as bar:
        while len(wall) < steps:
            clock = StepClock()
            before_reset = time.perf_counter()
            run_episode(env, Watched(controller, on_reset=clock.start), steps=steps - len(wall),
                        observers=(clock, bar))
            reset_s = clock.started - before_reset if reset_s is None else reset_s
            wall += clock.wall.tolist()
            cpu += clock.cpu.tolist()
    return StepTimes(reset_s, np.asarray(wall), np.asarray(cpu))


def load_untimed(domain: str, task: str, seed: int, gripper: str = "floating"):
    """The task without a time limit or a tear's end: a timing runs as many steps as asked."""
    return dirigid_suite.load(domain, task, task_kwargs={"random": seed, "gripper": gripper,
                                                         "time_limit_steps": 10**9, "terminate_on_tear": False})


# -- dirigid bench ------------------------------------------------------------------------------------


def bench(tasks: Sequence[str], steps: int = 100, seed: int = 0) -> list[dict]:
    """Wall time of ``steps`` control steps of each task with the ``zero`` controller.

    Returns rows with ``reset_s``, ``step_ms`` (controller + simulation + observation),
    ``steps_per_s`` and ``realtime_factor`` (control period / wall time per step).
    """
    rows = []
    for task_id in progress.each(tasks, "bench", "task"):
        env = load_untimed(*split_task(task_id), seed)
        times = time_steps(env, controllers.make("zero"), steps, task_id)
        per_step = float(np.mean(times.wall))
        rows.append({"task": task_id, "points": env.task.scene.num_points, "steps": steps,
                     "reset_s": times.reset_s, "step_ms": 1e3 * per_step, "steps_per_s": 1.0 / per_step,
                     "realtime_factor": env.task.scene.dt / per_step})
    return rows


# -- tools/bench_sim.py -------------------------------------------------------------------------------


class SmallRandom(controllers.Controller):
    """A random command every step, each component normal with std ``scale * d_max`` [m, rad]
    (the same sequence after every reset)."""

    @dataclasses.dataclass(frozen=True)
    class Config:
        scale: float = ACTION_SCALE
        seed: int = 0

    name = "small_random"

    def reset(self, scene) -> None:
        super().reset(scene)
        self.rng = np.random.default_rng(self.config.seed)

    def act(self, observation: dict) -> np.ndarray:
        return self.rng.normal(0.0, self.config.scale * self.scene.d_max, size=self.scene.action_size)


def load_mode(domain: str, task: str, gripper: str, seed: int):
    """The untimed-length environment, or the reason it is not available (a string) for this gripper mode."""
    try:
        return load_untimed(domain, task, seed, gripper)
    except NotImplementedError as exc:
        return f"not implemented: {exc}"
    except ModuleNotFoundError as exc:
        if gripper == "floating" or not (exc.name or "").startswith("dirigid_suite"):
            raise
        return f"not available: {exc}"


def time_parts(env, steps: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """``(steps,)`` wall times [s] of the physics of a control step (``task.step_physics``) and of
    the observations after it (``task.get_observation``), timed apart on further steps.

    Not an episode of ``run_episode``: it times the two halves of the environment's step, which the
    loop only calls together."""
    task, physics = env.task, env.physics
    phys, obs = np.empty(steps), np.empty(steps)
    for k in range(steps):
        action = task.validate_action(rng.normal(0.0, ACTION_SCALE * task.scene.d_max, size=task.scene.action_size))
        t0 = time.perf_counter()
        task.step_physics(physics, action)
        t1 = time.perf_counter()
        task.get_observation(physics)
        phys[k], obs[k] = t1 - t0, time.perf_counter() - t1
    return phys, obs


def bench_mode(domain: str, task: str, gripper: str, steps: int, seed: int) -> dict:
    """Timing record of one task and gripper mode (``{"skipped": reason}`` if unavailable)."""
    built = time.perf_counter()
    env = load_mode(domain, task, gripper, seed)
    if isinstance(env, str):
        return {"skipped": env}
    build_s = time.perf_counter() - built
    times = time_steps(env, SmallRandom(SmallRandom.Config(seed=seed)), steps, f"{domain}.{task} ({gripper})")
    phys, obs = time_parts(env, min(steps, PART_STEPS), np.random.default_rng(seed + 1))
    dt, kind = env.task.scene.dt, env.task.scene.kind
    median, mean = float(np.median(times.wall)), float(np.mean(times.wall))
    return {
        "kind": kind,
        "num_points": env.task.scene.num_points,
        "control_dt_s": dt,
        "physics_substeps": env.task.substeps,
        "steps": steps,
        "build_s": build_s,
        "reset_s": times.reset_s,
        "step_median_ms": 1e3 * median,
        "step_mean_ms": 1e3 * mean,
        "step_p90_ms": 1e3 * float(np.percentile(times.wall, 90)),
        "step_cpu_median_ms": 1e3 * float(np.median(times.cpu)),
        "rtf_cpu_median": dt / float(np.median(times.cpu)),
        "physics_median_ms": 1e3 * float(np.median(phys)),
        "observation_median_ms": 1e3 * float(np.median(obs)),
        "rtf_median": dt / median,
        "rtf_physics_only": dt / float(np.median(phys)),
        "rtf_mean": dt / mean,
        "goal_rtf": GOALS[kind],
        "meets_goal": bool(dt / median >= GOALS[kind]),
    }


def bench_sim(out_dir, steps: int = 200, seed: int = 0, grippers: Sequence[str] = GRIPPER_MODES) -> dict:
    """Every registered task in each gripper mode (:func:`bench_mode`) into ``out_dir/bench_sim.json``:
    ``{"config": what ran and the machine's state, "tasks": {task: {gripper mode: record}}}``."""
    results: dict[str, dict] = {}
    runs = [(domain, task, mode) for domain, task in dirigid_suite.ALL_TASKS for mode in grippers]
    for domain, task, mode in progress.each(runs, "bench_sim", label=lambda run: f"{run[0]}.{run[1]} ({run[2]})"):
        results.setdefault(f"{domain}.{task}", {})[mode] = bench_mode(domain, task, mode, steps, seed)
    config = {"steps": steps, "seed": seed, "action_std_fraction_of_d_max": ACTION_SCALE, "goals_rtf": GOALS}
    out = pathlib.Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    return write_json({"config": {**config, **machine_state()}, "tasks": results}, out / "bench_sim.json")


def bench_sim_table(data: dict) -> str:
    """One row per task and gripper mode of :func:`bench_sim`'s result."""
    head = (f"{'task':<29} {'gripper':<8} {'P':>4} {'reset s':>8} {'median ms':>10} {'mean ms':>8} "
            f"{'RTF med':>8} {'RTF mean':>8} {'goal':>5} {'RTF cpu':>8} {'phys ms':>8} {'obs ms':>7} "
            f"{'RTF phys':>8}")
    lines = ["wall time per control step (single process); RTF = control dt / wall time (RTF cpu: on the "
             "process's CPU time); phys / obs: the physics and the observations of a step, timed apart",
             head, "-" * len(head)]
    for task, modes in data["tasks"].items():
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
