"""The pair observer's arithmetic (:mod:`controllers.pair_observer`) as compiled loops (Numba).

Per call the observer measures a dozen pair lengths twice, reads the grippers' motion from two
observations' poses and compares each pair's lengthening with its row's prediction. As NumPy calls
(indexing, norms, a quaternion loop, a matrix product) that was 80 us of a ``dirigid`` call on a
taut rope, where only the arithmetic is needed. The lengths sum their squares as
:func:`controllers.motion.vector_norms` does (``(x^2 + y^2) + z^2``); the row products and the
rotation vectors agree with the NumPy expressions to rounding. Compiled on first use and cached on
disk (``cache=True``); nothing is compiled at import.
"""

from __future__ import annotations

import math

import numba
import numpy as np


@numba.njit(cache=True)
def pair_lengths(points, pairs):
    """(N,) ``|p_j - p_i|`` [m] of the pairs (N, 2) of the points (P, 3)."""
    out = np.empty(pairs.shape[0])
    for r in range(pairs.shape[0]):
        i, j = pairs[r, 0], pairs[r, 1]
        x = points[j, 0] - points[i, 0]
        y = points[j, 1] - points[i, 1]
        z = points[j, 2] - points[i, 2]
        out[r] = math.sqrt((x * x + y * y) + z * z)
    return out


@numba.njit(cache=True)
def gripper_motion(pos_from, quat_from, pos_to, quat_to):
    """(6G,) per gripper the origin's displacement [m] and the world-frame rotation vector [rad] from
    the poses ``pos_from`` (G, 3), ``quat_from`` (G, 4) wxyz to ``pos_to``, ``quat_to``: the formula of
    :func:`dirigid_suite.transforms.world_rotation_between`."""
    num_g = pos_from.shape[0]
    out = np.empty(6 * num_g)
    for g in range(num_g):
        for k in range(3):
            out[6 * g + k] = pos_to[g, k] - pos_from[g, k]
        a0, a1, a2, a3 = quat_from[g, 0], quat_from[g, 1], quat_from[g, 2], quat_from[g, 3]
        b0, b1, b2, b3 = quat_to[g, 0], quat_to[g, 1], quat_to[g, 2], quat_to[g, 3]
        na = math.sqrt(a0 * a0 + a1 * a1 + a2 * a2 + a3 * a3)
        nb = math.sqrt(b0 * b0 + b1 * b1 + b2 * b2 + b3 * b3)
        w = (b0 * a0 + b1 * a1 + b2 * a2 + b3 * a3) / (na * nb)
        x = (a0 * b1 - b0 * a1 - (b2 * a3 - b3 * a2)) / (na * nb)
        y = (a0 * b2 - b0 * a2 - (b3 * a1 - b1 * a3)) / (na * nb)
        z = (a0 * b3 - b0 * a3 - (b1 * a2 - b2 * a1)) / (na * nb)
        if w < 0.0:  # the shorter way round
            w, x, y, z = -w, -x, -y, -z
        s = math.sqrt(x * x + y * y + z * z)
        scale = 2.0 * math.atan2(s, w) / s if s > 1e-12 else 2.0 / w
        out[6 * g + 3], out[6 * g + 4], out[6 * g + 5] = x * scale, y * scale, z * scale
    return out


@numba.njit(cache=True)
def prediction_errors(points, pairs, before, rows, sent, pos_from, quat_from, pos_to, quat_to, executed_tol):
    """(N,) each pair's observed lengthening minus its row's prediction ``-a . dq`` [m].

    Args:
        points: (P, 3) the new points; pairs: (N, 2); before: (N,) their lengths at the last step.
        rows: (N, 6G) the pair rows ``a``; sent: (6G,) the command sent at the last step.
        pos_from, quat_from, pos_to, quat_to: the grippers' poses at the two steps; ``dq`` is the
            motion read from them, or ``sent`` where every coordinate is within ``executed_tol``
            of it.
    """
    dq = gripper_motion(pos_from, quat_from, pos_to, quat_to)
    executed = True
    for k in range(dq.size):
        if not abs(dq[k] - sent[k]) <= executed_tol:
            executed = False
            break
    if executed:
        dq = sent
    after = pair_lengths(points, pairs)
    out = np.empty(pairs.shape[0])
    for r in range(pairs.shape[0]):
        s = 0.0
        for k in range(dq.size):
            s += rows[r, k] * dq[k]
        out[r] = (after[r] - before[r]) + s
    return out
