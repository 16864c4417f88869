"""A state's grasp geometry (:meth:`controllers.models.grasp_geometry.GraspGeometry.compute`) as one
compiled loop (Numba).

As NumPy expressions the copies, the finiteness check and ``d``, ``|d|``, ``r`` of a state took seven
calls of 2-5 us each on a rope of 30 points, a quarter of a model's whole prepare + predict; the loop
does the same few hundred operations in one call. Each number is the NumPy expression's, bit for bit
(``tests/test_grasp_kernels.py``): subtractions are exact either way, and ``|d|`` sums the squares as
``np.einsum("pgk,pgk->pg")`` does over 3 coordinates, ``(d_x^2 + d_z^2) + d_y^2``. Numba compiles
without fast-math (no reassociation, no fused multiply-adds). Compiled on first use and cached on
disk (``cache=True``); nothing is compiled at import.
"""

from __future__ import annotations

import math

import numba
import numpy as np


@numba.njit(cache=True)
def grasp_state(points, gripper_pos, gripper_rot, closest):
    """Copies of the state and its grasp geometry.

    Args:
        points: (P, 3) [m]; gripper_pos: (G, 3) [m]; gripper_rot: (G, 3, 3); all float64.
        closest: (P, G) int, ``c(i, g)``.

    Returns:
        ``(finite, pts, pos, rot, d, d_norm, r)``: ``finite`` whether every input entry is finite (the
        rest is only meaningful then); ``pts``, ``pos``, ``rot`` copies sharing one buffer;
        ``d`` (P, G, 3) ``p_c(i,g) - p_i`` [m]; ``d_norm`` (P, G) ``|d|`` [m]; ``r`` (P, G, 3)
        ``p_i - x_g`` [m].
    """
    num_p, num_g = closest.shape
    a, b = 3 * num_p, 3 * num_p + 3 * num_g
    buf = np.empty(b + 9 * num_g)
    pts = buf[:a].reshape((num_p, 3))
    pos = buf[a:b].reshape((num_g, 3))
    rot = buf[b:].reshape((num_g, 3, 3))
    finite = True
    for p in range(num_p):
        for k in range(3):
            v = points[p, k]
            finite = finite and math.isfinite(v)
            pts[p, k] = v
    for g in range(num_g):
        for k in range(3):
            v = gripper_pos[g, k]
            finite = finite and math.isfinite(v)
            pos[g, k] = v
            for j in range(3):
                w = gripper_rot[g, k, j]
                finite = finite and math.isfinite(w)
                rot[g, k, j] = w
    d = np.empty((num_p, num_g, 3))
    d_norm = np.empty((num_p, num_g))
    r = np.empty((num_p, num_g, 3))
    for p in range(num_p):
        for g in range(num_g):
            c = closest[p, g]
            dx, dy, dz = pts[c, 0] - pts[p, 0], pts[c, 1] - pts[p, 1], pts[c, 2] - pts[p, 2]
            d[p, g, 0], d[p, g, 1], d[p, g, 2] = dx, dy, dz
            d_norm[p, g] = math.sqrt((dx * dx + dz * dz) + dy * dy)
            r[p, g, 0] = pts[p, 0] - pos[g, 0]
            r[p, g, 1] = pts[p, 1] - pos[g, 1]
            r[p, g, 2] = pts[p, 2] - pos[g, 2]
    return finite, pts, pos, rot, d, d_norm, r
