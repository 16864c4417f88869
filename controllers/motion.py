"""The rigid motion of a point held by a gripper under a command ``[dx, dth]`` (NumPy only)."""

from __future__ import annotations

import numpy as np


def skew(v: np.ndarray) -> np.ndarray:
    """(3,) -> (3, 3) with ``skew(a) @ b = a x b``."""
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def point_motion_map(lever: np.ndarray) -> np.ndarray:
    """(3, 6) map from a gripper command ``[dx, dth]`` to the motion ``dx + dth x lever`` [m] of a point
    at ``lever`` (3,) [m] from the gripper: ``[I, -skew(lever)]``.

    Built from Python floats in one array (called several times per controller call: one NumPy call
    instead of four); the rotation block's diagonal is -0.0, as negating ``skew`` gives.
    """
    x, y, z = np.asarray(lever, dtype=float).tolist()
    return np.array([[1.0, 0.0, 0.0, -0.0, z, -y], [0.0, 1.0, 0.0, -z, -0.0, x], [0.0, 0.0, 1.0, y, -x, -0.0]])


def vector_norms(x: np.ndarray, axis: int = -1) -> np.ndarray:
    """``np.linalg.norm(x, axis=axis)`` of a float array ``(..., k, ...)`` [its units]: the same
    formula (the square root of the summed squares), bit for bit, without the dispatch that costs
    a few microseconds per call on these small arrays."""
    return np.sqrt(np.add.reduce(x * x, axis=axis))
