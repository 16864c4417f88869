"""The controller interface: ``reset(scene)``, ``__call__(observation) -> action``, ``last_info``."""

from __future__ import annotations

import abc
import dataclasses

import numpy as np


@dataclasses.dataclass(frozen=True)
class ControllerInfo:
    """What a controller did on its last call.

    Attributes:
        solve_time_s: wall time of the call [s].
        objective: value of the controller's objective at the returned command (nan if none).
        model_evals: deformation-model evaluations (one per candidate command).
        iterations: optimiser iterations.
        status: ``"ok"``, or what went wrong (the command is still safe: see each controller).
        active_constraints: names of the constraints active at the returned command.
        failures: solver failures so far in this episode.
    """

    solve_time_s: float = 0.0
    objective: float = float("nan")
    model_evals: int = 0
    iterations: int = 0
    status: str = "ok"
    active_constraints: tuple[str, ...] = ()
    failures: int = 0


class Controller(abc.ABC):
    """Base class of registered controllers.

    Subclasses define a frozen dataclass ``Config`` and implement :meth:`reset` and :meth:`act`;
    :meth:`__call__` checks the output (finite, right shape) so that a bug never reaches the robot.
    """

    Config: type
    name: str = ""

    def __init__(self, config=None):
        self.config = config if config is not None else type(self).Config()
        self.scene = None
        self.last_info = ControllerInfo()

    def reset(self, scene) -> None:
        """Start an episode on ``scene`` (``env.task.scene``)."""
        self.scene = scene
        self.last_info = ControllerInfo()
        self._debug = None

    @property
    def last_debug(self) -> dict:
        """What the last call saw, for drawing: ``constraints`` (a ConstraintSet), ``predicted_delta``
        ((P, 3) the model's prediction for the sent command), ``cones`` (origin, axis, cos_half) and
        ``collision_normals`` (origin, normal). Computed on access, so it costs nothing unused."""
        if getattr(self, "_debug", None) is None:
            return {}
        problem, cons, dq = self._debug
        return {
            "constraints": cons,
            "predicted_delta": problem.state.predict(dq),
            "cones": [(c.origin, c.axis, c.cos_half) for c in cons.cones],
            "collision_normals": [(p, n) for p, n in zip(problem.gripper_pos, cons.collision_normal, strict=True)],
        }

    @abc.abstractmethod
    def act(self, observation: dict) -> np.ndarray:
        """The (6G,) command for ``observation``."""

    def __call__(self, observation: dict) -> np.ndarray:
        if self.scene is None:
            raise RuntimeError(f"{type(self).__name__}: call reset(scene) before the first step")
        action = np.asarray(self.act(observation), dtype=float)
        expected = (self.scene.action_size,)
        if action.shape != expected or not np.all(np.isfinite(action)):
            raise RuntimeError(
                f"{type(self).__name__} produced an invalid command {action!r} (expected shape {expected})"
            )
        return action
