"""Gauss-Newton with exact convex subproblems, for ``min |r(x)|^2`` over a convex set.

Each iteration linearises the residual at the iterate ``x`` (``r``, ``J``), and solves the convex
model over the whole feasible set (a conic QP, :class:`controllers.conic.ConicQP`)::

    y = argmin_y  1/2 y' H y + (g - H x)' y,     H = 2 J'J + ridge I,   g = 2 J' r,

then steps ``x <- x + t (y - x)`` with Armijo backtracking on the true objective. ``x`` and ``y``
are feasible, so every iterate is (the set is convex): no projection, no merit function. An
infeasible start is replaced by the first ``y``. Stops when the model predicts a decrease below
``rtol * f`` (proved without a solve when a lower bound of the subproblem, e.g. the Lagrangian bound
of the last subproblem's dual, suffices), when the line search fails, or after ``max_iter``
subproblems.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np

CERTIFY_WITHIN = 1e4  # try the lower bound once the predicted decrease is within this of the threshold
# Refit the bound's multipliers at the iterate when the last solve's fell short by at most this factor
# of the threshold: measured on the four Table I tasks (60 states each), a refit proved convergence at
# about half of those tries on the cloth tasks and seldom beyond the factor.
REFIT_WITHIN = 10.0


@dataclasses.dataclass(frozen=True)
class GaussNewtonResult:
    """Attributes:
        x: (n,) the last iterate (feasible unless ``status`` says otherwise).
        f: ``|r(x)|^2`` at it.
        iterations: subproblems solved.
        evals: residual evaluations.
        status: ``"ok"``, ``"infeasible"`` (the first subproblem found the set empty; ``x`` is the
            start) or the subproblem solver's failure.
    """

    x: np.ndarray
    f: float
    iterations: int
    evals: int
    status: str


def gauss_newton(residual: Callable, subproblem: Callable, x0: np.ndarray, feasible: bool, max_iter: int = 20,
                 rtol: float = 1e-7, ridge: float = 1e-9, armijo: float = 1e-4, shrink: float = 0.5,
                 max_backtracks: int = 12, lower_bound: Callable | None = None,
                 refit_bound: Callable | None = None) -> GaussNewtonResult:
    """Gauss-Newton from ``x0`` (feasible or not: ``feasible``).

    Args:
        residual: ``x (n,) -> (r (M,), J (M, n))``; the arrays may be overwritten by the next call
            (only the accepted trial's are kept).
        subproblem: ``(P (n, n), q (n,)) -> (y (n,) or None, status)``, the minimiser of
            ``1/2 y'Py + q'y`` over the feasible set.
        x0: (n,) start; feasible: whether it is in the set.
        max_iter: subproblems at most; rtol: stop when the predicted decrease is ``<= rtol * f``.
        ridge: added to ``H``'s diagonal, relative to its mean diagonal (the model is singular
            along directions no weighted point feels, e.g. rotations of a gripper about its grasp).
        armijo, shrink, max_backtracks: the backtracking line search on ``f``.
        lower_bound: optional ``(P, q) -> float``, a lower bound on the subproblem's minimum (e.g. a
            Lagrangian bound from the last subproblem's dual): when it already proves the predicted
            decrease below ``rtol * f``, the iteration stops without solving the subproblem. Tried
            when the last predicted decrease was near the threshold, and right after an infeasible
            start was replaced (the replacing subproblem was posed at the start, not at ``x``).
        refit_bound: optional ``(P, q, x) -> float``, a second, dearer lower bound with multipliers
            fitted at ``x``, tried when ``lower_bound`` falls short by at most ``REFIT_WITHIN``.

    A bound only stops the iteration where the subproblem's solve would have stopped it (a predicted
    decrease below ``rtol * f`` takes no step), so the bounds save solves without choosing another
    iterate. (With Clarabel, answers after a data update depend, at the 1e-11 level, on what the
    problem solved before, so skipping solves may move later answers by that much.)
    """
    x = np.asarray(x0, float).copy()
    r, jac = residual(x)
    f = float(r @ r)
    evals, solves, status = 1, 0, "ok"
    predicted = np.inf  # the last subproblem's predicted decrease
    n = len(x)
    while solves < max_iter:
        h = 2.0 * (jac.T @ jac)
        # The diagonal as a strided view (the same additions as through h.flat, without its iterator).
        diagonal = h.reshape(-1)[:: n + 1]
        diagonal += ridge * max(np.trace(h) / n, 1e-12)
        g = 2.0 * (jac.T @ r)
        q = g - h @ x
        # The model's value at x minus a lower bound of its minimum bounds the predicted decrease.
        # Tried only when the last decrease was within CERTIFY_WITHIN of the threshold: measured,
        # each predicted decrease is 0.001 to 0.6 times the last, so earlier tries almost never succeed.
        if lower_bound is not None and predicted <= CERTIFY_WITHIN * rtol * f:
            model = 0.5 * float(x @ h @ x) + float(q @ x)
            gap = model - lower_bound(h, q)
            if gap <= rtol * f:
                break
            if (refit_bound is not None and gap <= REFIT_WITHIN * rtol * f
                    and model - refit_bound(h, q, x) <= rtol * f):
                break
        y, sub = subproblem(h, q)
        solves += 1
        if y is None:
            status = sub
            break
        d = y - x
        if not feasible:  # the first feasible point: take it whatever its objective
            x, feasible = y, True
            r, jac = residual(x)
            f, evals = float(r @ r), evals + 1
            predicted = 0.0  # no prediction at x yet: let the bounds try before the next solve
            continue
        slope = float(g @ d)
        predicted = -(slope + 0.5 * float(d @ h @ d))
        if predicted <= rtol * f:
            break
        t, accepted = 1.0, False
        for _ in range(max_backtracks):
            rt, jt = residual(x + t * d)
            evals += 1
            ft = float(rt @ rt)
            if ft <= f + armijo * t * slope:
                accepted = True
                break
            t *= shrink
        if not accepted:  # no decrease along a descent direction: x is stationary to rounding
            break
        x, r, jac, f = x + t * d, rt, jt, ft
    return GaussNewtonResult(x, f, solves, evals, status)
