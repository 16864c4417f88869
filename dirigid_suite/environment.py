"""A ``dm_env.Environment`` around a :class:`~dirigid_suite.task.DeformableTask`.

Like ``dm_control.rl.control.Environment``, but the task drives the physics substep by substep (the
grippers follow the command smoothly), a malformed action raises before anything changes, and a
diverged simulation ends the episode with ``observation["unstable"] = True`` instead of a silent
reset.
"""

from __future__ import annotations

import dm_env
import numpy as np
from dm_control import mujoco as dm_mujoco

from dirigid_suite.task import DeformableTask


class Environment(dm_env.Environment):
    """One episode after another of ``task`` on ``physics``.

    Attributes:
        physics: the :class:`dm_control.mujoco.Physics` (``physics.model.ptr`` is the ``MjModel``).
        task: the task; ``task.scene`` holds the static data controllers need.
        step_count: control steps taken in the current episode.
    """

    def __init__(self, physics: dm_mujoco.Physics, task: DeformableTask):
        self.physics = physics
        self.task = task
        task.bind(physics)
        self.step_count = 0
        self._reset_next = True

    @property
    def control_timestep(self) -> float:
        return self.task.spec.control_dt

    def reset(self) -> dm_env.TimeStep:
        self.task.initialize_episode(self.physics)
        self.step_count = 0
        self._reset_next = False
        return dm_env.restart(self.task.get_observation(self.physics))

    def step(self, action) -> dm_env.TimeStep:
        if self._reset_next:
            return self.reset()
        clipped = self.task.validate_action(action)  # raises before the state changes
        self.task.step_physics(self.physics, clipped)
        self.step_count += 1
        obs = self.task.get_observation(self.physics)
        reward = self.task.get_reward(self.physics)
        if self.task.get_termination(self.physics) is not None:
            self._reset_next = True
            return dm_env.termination(reward, obs)
        if self.step_count >= self.task.time_limit_steps:
            self._reset_next = True
            return dm_env.truncation(reward, obs)
        return dm_env.transition(reward, obs)

    def action_spec(self):
        return self.task.action_spec(self.physics)

    def observation_spec(self):
        return self.task.observation_spec(self.physics)

    def last_action_clipped(self, action) -> np.ndarray:
        """The action as the task will execute it (validated and clipped to ``d_max``)."""
        return self.task.validate_action(action)
