"""Tracking error of the arms on the pull-turn tasks under the scripted command.

:func:`arm_tracking` runs ``controllers.make("scripted")`` on ``rope.pull_turn`` and
``cloth.pull_turn`` with ``gripper="iiwa"`` for the whole episode and records, per step, the distance
of each hand's grasp site from its commanded target, the rotation error, the IK and step wall times;
it writes ``arm_tracking.json`` (per task and script phase: mean and max in mm) and
``arm_tracking.png`` (tracking error against time). The command line is ``tools/arm_tracking.py``.
"""

from __future__ import annotations

import pathlib

import numpy as np

import controllers
import dirigid_suite
from dirigid_suite.arms import rotation_error
from dirigid_suite.experiments import figures, progress
from dirigid_suite.experiments.instruments import StepClock, Watched
from dirigid_suite.experiments.io import write_json
from dirigid_suite.rollout import run_episode

TASKS = (("rope", "pull_turn"), ("cloth", "pull_turn"))


class ArmTrace:
    """Observer of ``run_episode`` in arm mode: per step, each hand's grasp-site error [mm] and
    rotation error [deg] after the step, the IK solve time [ms] and the IK's speed scale."""

    def __init__(self, env):
        self.grippers, self.data = env.task.grippers, env.physics.data.ptr
        self.error_mm, self.rotation_error_deg, self.ik_ms, self.speed_scale = [], [], [], []

    def __call__(self, before, action, after, info) -> None:
        result = self.grippers.last_result
        self.ik_ms.append(result.solve_time_s * 1e3)
        self.speed_scale.append(float(result.speed_scale.min()))
        self.error_mm.append((after["tracking_error"] * 1e3).tolist())
        _, target_rot = self.grippers.targets()
        rot = self.grippers.site_rotations(self.data)
        self.rotation_error_deg.append(
            [float(np.degrees(np.linalg.norm(rotation_error(t, r)))) for t, r in zip(target_rot, rot, strict=True)]
        )


def run(domain: str, task: str, seed: int = 0, steps: int | None = None) -> dict:
    """One scripted episode in arm mode; per-step records (``step_ms``: controller, simulation and
    the loop's metrics)."""
    env = dirigid_suite.load(domain, task, task_kwargs={"random": seed, "gripper": "iiwa"})
    clock, trace = StepClock(), ArmTrace(env)
    watched = Watched(controllers.make("scripted"), on_reset=clock.start)
    n = steps or env.task.time_limit_steps
    with progress.steps(n, f"{domain}.{task} (iiwa)") as bar:
        result = run_episode(env, watched, steps=n, observers=(clock, trace, bar))
    return {"error_mm": trace.error_mm, "rotation_error_deg": trace.rotation_error_deg, "phase": watched.phases,
            "ik_ms": trace.ik_ms, "step_ms": (1e3 * clock.wall).tolist(), "speed_scale": trace.speed_scale,
            "ended": "torn" if result.torn else "unstable" if result.unstable else "",
            "reachable_steps": env.task.grippers.layout.reachable_steps}


def summarise(rec: dict) -> dict:
    """Per episode and per phase: mean and max grasp-site error [mm] and rotation error [deg]."""
    err = np.asarray(rec["error_mm"]).max(axis=1)  # worst gripper per step
    rot = np.asarray(rec["rotation_error_deg"]).max(axis=1)
    phases = np.asarray(rec["phase"])

    def stats(mask) -> dict:
        return {"steps": int(mask.sum()), "mean_mm": float(err[mask].mean()), "max_mm": float(err[mask].max()),
                "mean_rotation_deg": float(rot[mask].mean()), "max_rotation_deg": float(rot[mask].max())}

    out = {"episode": stats(np.ones(len(err), bool)), "first_step_mm": float(err[0]),
           "phases": {p: stats(phases == p) for p in dict.fromkeys(rec["phase"])},
           "ik_ms_median": float(np.median(rec["ik_ms"])), "step_ms_median": float(np.median(rec["step_ms"])),
           "speed_limited_steps": int(np.sum(np.asarray(rec["speed_scale"]) < 1.0)), "ended": rec["ended"],
           "steps_run": len(err)}
    if rec["reachable_steps"] is not None:
        k = min(rec["reachable_steps"], len(err))
        out["reachable_part"] = {"steps": k, **{key: v for key, v in stats(np.arange(len(err)) < k).items()
                                                if key != "steps"}}
    return out


def plot(records: dict, path: pathlib.Path) -> None:
    """Grasp-site error against time per task, script phases shaded."""
    fig, axes = figures.subplots(8, 3 * len(records), len(records), 1, layout="tight", squeeze=False)
    for ax, (name, rec) in zip(axes[:, 0], records.items(), strict=True):
        err = np.asarray(rec["error_mm"])
        t = 0.01 * np.arange(1, len(err) + 1)
        for g in range(err.shape[1]):
            ax.plot(t, err[:, g], lw=0.8, label=f"arm {g}")
        start = 0
        for p in dict.fromkeys(rec["phase"]):
            k = rec["phase"].count(p)
            ax.axvspan(0.01 * start, 0.01 * (start + k), alpha=0.08 * (1 + len(ax.patches) % 2), color="k", lw=0)
            ax.text(0.01 * (start + k / 2), 0.98, p, transform=ax.get_xaxis_transform(), ha="center", va="top",
                    fontsize=8)
            start += k
        if rec["reachable_steps"] is not None:
            ax.axvline(0.01 * rec["reachable_steps"], color="r", lw=0.8, ls="--", label="hand meets the table")
        ax.set_yscale("log")
        ax.set_ylabel("grasp-site error [mm]")
        ax.set_title(f"{name} (iiwa, scripted)")
        ax.legend(fontsize=8, loc="lower right")
    axes[-1, 0].set_xlabel("time [s]")
    fig.savefig(path, dpi=120)


def arm_tracking(out_dir, seed: int = 0, steps: int | None = None) -> dict:
    """Both tasks into ``out_dir`` (``arm_tracking.json``, ``arm_tracking.png``); returns what the JSON
    holds: ``{"summary": {task: ...}, "records": {task: per-step records}}``."""
    out = pathlib.Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    records = {f"{d}.{t}": run(d, t, seed, steps) for d, t in progress.each(TASKS, "arm tracking", "task", ".".join)}
    summary = {name: summarise(rec) for name, rec in records.items()}
    plot(records, out / "arm_tracking.png")
    return write_json({"summary": summary, "records": records}, out / "arm_tracking.json")


def arm_tracking_table(data: dict) -> str:
    """Per task: the episode's error and times, then each phase's, then the part before the hand meets
    the table."""
    lines = []
    for name, s in data["summary"].items():
        e = s["episode"]
        lines.append(f"{name}: mean {e['mean_mm']:.3f} mm, max {e['max_mm']:.3f} mm over {s['steps_run']} steps; "
                     f"IK {s['ik_ms_median']:.2f} ms, step {s['step_ms_median']:.1f} ms")
        for p, ps in s["phases"].items():
            lines.append(f"  {p or '(after the script)'}: mean {ps['mean_mm']:.3f} mm, max {ps['max_mm']:.3f} mm, "
                         f"rotation max {ps['max_rotation_deg']:.2f} deg")
        if "reachable_part" in s:
            r = s["reachable_part"]
            lines.append(f"  reachable part (first {r['steps']} steps): mean {r['mean_mm']:.3f} mm, "
                         f"max {r['max_mm']:.3f} mm")
    return "\n".join(lines)
