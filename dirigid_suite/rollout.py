"""Run a controller on an environment for one episode and collect the per-step metrics."""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable

import numpy as np

STEP_METRICS = (
    "stretch_ratio", "max_edge_strain", "task_error", "max_penetration", "min_gripper_obstacle_distance",
    "control_error", "solve_time_s", "model_evals",
)


def control_error(before: dict, after: dict) -> float:
    """Mean over weighted points of |actual - desired displacement| [m] (0 when nothing is asked)."""
    w = before["desired_weight"]
    mask = w > 0
    if not mask.any():
        return 0.0
    actual = after["points"] - before["points"]
    return float(np.linalg.norm(actual[mask] - before["desired_delta"][mask], axis=1).mean())


@dataclasses.dataclass
class EpisodeResult:
    """Per-step metrics of one episode (arrays of length ``steps``) and how it ended."""

    task: str
    controller: str
    seed: int | None
    metrics: dict[str, np.ndarray]
    steps: int
    torn: bool
    unstable: bool
    success: bool
    wall_time_s: float
    ended: str = ""  # why the episode ended: "torn", "unstable", "success", "time limit" or "step limit"

    def final(self) -> dict[str, float]:
        """Headline numbers of the episode."""
        m = self.metrics
        out = {
            "steps": int(self.steps),
            "final_task_error": float(m["task_error"][-1]) if self.steps else float("nan"),
            "max_stretch_ratio": float(np.max(m["stretch_ratio"])) if self.steps else float("nan"),
            "max_edge_strain": float(np.max(m["max_edge_strain"])) if self.steps else float("nan"),
            "max_penetration": float(np.max(m["max_penetration"])) if self.steps else float("nan"),
            "mean_solve_time_ms": 1e3 * float(np.mean(m["solve_time_s"])) if self.steps else float("nan"),
            "torn": int(self.torn),
            "unstable": int(self.unstable),
            "success": int(self.success),
            "wall_time_s": self.wall_time_s,
        }
        return out

    def summary_table(self) -> str:
        rows = [("task", self.task), ("controller", self.controller), ("ended", self.ended)]
        rows += [(k, f"{v:.6g}") for k, v in self.final().items()]
        width = max(len(k) for k, _ in rows)
        return "\n".join(f"{k:<{width}}  {v}" for k, v in rows)


def run_episode(env, controller, steps: int | None = None, rrd_path: str | None = None,
                on_step: Callable[[int], None] | None = None, seed: int | None = None,
                observers: tuple[Callable[[dict, np.ndarray, dict, object], None], ...] = ()) -> EpisodeResult:
    """One episode of ``controller`` on ``env`` (reset first), up to ``steps`` control steps.

    Args:
        env: a dirigid environment.
        controller: a registered controller instance (``controllers.make(...)``).
        steps: at most this many steps (default: the task's time limit). The episode also ends
            when the task terminates it (torn, unstable).
        rrd_path: if given, every step is recorded to this Rerun file.
        on_step: called with the number of steps done after each step (progress display).
        seed: recorded in the result only.
        observers: each called after every step as ``observer(before, action, after, info)`` with
            the observations before and after the step, the (6G,) action sent and the
            controller's ``last_info``.
    """
    steps = env.task.time_limit_steps if steps is None else int(steps)
    recorder = None
    if rrd_path is not None:
        from dirigid_suite.recording import Recorder  # optional: costs nothing when off

        recorder = Recorder(rrd_path, env, controller, config=None if seed is None else {"seed": seed})
    history = {k: [] for k in STEP_METRICS}
    started = time.perf_counter()
    try:
        ts = env.reset()
        controller.reset(env.task.scene)
        if recorder is not None:
            recorder.log_step(0, ts.observation, None, controller)
        for k in range(steps):
            obs = ts.observation
            action = controller(obs)
            ts = env.step(action)
            info = controller.last_info
            after = ts.observation
            history["stretch_ratio"].append(float(after["stretch_ratio"]))
            history["max_edge_strain"].append(float(after["max_edge_strain"]))
            history["task_error"].append(float(after["task_error"]))
            history["max_penetration"].append(float(after["max_penetration"]))
            history["min_gripper_obstacle_distance"].append(float(np.min(after["gripper_obstacle_distance"])))
            history["control_error"].append(control_error(obs, after))
            history["solve_time_s"].append(float(info.solve_time_s))
            history["model_evals"].append(float(info.model_evals))
            for observer in observers:
                observer(obs, action, after, info)
            if recorder is not None:
                recorder.log_step(k + 1, after, action, controller, before=obs)
            if on_step is not None:
                on_step(k + 1)
            if ts.last():
                break
    finally:
        if recorder is not None:
            recorder.close()
    last = ts.observation
    n = len(history["stretch_ratio"])
    success = env.task.success(env.physics)
    if bool(last["unstable"]):
        ended = "unstable (the simulation diverged)"
    elif bool(last["torn"]) and ts.last():
        ended = "torn"
    elif ts.last():
        ended = "time limit"
    else:
        ended = "step limit"
    if success:
        ended += ", task solved"
    return EpisodeResult(
        task=env.task.spec.name,
        controller=getattr(controller, "name", type(controller).__name__),
        seed=seed,
        metrics={k: np.asarray(v, dtype=float) for k, v in history.items()},
        steps=n,
        torn=bool(last["torn"]),
        unstable=bool(last["unstable"]),
        success=success,
        wall_time_s=time.perf_counter() - started,
        ended=ended,
    )
