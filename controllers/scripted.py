"""``scripted``: replays the scene's scripted command (``scene.script``), then stands still."""

from __future__ import annotations

import dataclasses

import numpy as np

from controllers.base import Controller, ControllerInfo
from controllers.registry import register


@register("scripted")
class ScriptedController(Controller):
    """Step ``k`` of the episode sends the ``dq`` of the script segment covering ``k``.

    The model-accuracy tasks (``*.pull_turn``) carry a script; on other tasks there is none and the
    controller raises at reset, so that a typo in an experiment is not a silent no-op.
    """

    @dataclasses.dataclass(frozen=True)
    class Config:
        repeat: bool = False  # start the script again after its last segment instead of stopping

    def reset(self, scene) -> None:
        if not scene.script:  # before touching any state: a failed reset must not keep an old script
            raise ValueError(f"scene {scene.spec.name!r} has no script; the scripted controller needs one")
        super().reset(scene)
        self._commands = np.concatenate(
            [np.tile(np.asarray(seg.dq, float), (seg.steps, 1)) for seg in scene.script]
        )
        self._labels = [seg.label for seg in scene.script for _ in range(seg.steps)]
        self._step = 0

    @property
    def phase(self) -> str:
        """Label of the segment the next command comes from ("" once the script is over)."""
        k = self._step % len(self._commands) if self.config.repeat else self._step
        return self._labels[k] if k < len(self._labels) else ""

    def act(self, observation: dict) -> np.ndarray:
        k = self._step % len(self._commands) if self.config.repeat else self._step
        self._step += 1
        status = "ok" if k < len(self._commands) else "script finished"
        self.last_info = ControllerInfo(status=status)
        return self._commands[k].copy() if k < len(self._commands) else np.zeros(self.scene.action_size)
