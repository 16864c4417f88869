"""The exact constraints' signed excesses (:meth:`controllers.constraints.ConstraintSet.violation`)
as one compiled loop (Numba).

A controller call tests a dozen numbers against its set two to five times (warm start, each
Gauss-Newton answer, the candidates, the reversal damping). As NumPy expressions a test took a
generator, eight array calls and a Python loop over the cones, 60-100 us, 5-8% of a ``dirigid``
call; the loop does it in one call. The sums run in the order of the NumPy expressions they
replaced where that is fixed (``np.einsum`` over 3 coordinates adds ``(0 + 2) + 1``,
``np.add.reduce`` ``(0 + 1) + 2``), and in index order for the row and cone products, which BLAS
summed in its own order: the excesses agree with those to rounding (1e-19 m for commands of
millimetres), and a feasibility test at ``tol = 1e-9`` does not see the difference.
Compiled on first use and cached on disk (``cache=True``); nothing is compiled at import.
"""

from __future__ import annotations

import math

import numba
import numpy as np


@numba.njit(cache=True)
def constraint_margins(c, d_max, weight2, max_rotation, normal, rhs, rows, rows_rhs, cone_gripper, cone_map,
                       cone_axis, cone_cos):
    """Signed excesses (> 0: violated) of every constraint at the command ``c`` (G, 6).

    Args:
        c: (G, 6) the command per gripper [m, rad].
        d_max: the weighted step bound [m]; weight2: the squared rotation weight [m^2/rad^2];
            max_rotation: the rotation bound [rad].
        normal, rhs: (G, 3), (G,) the gripper collision rows ``n_g . dx_g >= b_g``.
        rows, rows_rhs: (R, 6G), (R,) the further linear rows ``a . dq >= b`` (links, stretching).
        cone_gripper, cone_map, cone_axis, cone_cos: (C,), (C, 3, 6), (C, 3), (C,) the stretching
            cones ``axis . v >= cos |v|`` with ``v = map dq_g``.

    Returns:
        (3G + R + C,) in :meth:`~controllers.constraints.ConstraintSet.violation`'s order: the step
        norms [m], the rotations [rad], the collision rows, the further rows [m], the cones [m].
    """
    num_g, num_r, num_c = c.shape[0], rows.shape[0], cone_gripper.shape[0]
    out = np.empty(3 * num_g + num_r + num_c)
    for g in range(num_g):
        x, y, z, a, b, e = c[g, 0], c[g, 1], c[g, 2], c[g, 3], c[g, 4], c[g, 5]
        out[g] = math.sqrt(((x * x + z * z) + y * y) + weight2 * ((a * a + e * e) + b * b)) - d_max
        out[num_g + g] = math.sqrt((a * a + b * b) + e * e) - max_rotation
        out[2 * num_g + g] = rhs[g] - ((normal[g, 0] * x + normal[g, 2] * z) + normal[g, 1] * y)
    o = 3 * num_g
    for r in range(num_r):
        s = 0.0
        for g in range(num_g):
            for k in range(6):
                s += rows[r, 6 * g + k] * c[g, k]
        out[o + r] = rows_rhs[r] - s
    o += num_r
    for q in range(num_c):
        g = cone_gripper[q]
        v0 = v1 = v2 = 0.0
        for k in range(6):
            v0 += cone_map[q, 0, k] * c[g, k]
            v1 += cone_map[q, 1, k] * c[g, k]
            v2 += cone_map[q, 2, k] * c[g, k]
        along = (cone_axis[q, 0] * v0 + cone_axis[q, 1] * v1) + cone_axis[q, 2] * v2
        out[o + q] = cone_cos[q] * math.sqrt((v0 * v0 + v1 * v1) + v2 * v2) - along
    return out


@numba.njit(cache=True)
def conic_matrix(normal, rhs, rows, rows_rhs, cone_gripper, cone_map, cone_axis, cone_cos, step_a, step_b,
                 tighten, d, a, b):
    """The rows of :func:`controllers.conic.conic_rows` written into ``a`` (m, 6G), ``b`` (m,), in its
    order: the linear rows (collision (G), then ``rows`` (R), then the cones of half-angle 90 degrees
    as ``u . v >= 0``), the step blocks ``step_a``, ``step_b``, then one SOC(4) ``[u . v ; c' v]``
    per other cone (``c' = c (1 + 1e-6)``), every row tightened by ``tighten`` [m] and scaled to
    metres (``d`` the step bound). The same numbers as stacking the NumPy blocks, zeros' signs
    included (a negated block's zeros are -0.0)."""
    num_g = normal.shape[0]
    n = 6 * num_g
    lin = 0
    for g in range(num_g):
        for c in range(n):
            value = normal[g, c - 6 * g] if 6 * g <= c < 6 * g + 3 else 0.0
            a[lin, c] = -value * d
        b[lin] = (-(rhs[g] + tighten) / d) * d
        lin += 1
    for r in range(rows.shape[0]):
        for c in range(n):
            a[lin, c] = -rows[r, c] * d
        b[lin] = (-(rows_rhs[r] + tighten) / d) * d
        lin += 1
    for j in range(cone_gripper.size):
        if cone_cos[j] <= 0.0:
            _axis_row(cone_gripper[j], cone_map[j], cone_axis[j], d, a[lin])
            b[lin] = (-(0.0 + tighten) / d) * d
            lin += 1
    o = lin
    for i in range(step_b.size):
        for c in range(n):
            a[o + i, c] = step_a[i, c] * d
        b[o + i] = step_b[i] * d
    o += step_b.size
    for j in range(cone_gripper.size):
        if cone_cos[j] > 0.0:
            g = cone_gripper[j]
            _axis_row(g, cone_map[j], cone_axis[j], d, a[o])
            scale = -cone_cos[j] * (1.0 + 1e-6)
            for k in range(3):
                for c in range(n):
                    value = cone_map[j, k, c - 6 * g] if 6 * g <= c < 6 * g + 6 else 0.0
                    a[o + 1 + k, c] = (scale * value) * d
            o += 4


@numba.njit(cache=True)
def _axis_row(g, motion_map, axis, d, out):
    """``out = -(axis . M) d`` with ``M`` the (3, 6G) motion map of gripper ``g``'s point (zero off its
    block, so -0.0 there)."""
    for c in range(out.size):
        if 6 * g <= c < 6 * g + 6:
            k = c - 6 * g
            out[c] = -(axis[0] * motion_map[0, k] + axis[1] * motion_map[1, k] + axis[2] * motion_map[2, k]) * d
        else:
            out[c] = -0.0 * d


@numba.njit(cache=True)
def cone_arrays(points, gripper_pos, anchor_gripper, anchor_point, anchor_next):
    """The stretching cones at the anchors ``(g, I_g, next)`` (A,) each: ``(kept, gripper, motion map,
    axis, origin)``, the anchors whose tangent ``p_next - p_Ig`` is longer than 1e-12 m (K,) and
    per kept one its gripper (K,), ``[I, -skew(p_Ig - x_g)]`` (K, 3, 6) (the rotation block's
    diagonal -0.0, as negating ``skew`` gives), the unit tangent (K, 3) and ``p_Ig`` (K, 3)."""
    count = anchor_gripper.size
    kept = np.empty(count, np.int64)
    gripper = np.empty(count, np.int64)
    motion = np.zeros((count, 3, 6))
    axis = np.empty((count, 3))
    origin = np.empty((count, 3))
    k = 0
    for c in range(count):
        i, j, g = anchor_point[c], anchor_next[c], anchor_gripper[c]
        t0, t1, t2 = points[j, 0] - points[i, 0], points[j, 1] - points[i, 1], points[j, 2] - points[i, 2]
        norm = math.sqrt((t0 * t0 + t1 * t1) + t2 * t2)
        if norm < 1e-12:
            continue
        x, y, z = points[i, 0] - gripper_pos[g, 0], points[i, 1] - gripper_pos[g, 1], points[i, 2] - gripper_pos[g, 2]
        m = motion[k]
        m[0, 0], m[1, 1], m[2, 2] = 1.0, 1.0, 1.0
        m[0, 3], m[1, 4], m[2, 5] = -0.0, -0.0, -0.0
        m[0, 4], m[0, 5] = z, -y
        m[1, 3], m[1, 5] = -z, x
        m[2, 3], m[2, 4] = y, -x
        axis[k, 0], axis[k, 1], axis[k, 2] = t0 / norm, t1 / norm, t2 / norm
        origin[k, 0], origin[k, 1], origin[k, 2] = points[i, 0], points[i, 1], points[i, 2]
        kept[k], gripper[k] = c, g
        k += 1
    return kept[:k], gripper[:k], motion[:k], axis[:k], origin[:k]
