"""Rotation helpers with NumPy only (no simulator import), shared by scene data and drivers."""

from __future__ import annotations

import math

import numpy as np


def quat_to_rot(quat: np.ndarray) -> np.ndarray:
    """(..., 4) wxyz unit quaternions -> (..., 3, 3) rotation matrices."""
    q = np.asarray(quat, dtype=float)
    if q.ndim == 2 and len(q) <= _FEW:
        return _few_quat_to_rot(q)
    q = q / np.sqrt(np.einsum("...k,...k->...", q, q))[..., None]
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    out = np.empty(q.shape[:-1] + (3, 3))
    out[..., 0, 0] = 1 - 2 * (y * y + z * z)
    out[..., 0, 1] = 2 * (x * y - z * w)
    out[..., 0, 2] = 2 * (x * z + y * w)
    out[..., 1, 0] = 2 * (x * y + z * w)
    out[..., 1, 1] = 1 - 2 * (x * x + z * z)
    out[..., 1, 2] = 2 * (y * z - x * w)
    out[..., 2, 0] = 2 * (x * z - y * w)
    out[..., 2, 1] = 2 * (y * z + x * w)
    out[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return out


_FEW = 8  # up to this many quaternions (a gripper count), a loop over the rows


def _few_quat_to_rot(q: np.ndarray) -> np.ndarray:
    """:func:`quat_to_rot` of a few (N, 4) quaternions as a loop over the rows, for the same numbers:
    the norm's squares summed as NumPy's ``einsum`` pairs them (even then odd lanes). NumPy's per-call
    overhead on (2, 4) arrays is six times the arithmetic, and this runs on every controller call."""
    out = np.empty((len(q), 3, 3))
    for k, (w, x, y, z) in enumerate(q.tolist()):
        n = math.sqrt((w * w + y * y) + (x * x + z * z))
        w, x, y, z = w / n, x / n, y / n, z / n
        out[k] = ((1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)),
                  (2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)),
                  (2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)))
    return out


def world_rotation_between(quat_from: np.ndarray, quat_to: np.ndarray) -> np.ndarray:
    """(N, 3) rotation vectors [rad] ``w`` with ``R(quat_to) = exp([w]x) R(quat_from)``: the
    world-frame rotation taking each wxyz unit quaternion of ``quat_from`` (N, 4) to ``quat_to``.

    A loop over the N rows: N is a gripper count, and NumPy's per-call overhead on (2, 4) arrays is
    twenty times the arithmetic."""
    a_rows, b_rows = np.asarray(quat_from, float).tolist(), np.asarray(quat_to, float).tolist()
    out = np.empty((len(a_rows), 3))
    for k, ((a0, a1, a2, a3), (b0, b1, b2, b3)) in enumerate(zip(a_rows, b_rows, strict=True)):
        na, nb = math.sqrt(a0 * a0 + a1 * a1 + a2 * a2 + a3 * a3), math.sqrt(b0 * b0 + b1 * b1 + b2 * b2 + b3 * b3)
        # q = b * conj(a), conj(a) = (a0, -a1, -a2, -a3), both normalised.
        w = (b0 * a0 + b1 * a1 + b2 * a2 + b3 * a3) / (na * nb)
        x = (a0 * b1 - b0 * a1 - (b2 * a3 - b3 * a2)) / (na * nb)
        y = (a0 * b2 - b0 * a2 - (b3 * a1 - b1 * a3)) / (na * nb)
        z = (a0 * b3 - b0 * a3 - (b1 * a2 - b2 * a1)) / (na * nb)
        if w < 0.0:  # the shorter way round
            w, x, y, z = -w, -x, -y, -z
        s = math.sqrt(x * x + y * y + z * z)
        # angle / s -> 2 / w as s -> 0 (small rotations).
        scale = 2.0 * math.atan2(s, w) / s if s > 1e-12 else 2.0 / w
        out[k] = (x * scale, y * scale, z * scale)
    return out
