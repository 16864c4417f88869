"""The hold experiment: is the object quasi-static when held taut against an obstacle, grippers still?

For each stretching task (``rope.wrapping_cylinder``, ``cloth.passing_single_pole``) and seed: drive
the object taut until gamma first exceeds gamma_s (at most ``drive_steps`` steps), then send zero
commands for ``hold_steps`` steps. Two drivers: ``"pull"``, both grippers moving together at 1 mm per
step toward the obstacle (rope: +y, across the cylinder; cloth: -x, past the pole), so the object
wraps on it and stretches; and ``"benchmark"``, the benchmark controller (up to 5 mm per step, so
the object may still swing when the grippers stop). Per step: gamma (Eq. 11),
the largest edge strain, the largest vertex speed, the deepest penetration. Acceptance (physical
fidelity): over the still steps gamma's range <= 0.01, the 95th-percentile vertex speed over the
last half <= 0.02 m/s, and no tear.
"""

from __future__ import annotations

import dataclasses
import pathlib

import numpy as np

import controllers
import dirigid_suite
from dirigid_suite.experiments import figures, progress
from dirigid_suite.experiments.instruments import Constant
from dirigid_suite.experiments.io import write_json
from dirigid_suite.rollout import run_episode

HOLD_TASKS = dirigid_suite.STRETCHING  # the stretching study's tasks: an object held taut against an obstacle
GAMMA_RANGE_GOAL = 0.01
SPEED_P95_GOAL = 0.02  # [m/s]
HOLD_STEPS = 100
# What the report says of the experiment (it is not in the paper).
NOTE = (f"Not in the paper: the object is driven taut against the obstacle, then held still for {HOLD_STEPS} "
        f"steps. Goal: gamma's range <= {GAMMA_RANGE_GOAL:g}, 95th-percentile vertex speed over the last "
        f"{HOLD_STEPS // 2} steps <= {SPEED_P95_GOAL:g} m/s, no tear.")


# Per task: the pull direction (world, unit) that wraps the object on its obstacle.
PULL_DIRECTIONS = {"rope.wrapping_cylinder": (0.0, 1.0, 0.0), "cloth.passing_single_pole": (-1.0, 0.0, 0.0)}
# [m per control step]: a quasi-static drive. At 2 mm per step the hanging part of the cloth is still
# swinging (period 0.76 s) when the grippers stop, at 0.3-0.5 m/s: settling that below 0.02 m/s
# within 0.5 s would need about 100 times real air drag.
PULL_SPEED = 0.001


class DriveThenHold(controllers.base.Controller):
    """``inner`` until gamma first exceeds gamma_s (or ``drive_steps`` pass), then no motion."""

    @dataclasses.dataclass(frozen=True)
    class Config:
        drive_steps: int = 300

    name = "drive_then_hold"

    def __init__(self, inner, drive_steps: int):
        super().__init__(self.Config(drive_steps))
        self.inner = inner

    def reset(self, scene) -> None:
        super().reset(scene)
        self.inner.reset(scene)
        self.steps = 0
        self.hold_start: int | None = None  # steps done when the hold began

    def act(self, observation: dict) -> np.ndarray:
        if self.hold_start is None and (float(observation["stretch_ratio"]) > self.scene.gamma_s
                                        or self.steps >= self.config.drive_steps):
            self.hold_start = self.steps
        self.steps += 1
        if self.hold_start is not None:
            return np.zeros(self.scene.action_size)
        action = self.inner(observation)
        self.last_info = self.inner.last_info
        return action


def hold_run(domain: str, task: str, seed: int, drive_steps: int = 300, hold_steps: int = HOLD_STEPS,
             gripper: str = "floating", driver: str = "pull") -> dict:
    """One drive-then-hold episode (``driver`` ``"pull"`` or ``"benchmark"``); per-step series over
    the hold and its summary."""
    env = dirigid_suite.load(domain, task, task_kwargs={"random": seed, "gripper": gripper,
                                                        "terminate_on_tear": False,
                                                        "time_limit_steps": drive_steps + hold_steps + 1})
    if driver == "pull":
        step = PULL_SPEED * np.asarray(PULL_DIRECTIONS[f"{domain}.{task}"])
        inner = Constant(Constant.Config((*step.tolist(), 0.0, 0.0, 0.0)))
    else:
        inner = controllers.make(driver)
    ctrl = DriveThenHold(inner, drive_steps)
    series = {"stretch_ratio": [], "max_edge_strain": [], "max_vertex_speed": [], "max_penetration": [],
              "torn": []}

    def observe(before, action, after, info):
        series["stretch_ratio"].append(float(after["stretch_ratio"]))
        series["max_edge_strain"].append(float(after["max_edge_strain"]))
        series["max_vertex_speed"].append(float(np.linalg.norm(after["velocities"], axis=1).max()))
        series["max_penetration"].append(float(after["max_penetration"]))
        series["torn"].append(bool(after["torn"]))

    # The hold starts at the latest after drive_steps; run that plus hold_steps.
    steps = drive_steps + hold_steps + 1
    with progress.steps(steps, f"{domain}.{task} seed {seed}") as bar:
        run_episode(env, ctrl, steps=steps, observers=(observe, bar))
    start = ctrl.hold_start if ctrl.hold_start is not None else drive_steps
    # series[k] is the state after k + 1 steps; the first still step's result is series[start].
    hold = {k: np.asarray(v[start:start + hold_steps]) for k, v in series.items()}
    half = hold["max_vertex_speed"][len(hold["max_vertex_speed"]) // 2:]
    summary = {
        "drive_steps": int(start), "reached_gamma_s": ctrl.hold_start is not None and start < drive_steps,
        "gamma_at_hold": float(hold["stretch_ratio"][0]),
        "gamma_range": float(np.ptp(hold["stretch_ratio"])),
        "max_edge_strain": float(hold["max_edge_strain"].max()),
        "speed_p95_last_half": float(np.percentile(half, 95)),
        "max_penetration": float(hold["max_penetration"].max()),
        "torn": bool(hold["torn"].any()),
    }
    summary["passes"] = (summary["gamma_range"] <= GAMMA_RANGE_GOAL and summary["speed_p95_last_half"]
                         <= SPEED_P95_GOAL and not summary["torn"])
    return {"summary": summary, "series": {k: v.tolist() for k, v in hold.items()}}


def hold_experiment(seeds=(0, 1, 2, 3, 4), tasks=HOLD_TASKS, drive_steps: int = 300,
                    hold_steps: int = HOLD_STEPS, gripper: str = "floating", driver: str = "pull") -> dict:
    """Every task x seed; ``{task: {seed: run}}``."""
    out = {}
    runs = [(domain, task, seed) for domain, task in tasks for seed in seeds]
    for domain, task, seed in progress.each(runs, "held taut", label=lambda run: f"{run[0]}.{run[1]} seed {run[2]}"):
        out.setdefault(f"{domain}.{task}", {})[str(seed)] = hold_run(domain, task, seed, drive_steps, hold_steps,
                                                                     gripper, driver)
    return out


def hold_table(results: dict) -> str:
    """One line per task and seed."""
    head = (f"{'task':<28} {'seed':>4} {'drive':>5} {'gamma0':>7} {'range':>7} {'strain':>7} "
            f"{'p95 m/s':>8} {'pen mm':>6} {'torn':>4} {'pass':>4}")
    lines = [head]
    for name, runs in results.items():
        for seed, run in runs.items():
            s = run["summary"]
            lines.append(f"{name:<28} {seed:>4} {s['drive_steps']:>5} {s['gamma_at_hold']:>7.4f} "
                         f"{s['gamma_range']:>7.4f} {s['max_edge_strain']:>7.4f} {s['speed_p95_last_half']:>8.4f} "
                         f"{1e3 * s['max_penetration']:>6.2f} {int(s['torn']):>4} {int(s['passes']):>4}")
    return "\n".join(lines)


def plot_hold(results: dict, path: pathlib.Path) -> None:
    """gamma, max edge strain and max vertex speed against hold time, one column per task."""
    fig, axes = figures.subplots(5 * len(results), 8, 3, len(results), squeeze=False)
    keys = (("stretch_ratio", "gamma"), ("max_edge_strain", "max edge strain"), ("max_vertex_speed", "max speed [m/s]"))
    for col, (name, runs) in enumerate(results.items()):
        for row, (key, label) in enumerate(keys):
            ax = axes[row, col]
            for seed, run in runs.items():
                y = np.asarray(run["series"][key])
                ax.plot(0.01 * np.arange(1, len(y) + 1), y, label=f"seed {seed}", lw=1)
            ax.set_ylabel(label)
            if row == 0:
                ax.set_title(f"{name}: grippers still")
            if row == 2:
                ax.set_xlabel("time since the hold began [s]")
                ax.set_yscale("log")
        axes[0, col].legend(fontsize="small")
    fig.savefig(path, dpi=100)


def write_hold(out: pathlib.Path, results: dict) -> dict:
    """``hold_taut.json`` and ``hold_taut.png`` in ``out``; returns what the JSON holds."""
    out.mkdir(parents=True, exist_ok=True)
    plot_hold(results, out / "hold_taut.png")
    return write_json(results, out / "hold_taut.json")


def hold_taut_experiment(out, quick: bool = False, seed: int = 0) -> dict:
    """``dirigid reproduce``'s part: seeds ``seed .. seed + 4`` (``quick``: one seed, a 20-step
    hold after at most 60 drive steps) into ``out/hold_taut.json`` and ``out/hold_taut.png``."""
    seeds = (seed,) if quick else tuple(range(seed, seed + 5))
    drive, hold = (60, 20) if quick else (300, HOLD_STEPS)
    return write_hold(pathlib.Path(out), hold_experiment(seeds, drive_steps=drive, hold_steps=hold))
