"""Euclidean projection onto the feasible set of §5, solved with OSQP.

The set is the intersection of the step-bound balls, the collision half-spaces and the stretching
cones. OSQP handles linear constraints only, so the cones are replaced by inscribed pyramids (an
inner approximation: whatever it returns satisfies the exact cones) and the balls by tangent cuts
added where the previous solution left them (an outer approximation, refined until the ball holds;
a final radial scaling keeps the cones, which are scale invariant).
"""

from __future__ import annotations

import numpy as np
import osqp
from scipy import sparse

from controllers.constraints import ConstraintSet


def _solve_qp(y: np.ndarray, a: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray | None:
    n = len(y)
    solver = osqp.OSQP(algebra="builtin")  # naming it skips a costly search for other backends
    solver.setup(
        P=sparse.eye(n, format="csc"), q=-y, A=sparse.csc_matrix(a), l=lower, u=upper,
        verbose=False, eps_abs=1e-10, eps_rel=1e-10, polishing=False, max_iter=20000,
    )
    result = solver.solve(raise_error=False)  # a failed QP is reported in the status, handled below
    status = str(getattr(result.info, "status", "")).lower()
    if "solved" not in status or "inaccurate" in status or result.x is None:
        return None
    return np.asarray(result.x, float)


def project(y: np.ndarray, constraints: ConstraintSet, sides: int = 8, rounds: int = 4) -> tuple[np.ndarray, bool]:
    """The point of the (inner-approximated) feasible set nearest to ``y`` ((6G,)).

    Returns ``(x, ok)``; ``ok`` is False when the (inner-approximated) set is empty (then ``x`` is
    the zero command, which satisfies the step bound and the cones).
    """
    y = np.asarray(y, float)
    if constraints.feasible(y, tol=1e-10):
        return y.copy(), True
    num_g = constraints.num_grippers
    d_max = constraints.d_max
    # The projection onto the balls alone is a radial scaling; when that point satisfies the other
    # rows it is also the projection onto the whole set (a superset's projection that lands in the
    # set is the set's projection). The common case, when only the step bound binds.
    c = y.reshape(num_g, 6)
    norms = np.linalg.norm(c, axis=1)
    radial = (c * np.where(norms > d_max, d_max / np.maximum(norms, 1e-300), 1.0)[:, None]).ravel()
    if constraints.feasible(radial, tol=1e-10):
        return radial, True
    a_lin, b_lin = constraints.polyhedral(sides)
    # Box |x_i| <= d_max is implied by the ball; it keeps the first QP bounded.
    rows = [a_lin, np.eye(len(y))]
    lower = [b_lin, -np.full(len(y), d_max)]
    upper = [np.full(len(b_lin), np.inf), np.full(len(y), d_max)]
    x = y.copy()
    for _ in range(rounds):
        if constraints.feasible(x, tol=1e-10):
            return x, True
        sol = _solve_qp(y, np.vstack(rows), np.concatenate(lower), np.concatenate(upper))
        if sol is None:
            break
        x = sol
        c = x.reshape(num_g, 6)
        for g in range(num_g):
            norm = np.linalg.norm(c[g])
            if norm > d_max * (1 + 1e-12):
                cut = np.zeros(len(y))
                cut[6 * g : 6 * g + 6] = c[g] / norm
                rows.append(cut[None])
                lower.append(np.array([-np.inf]))
                upper.append(np.array([d_max]))
    # The cut solution keeps every linear row (pyramids included) but may still leave a ball by a
    # little. Step back toward a feasible anchor, the set's least-norm point, along the segment
    # between them: the linear rows hold all along it (convexity), and the step stops exactly
    # where the balls allow. (Scaling toward zero instead breaks a row that asks to back off.)
    zero = np.zeros_like(y)
    if not constraints.feasible(zero, tol=1e-10):
        anchor = _solve_qp(zero, np.vstack(rows[:2]), np.concatenate(lower[:2]), np.concatenate(upper[:2]))
    else:
        anchor = zero
    if anchor is None or not constraints.feasible(anchor, tol=1e-10):
        # Rows act on one gripper each, so the least-norm point minimises every gripper's norm:
        # if it leaves a ball, no point keeps them all.
        return zero, False
    if np.all(np.isfinite(x)):
        x = anchor + _ball_step(anchor, x, num_g, d_max) * (x - anchor)
        if constraints.feasible(x, tol=1e-10):
            return x, True
    return anchor, True


def _ball_step(start: np.ndarray, end: np.ndarray, num_g: int, d_max: float) -> float:
    """Largest t in [0, 1] with every gripper's ``|start + t (end - start)| <= d_max``; ``start``
    inside the balls."""
    a = start.reshape(num_g, 6)
    d = (end - start).reshape(num_g, 6)
    t = 1.0
    for g in range(num_g):
        dd, ad, aa = d[g] @ d[g], a[g] @ d[g], a[g] @ a[g]
        if dd > 0 and (a[g] + d[g]) @ (a[g] + d[g]) > d_max**2:
            t = min(t, (-ad + np.sqrt(max(ad * ad - dd * (aa - d_max**2), 0.0))) / dd)
    return max(0.0, t * (1.0 - 1e-12))


def outer_infeasible(constraints: ConstraintSet, sides: int = 16) -> bool:
    """True when even an outer approximation of the set (box for the balls, circumscribed pyramids
    for the cones) is empty: then no command satisfies every constraint."""
    n = 6 * constraints.num_grippers
    a_lin, b_lin = constraints.polyhedral(sides, inner=False)
    d = constraints.d_max
    a = np.vstack([a_lin, np.eye(n)])
    lower = np.concatenate([b_lin, -np.full(n, d)])
    upper = np.concatenate([np.full(len(b_lin), np.inf), np.full(n, d)])
    solver = osqp.OSQP(algebra="builtin")
    solver.setup(P=sparse.eye(n, format="csc"), q=np.zeros(n), A=sparse.csc_matrix(a), l=lower, u=upper,
                 verbose=False, eps_abs=1e-9, eps_rel=1e-9, max_iter=20000)
    status = str(solver.solve(raise_error=False).info.status).lower()
    return "infeasible" in status and "dual" not in status


def feasible_set(start: np.ndarray, constraints: ConstraintSet) -> tuple[ConstraintSet, np.ndarray, str]:
    """The constraints to optimise under and a feasible point of them.

    Normally the full set and the projection of ``start``. When no exactly feasible point is found
    (the stretching cones conflict with a collision row under the step bound), the cones are
    relaxed: step bound and collision, the safety constraints, always hold.
    """
    x, ok = project(start, constraints)
    if ok:
        return constraints, x, "ok"
    relaxed = constraints.without_cones()
    x, _ = project(start, relaxed)
    return relaxed, x, "cones relaxed (infeasible with collision and step bound)"
