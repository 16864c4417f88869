"""Projection onto the exact feasible set of §5, in the step norm's metric.

The set is the intersection of the step sets (weighted-norm ball and rotation bound per gripper),
the collision and link half-spaces and the stretching cones: all cones, so the projection is one
exact conic QP (:func:`controllers.conic.solve_qp`, dense backend). Before that QP, two exact shortcuts:
a point's projection onto a superset of the set that lands in the set is the set's projection, so
the projection onto the step sets alone (:meth:`StepBound.project`) and onto the linear rows alone
(:func:`_row_projection`) are tried first. :func:`outer_infeasible` is an independent check with OSQP
on an outer polyhedral approximation.
"""

from __future__ import annotations

import numpy as np
import osqp
from scipy import sparse

from controllers.conic import solve_qp
from controllers.constraints import ConstraintSet
from controllers.projection_kernels import row_projection


def project(y: np.ndarray, constraints: ConstraintSet) -> tuple[np.ndarray, bool]:
    """The point of the feasible set nearest to ``y`` ((6G,)) in the step norm's metric
    ``|scale * (x - y)|`` (rotation weighted by the step bound's ``rotation_weight``).

    Returns ``(x, ok)``; ``ok`` is False when the set is empty (then ``x`` is the zero command, which
    satisfies the step bound and the cones).
    """
    y = np.asarray(y, float)
    margins = constraints.margins(y)
    if float(margins.max()) <= 1e-10:
        return y.copy(), True
    step = constraints.step
    # The projection onto the step sets alone (exact, per gripper): when that point satisfies the
    # other rows it is also the projection onto the whole set (a superset's projection that lands
    # in the set is the set's projection). The common case, when only the step bound binds. A point
    # inside the step sets is its own projection there, and already failed.
    if float(margins[: 2 * constraints.num_grippers].max()) > 0.0:
        radial = step.project(y)
        if constraints.feasible(radial, tol=1e-10):
            return radial, True
    rows = _row_projection(y, constraints)
    if rows is not None:
        return rows, True
    metric = np.tile(step.scale**2, constraints.num_grippers)
    # The dense interior-point method (Clarabel where it does not converge): a fresh Clarabel
    # problem per projection cost 1-4 ms (setup, patterns), most of a controller call that needed one.
    x, status = solve_qp(np.diag(metric), -metric * y, constraints, backend="dense")
    if x is None or not constraints.feasible(x):
        return np.zeros_like(y), False
    return x, True


# Rows violated at the point beyond which the row shortcut is not tried (its subsets grow as 2^k).
ROW_SHORTCUT_MAX_ROWS = 4
ROW_SHORTCUT_MAX_ACTIVE = 3


def _row_projection(y: np.ndarray, constraints: ConstraintSet, tighten: float = 1e-9) -> np.ndarray | None:
    """The projection of ``y`` onto the set when it is the projection onto the linear rows alone, else None.

    Measured on ``rope.wrapping_cylinder`` (``dirigid``'s own episode, seed 0): of the 281 points the
    controller projected that were neither feasible nor fixed by the step bound alone (mostly the
    reversal damping's least motion, with a stretched path's row asking for motion), 227 were
    projected here, each without a conic solve, and every one was nearer its point than Clarabel's
    answer (by 3e-10 to 5e-6 m: the QP stops at its tolerance).

    How: the projection onto ``{x: A_S x = b_S}`` for a subset ``S`` of the rows violated at ``y``
    (at most :data:`ROW_SHORTCUT_MAX_ACTIVE` of at most :data:`ROW_SHORTCUT_MAX_ROWS`), in the step
    norm's metric ``M``: ``x = y + M^-1 A_S' lam`` with ``(A_S M^-1 A_S') lam = b_S - A_S y``. With
    ``lam >= 0`` and every other row met, that is the KKT point of the projection onto all the rows
    (a superset of the set); if ``x`` also meets the step bound and the cones, it is the set's
    projection. The rows are aimed at ``b_S + tighten`` [m], as the QP tightens them. One compiled
    loop (:func:`controllers.projection_kernels.row_projection`).
    """
    step = constraints.step
    found, x = row_projection(np.ascontiguousarray(y, float), step.scale**2, tighten, ROW_SHORTCUT_MAX_ROWS,
                              ROW_SHORTCUT_MAX_ACTIVE, 1e-10, step.d_max, step.rotation_weight**2,
                              step.max_rotation, *constraints.packed())
    return np.asarray(x, float) if found else None


def outer_infeasible(constraints: ConstraintSet, sides: int = 16) -> bool:
    """True when even an outer approximation of the set (box for the balls, circumscribed pyramids
    for the cones) is empty: then no command satisfies every constraint."""
    n = 6 * constraints.num_grippers
    a_lin, b_lin = constraints.polyhedral(sides, inner=False)
    step = constraints.step
    box = np.tile(np.r_[np.full(3, step.d_max), np.full(3, step.max_rotation)], constraints.num_grippers)
    a = np.vstack([a_lin, np.eye(n)])
    lower = np.concatenate([b_lin, -box])
    upper = np.concatenate([np.full(len(b_lin), np.inf), box])
    solver = osqp.OSQP(algebra="builtin")
    solver.setup(P=sparse.eye(n, format="csc"), q=np.zeros(n), A=sparse.csc_matrix(a), l=lower, u=upper,
                 verbose=False, eps_abs=1e-9, eps_rel=1e-9, max_iter=20000)
    status = str(solver.solve(raise_error=False).info.status).lower()
    return "infeasible" in status and "dual" not in status


def feasible_set(start: np.ndarray, constraints: ConstraintSet) -> tuple[ConstraintSet, np.ndarray, str]:
    """The constraints to optimise under and a feasible point of them.

    Normally the full set and the projection of ``start``. When the set is empty (the stretching
    constraints conflict with a collision row under the step bound, or with each other), they are
    relaxed in the order of :meth:`ConstraintSet.relaxations`: step bound and collision, the safety
    constraints, always hold.
    """
    for status, cons in constraints.relaxations():
        x, ok = project(start, cons)
        if ok:
            return cons, x, status
    return cons, x, status
