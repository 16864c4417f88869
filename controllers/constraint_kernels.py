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
