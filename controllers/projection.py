"""Projection onto the exact feasible set of §5, in the step norm's metric.

The set is the intersection of the step sets (weighted-norm ball and rotation bound per gripper),
the collision and link half-spaces and the stretching cones: all cones, so the projection is one
exact conic QP (:func:`controllers.conic.solve_qp`, Clarabel). :func:`outer_infeasible` is an
independent check with OSQP on an outer polyhedral approximation.
"""

from __future__ import annotations

import numpy as np
import osqp
from scipy import sparse

from controllers.conic import solve_qp
from controllers.constraints import ConstraintSet


def project(y: np.ndarray, constraints: ConstraintSet) -> tuple[np.ndarray, bool]:
    """The point of the feasible set nearest to ``y`` ((6G,)) in the step norm's metric
    ``|scale * (x - y)|`` (rotation weighted by the step bound's ``rotation_weight``).

    Returns ``(x, ok)``; ``ok`` is False when the set is empty (then ``x`` is the zero command, which
    satisfies the step bound and the cones).
    """
    y = np.asarray(y, float)
    if constraints.feasible(y, tol=1e-10):
        return y.copy(), True
    step = constraints.step
    # The projection onto the step sets alone (exact, per gripper): when that point satisfies the
    # other rows it is also the projection onto the whole set (a superset's projection that lands
    # in the set is the set's projection). The common case, when only the step bound binds.
    radial = step.project(y)
    if constraints.feasible(radial, tol=1e-10):
        return radial, True
    metric = np.tile(step.scale**2, constraints.num_grippers)
    x, status = solve_qp(np.diag(metric), -metric * y, constraints)
    if x is None or not constraints.feasible(x):
        return np.zeros_like(y), False
    return x, True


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
