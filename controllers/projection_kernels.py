"""The row shortcut of the projection (:func:`controllers.projection._row_projection`) as one
compiled loop (Numba).

The shortcut tries, in a fixed order, the subsets of the rows violated at the point as the active
set of the projection onto the linear rows, each a linear system of one to three unknowns, and
keeps the first whose multipliers are non-negative and whose point meets the whole exact set. Run
as NumPy calls, each subset cost about 20 us (a LAPACK call through ``np.linalg.solve`` and a
feasibility test), 165 us per projection: measured on ``rope.wrapping_cylinder`` (``dirigid``'s own
episode, seed 0) that was 115 us of every call, most of the reversal damping's least motion. Here
the systems are solved by Gaussian elimination with partial pivoting, as LAPACK's ``gesv`` does;
its numbers agree with NumPy's to rounding (not bit for bit: BLAS and LAPACK sum in their own
order). Compiled on first use and cached on disk (``cache=True``); nothing is compiled at import.
"""

from __future__ import annotations

import numba
import numpy as np

from controllers.constraint_kernels import constraint_margins


@numba.njit(cache=True)
def row_projection(y, scale2, tighten, max_rows, max_active, tol, d_max, weight2, max_rotation,
                   normal, rhs, rows, rows_rhs, cone_gripper, cone_map, cone_axis, cone_cos):
    """The projection of ``y`` onto the set when it is the projection onto its linear rows alone.

    Args:
        y: (n,) the point, n = 6G; scale2: (6,) the step norm's metric per gripper coordinate
            (``scale^2``); tighten: [m] the rows are aimed at ``b + tighten``.
        max_rows, max_active: no answer when more than ``max_rows`` rows are violated at ``y``; subsets
            of at most ``max_active`` rows are tried.
        tol: the feasibility tolerance of the answer (every margin <= tol).
        d_max ... cone_cos: the set, as :func:`controllers.constraint_kernels.constraint_margins`
            takes it; its linear rows ``a . x >= b`` are the collision rows (``normal``, ``rhs``) then
            ``rows``, ``rows_rhs``, in the order of
            :meth:`~controllers.constraints.ConstraintSet.linear_rows`.

    Returns:
        ``(found, x)``: x (n,) is the answer when ``found``. The subsets are tried by size, each
        size in lexicographic order of the violated rows (``itertools.combinations``).
    """
    num_g, n = normal.shape[0], y.size
    m = num_g + rows.shape[0]
    a, b = np.zeros((m, n)), np.empty(m)
    for g in range(num_g):
        for k in range(3):
            a[g, 6 * g + k] = normal[g, k]
        b[g] = rhs[g]
    for r in range(rows.shape[0]):
        a[num_g + r] = rows[r]
        b[num_g + r] = rows_rhs[r]
    inv_metric = np.empty(n)
    for k in range(n):
        inv_metric[k] = 1.0 / scale2[k % 6]
    violated = np.empty(m, np.int64)
    count = 0
    for r in range(m):
        s = 0.0
        for k in range(n):
            s += a[r, k] * y[k]
        if s < b[r]:
            violated[count] = r
            count += 1
    x = np.empty(n)
    if count == 0 or count > max_rows:
        return False, x
    top = min(max_active, count)
    pick = np.empty(top, np.int64)
    gram = np.empty((top, top))
    lam = np.empty(top)
    for size in range(1, top + 1):
        for i in range(size):
            pick[i] = i
        while True:
            if _solve_subset(y, a, b, inv_metric, tighten, violated, pick, size, gram, lam, x):
                margins = constraint_margins(x.reshape(num_g, 6), d_max, weight2, max_rotation, normal, rhs, rows,
                                             rows_rhs, cone_gripper, cone_map, cone_axis, cone_cos)
                ok = True
                for v in margins:
                    if not v <= tol:  # a NaN fails too
                        ok = False
                        break
                if ok:
                    return True, x
            # The next combination of `size` of the `count` violated rows.
            i = size - 1
            while i >= 0 and pick[i] == count - size + i:
                i -= 1
            if i < 0:
                break
            pick[i] += 1
            for j in range(i + 1, size):
                pick[j] = pick[j - 1] + 1
    return False, x


@numba.njit(cache=True)
def _solve_subset(y, a, b, inv_metric, tighten, violated, pick, size, gram, lam, x):
    """``x = y + M^-1 A_S' lam`` with ``(A_S M^-1 A_S') lam = b_S + tighten - A_S y`` for the rows
    ``S = violated[pick[:size]]``; False when the system is singular or a multiplier is negative."""
    n = y.size
    for i in range(size):
        ri = violated[pick[i]]
        s = 0.0
        for k in range(n):
            s += a[ri, k] * y[k]
        lam[i] = (b[ri] + tighten) - s
        for j in range(size):
            rj = violated[pick[j]]
            t = 0.0
            for k in range(n):
                t += a[ri, k] * (a[rj, k] * inv_metric[k])
            gram[i, j] = t
    # Gaussian elimination with partial pivoting on gram[:size, :size], right-hand side lam.
    for c in range(size):
        p = c
        for i in range(c + 1, size):
            if abs(gram[i, c]) > abs(gram[p, c]):
                p = i
        if gram[p, c] == 0.0:
            return False  # singular (LAPACK's LinAlgError): dependent rows
        if p != c:
            for j in range(size):
                gram[c, j], gram[p, j] = gram[p, j], gram[c, j]
            lam[c], lam[p] = lam[p], lam[c]
        for i in range(c + 1, size):
            f = gram[i, c] / gram[c, c]
            for j in range(c, size):
                gram[i, j] -= f * gram[c, j]
            lam[i] -= f * lam[c]
    for c in range(size - 1, -1, -1):
        s = lam[c]
        for j in range(c + 1, size):
            s -= gram[c, j] * lam[j]
        lam[c] = s / gram[c, c]
    for i in range(size):
        if not lam[i] >= 0.0:
            return False
    for k in range(n):
        x[k] = y[k]
    for i in range(size):
        ri = violated[pick[i]]
        for k in range(n):
            x[k] += (a[ri, k] * inv_metric[k]) * lam[i]
    return True
