"""``zero``: sends no motion; a sanity baseline (the object should stay still)."""

from __future__ import annotations

import dataclasses

import numpy as np

from controllers.base import Controller
from controllers.registry import register


@register("zero")
class ZeroController(Controller):
    @dataclasses.dataclass(frozen=True)
    class Config:
        pass

    def act(self, observation: dict) -> np.ndarray:
        return np.zeros(self.scene.action_size)
