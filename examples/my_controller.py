"""A user controller in a few lines: each gripper follows the desired motion of the points it holds.

Importing this module registers it as ``my_controller``; from then on it is a controller like the
built-in ones (``dirigid run``, ``dirigid compare`` and ``controllers.make`` find it):

    import controllers
    import my_controller  # noqa: F401  (registers "my_controller")

    ctrl = controllers.make("my_controller", gain=0.5)
    ctrl.reset(env.task.scene)
    action = ctrl(ts.observation)

To ship it in your own package, declare it in that package's ``pyproject.toml``; ``dirigid`` then
loads it without an import:

    [project.entry-points."dirigid.controllers"]
    my_controller = "my_package.my_controller"
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from controllers import Controller, ControllerInfo, register


@register("my_controller")
class FollowGrasped(Controller):
    """Translate each gripper by the weighted mean desired displacement of its grasped points.

    No model and no constraints: a baseline that shows the interface. The command is
    ``[dx, 0, 0, 0]`` per gripper (world frame, metres per step), ``dx`` clipped to ``max_step``.
    """

    @dataclasses.dataclass(frozen=True)
    class Config:
        gain: float = 1.0  # fraction of the desired motion to command
        max_step: float | None = None  # [m] per step; None: the task's d_max

    def act(self, observation: dict) -> np.ndarray:
        started = time.perf_counter()
        delta = observation["desired_delta"]  # (P, 3) [m per step]
        weight = observation["desired_weight"]  # (P,)
        limit = self.config.max_step if self.config.max_step is not None else self.scene.d_max
        command = np.zeros((self.scene.num_grippers, 6))
        for g, held in enumerate(self.scene.grasped):
            w = weight[held]
            # Points with no weight ask for nothing: average over the weighted ones when there are any.
            move = (w @ delta[held]) / w.sum() if w.sum() > 0 else delta[held].mean(axis=0)
            move = self.config.gain * move
            norm = np.linalg.norm(move)
            command[g, :3] = move * min(1.0, limit / norm) if norm > 0 else 0.0
        self.last_info = ControllerInfo(solve_time_s=time.perf_counter() - started)
        return command.ravel()
