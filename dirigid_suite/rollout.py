"""Run a controller on an environment for one episode and collect the per-step metrics."""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Sequence

import numpy as np

from dirigid_suite.metrics import control_error

STEP_METRICS = (
    "stretch_ratio", "max_edge_strain", "task_error", "max_penetration", "min_gripper_obstacle_distance",
    "control_error", "solve_time_s", "model_evals",
)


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


Observer = Callable[[dict, np.ndarray, dict, object], None]


def run_episode(env, controller, steps: int | None = None, seed: int | None = None,
                observers: Sequence[Observer] = ()) -> EpisodeResult:
    """One episode of ``controller`` on ``env`` (reset first), up to ``steps`` control steps: the one
    episode loop of the package (recording, model accuracy, timing, benchmarks and the CLI observe it).

    Args:
        env: a dirigid environment.
        controller: a controller instance (``controllers.make(...)``).
        steps: at most this many steps (default: the task's time limit). The episode also ends
            when the task terminates it (torn, unstable).
        seed: recorded in the result only.
        observers: each called after every step as ``observer(before, action, after, info)`` with
            the observations before and after the step, the (6G,) action sent and the
            controller's ``last_info``: a :class:`~dirigid_suite.recording.Recorder`, a progress
            bar, a model-error trace.
    """
    steps = env.task.time_limit_steps if steps is None else int(steps)
    history = {k: [] for k in STEP_METRICS}
    started = time.perf_counter()
    ts = env.reset()
    controller.reset(env.task.scene)
    for _ in range(steps):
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
        if ts.last():
            break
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
