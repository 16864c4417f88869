"""The exact feasible set of §5 as a conic program, and convex QPs over it solved with Clarabel.

Every constraint of a :class:`~controllers.constraints.ConstraintSet` is a cone in the command
``dq`` ((6G,)):

- the step bound per gripper: ``|[dx, w dth]| <= d_max`` (SOC of size 7) and ``|dth| <= max_rotation``
  (SOC of size 4);
- each stretching cone ``u . v >= c |v|`` with ``v = M dq_g`` the grasped point's motion: ``[u . v,
  c v]`` in SOC(4) (a half-space when ``c = 0``);
- the collision, link and stretching rows ``a . dq >= b``: the non-negative cone.

:func:`solve_qp` minimises ``1/2 dq' H dq + g' dq`` over that set exactly (no pyramids, no tangent
cuts). The problem is posed in ``x = dq / d_max`` so that Clarabel sees numbers of order one, and
every constraint is tightened by ``tighten`` (in ``dq`` units) so that the answer passes the exact
check :meth:`ConstraintSet.violation` despite the solver's own tolerance.
"""

from __future__ import annotations

import clarabel
import numpy as np
from scipy import sparse

from controllers.constraints import ConstraintSet

_INFEASIBLE = (clarabel.SolverStatus.PrimalInfeasible, clarabel.SolverStatus.AlmostPrimalInfeasible)
_SOLVED = (clarabel.SolverStatus.Solved, clarabel.SolverStatus.AlmostSolved)


def _settings() -> clarabel.DefaultSettings:
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    settings.max_threads = 1  # a dozen variables: threads only cost
    settings.tol_gap_abs = settings.tol_gap_rel = 1e-10
    settings.tol_feas = 1e-10
    return settings


def conic_rows(cons: ConstraintSet, tighten: float = 1e-9) -> tuple[np.ndarray, np.ndarray, list]:
    """``(A, b, cones)`` with ``b - A x`` in ``cones`` exactly when ``dq = d_max x`` is in the set
    (each constraint tightened by ``tighten`` [m]).

    Order of the blocks: linear rows (one non-negative cone), then per gripper the step SOC(7) and
    the rotation SOC(4), then one SOC(4) per stretching cone.
    """
    step = cons.step
    d = step.d_max
    n = 6 * cons.num_grippers
    blocks_a, blocks_b, cones = [], [], []
    a_lin, b_lin = cons.linear_rows()
    half_rows, half_rhs = [], []
    for k in cons.cones:
        if k.cos_half <= 0.0:  # a half-angle of 90 degrees: the half-space u . v >= 0
            row = np.zeros(n)
            row[6 * k.gripper : 6 * k.gripper + 6] = k.axis @ k.motion_map
            half_rows.append(row)
            half_rhs.append(0.0)
    if half_rows:
        a_lin, b_lin = np.vstack([a_lin, half_rows]), np.concatenate([b_lin, half_rhs])
    if len(b_lin):
        # a . dq >= b + t  <=>  (b + t) - (a d) . x <= 0  <=>  s = -(b + t) + (a d) . x >= 0
        blocks_a.append(-a_lin * d)
        blocks_b.append(-(b_lin + tighten))
        cones.append(clarabel.NonnegativeConeT(len(b_lin)))
    scale = step.scale
    for g in range(cons.num_grippers):
        cols = slice(6 * g, 6 * g + 6)
        a = np.zeros((7, n))
        a[1:, cols] = -np.diag(scale) * d
        blocks_a.append(a)
        blocks_b.append(np.r_[d - tighten, np.zeros(6)])
        cones.append(clarabel.SecondOrderConeT(7))
        a = np.zeros((4, n))
        a[1:, 6 * g + 3 : 6 * g + 6] = -np.eye(3) * d
        blocks_a.append(a)
        blocks_b.append(np.r_[step.max_rotation - tighten, np.zeros(3)])
        cones.append(clarabel.SecondOrderConeT(4))
    for k in cons.cones:
        if k.cos_half <= 0.0:
            continue
        # [u . v ; c' v] in SOC, c' = c (1 + 1e-6): slightly inside the exact cone, zero still in it.
        m = np.zeros((3, n))
        m[:, 6 * k.gripper : 6 * k.gripper + 6] = k.motion_map * d
        a = np.vstack([-(k.axis @ m)[None], -k.cos_half * (1.0 + 1e-6) * m])
        blocks_a.append(a)
        blocks_b.append(np.zeros(4))
        cones.append(clarabel.SecondOrderConeT(4))
    return np.vstack(blocks_a), np.concatenate(blocks_b), cones


def solve_qp(hessian: np.ndarray, gradient: np.ndarray, cons: ConstraintSet,
             tighten: float = 1e-9) -> tuple[np.ndarray | None, str]:
    """``argmin 1/2 dq' H dq + g' dq`` over the exact set ``cons``.

    Args:
        hessian: (6G, 6G) symmetric positive semi-definite ``H``; gradient: (6G,) ``g``.
        cons: the constraint set.
        tighten: margin [m] by which every constraint is tightened.

    Returns:
        ``(dq, status)``: ``status`` is ``"ok"``, ``"infeasible"`` (the set is empty; ``dq`` None)
        or the solver's status when it failed (``dq`` None).
    """
    d = cons.d_max
    a, b, cones = conic_rows(cons, tighten)
    p = sparse.triu(sparse.csc_matrix(np.asarray(hessian, float) * d * d), format="csc")
    q = np.asarray(gradient, float) * d
    solution = clarabel.DefaultSolver(p, q, sparse.csc_matrix(a), b, cones, _settings()).solve()
    if solution.status in _INFEASIBLE:
        return None, "infeasible"
    if solution.status not in _SOLVED:
        return None, f"clarabel: {solution.status}"
    return np.asarray(solution.x, float) * d, "ok"
