"""The rigid motion of a point held by a gripper under a command ``[dx, dth]`` (NumPy only)."""

from __future__ import annotations

import numpy as np


def skew(v: np.ndarray) -> np.ndarray:
    """(3,) -> (3, 3) with ``skew(a) @ b = a x b``."""
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def point_motion_map(lever: np.ndarray) -> np.ndarray:
    """(3, 6) map from a gripper command ``[dx, dth]`` to the motion ``dx + dth x lever`` of a point."""
    return np.hstack([np.eye(3), -skew(lever)])
