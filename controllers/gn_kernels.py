"""``dirigid``'s Gauss-Newton loop as one compiled function, for the dense conic backend.

The same iteration as :func:`controllers.gauss_newton.gauss_newton` (read its docstring for the
method): linearise, solve the conic subproblem with :func:`controllers.dense_conic.solve`, stop on
the predicted decrease (first trying the Lagrangian bounds of :mod:`controllers.dual_bounds`), step
with Armijo backtracking. Here every piece is a Numba loop over preallocated arrays, so a call costs
its arithmetic instead of the Python and NumPy dispatch between a dozen small steps (measured on the
Table I tasks' replayed states: see :mod:`controllers.dirigid_nlp`).

The residual is :func:`point_residuals`, the smoothed model of
:func:`controllers.dirigid_residual.point_prediction` written out with its hand-derived Jacobian;
``tests/test_gn_kernels.py`` holds it to the CasADi function to 1e-12 and to finite differences.

A subproblem the dense method does not finish (iteration limit, numerical breakdown) ends the run
with :data:`FALLBACK`: the caller runs the Python loop instead, whose subproblems fall back to Clarabel.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from controllers import dense_conic, dual_bounds
from controllers.gauss_newton import CERTIFY_WITHIN, REFIT_WITHIN

_JIT = dict(cache=True, error_model="numpy")

OK, INFEASIBLE, FALLBACK = 0, 1, 2


@numba.njit(**_JIT)
def point_residuals(x, d_max, q, num_g, r, jac):
    """The stacked residual ``r`` (3N,) and its Jacobian ``jac`` (3N, 6G) ``dr/dx``, written in place.

    Args:
        x: (6G,) the scaled command ``dq / d_max``; d_max: the step bound [m].
        q: (N, point_rows(G)) the points' parameters (:func:`controllers.dirigid_residual.point_rows`).
        num_g: G.

    Per point ``r = sqrt(w) (delta - dp')``, ``dp' = dp + softplus(-dp.n - l) n`` with
    ``dp = sum_g trans_g exp(alpha_g (cos_g - 1)) dx_g + rot_g dth_g x lever_g`` and ``cos_g =
    d_g . dx_g / sqrt(|dx_g|^2 + eps^2)``, ``softplus(s) = (s + sqrt(s^2 + eps^2)) / 2``, ``eps =
    1e-3 d_max``. Its Jacobian: ``d(dp') = (I - sigma n n') d(dp)`` with ``sigma = (1 + s / sqrt(s^2
    + eps^2)) / 2``.
    """
    n_pts = q.shape[0]
    n = 6 * num_g
    eps = 1e-3 * d_max
    eps2 = eps * eps
    o_plane = 9 * num_g
    jl = np.empty((3, n))  # d(dp)/d(dq) of one point
    for i in range(n_pts):
        dp0 = dp1 = dp2 = 0.0
        for g in range(num_g):
            o = 9 * g
            c = 6 * g
            trans_gain, alpha_gain, rot_gain = q[i, o], q[i, o + 1], q[i, o + 2]
            u0, u1, u2 = q[i, o + 3], q[i, o + 4], q[i, o + 5]
            l0, l1, l2 = q[i, o + 6], q[i, o + 7], q[i, o + 8]
            dx0, dx1, dx2 = d_max * x[c], d_max * x[c + 1], d_max * x[c + 2]
            th0, th1, th2 = d_max * x[c + 3], d_max * x[c + 4], d_max * x[c + 5]
            norm = math.sqrt(dx0 * dx0 + dx1 * dx1 + dx2 * dx2 + eps2)
            ud = u0 * dx0 + u1 * dx1 + u2 * dx2
            e = trans_gain * math.exp(alpha_gain * (ud / norm - 1.0))
            dp0 += e * dx0 + rot_gain * (th1 * l2 - th2 * l1)
            dp1 += e * dx1 + rot_gain * (th2 * l0 - th0 * l2)
            dp2 += e * dx2 + rot_gain * (th0 * l1 - th1 * l0)
            # d(e dx)/d(dx) = e I + dx (e alpha dcos/d(dx))',  dcos/d(dx) = u / norm - ud dx / norm^3.
            ea = e * alpha_gain
            inv3 = ud / (norm * norm * norm)
            dc0, dc1, dc2 = u0 / norm - inv3 * dx0, u1 / norm - inv3 * dx1, u2 / norm - inv3 * dx2
            jl[0, c], jl[0, c + 1], jl[0, c + 2] = e + ea * dx0 * dc0, ea * dx0 * dc1, ea * dx0 * dc2
            jl[1, c], jl[1, c + 1], jl[1, c + 2] = ea * dx1 * dc0, e + ea * dx1 * dc1, ea * dx1 * dc2
            jl[2, c], jl[2, c + 1], jl[2, c + 2] = ea * dx2 * dc0, ea * dx2 * dc1, e + ea * dx2 * dc2
            # d(dth x lever)/d(dth) = -[lever]_x.
            jl[0, c + 3], jl[0, c + 4], jl[0, c + 5] = 0.0, rot_gain * l2, -rot_gain * l1
            jl[1, c + 3], jl[1, c + 4], jl[1, c + 5] = -rot_gain * l2, 0.0, rot_gain * l0
            jl[2, c + 3], jl[2, c + 4], jl[2, c + 5] = rot_gain * l1, -rot_gain * l0, 0.0
        n0, n1, n2 = q[i, o_plane], q[i, o_plane + 1], q[i, o_plane + 2]
        s = -(dp0 * n0 + dp1 * n1 + dp2 * n2) - q[i, o_plane + 3]
        root = math.sqrt(s * s + eps2)
        soft = 0.5 * (s + root)
        sigma = 0.5 * (1.0 + s / root)
        sw = math.sqrt(q[i, o_plane + 7])
        r[3 * i] = sw * (q[i, o_plane + 4] - (dp0 + soft * n0))
        r[3 * i + 1] = sw * (q[i, o_plane + 5] - (dp1 + soft * n1))
        r[3 * i + 2] = sw * (q[i, o_plane + 6] - (dp2 + soft * n2))
        scale = -sw * d_max
        for col in range(n):
            nj = sigma * (n0 * jl[0, col] + n1 * jl[1, col] + n2 * jl[2, col])
            jac[3 * i, col] = scale * (jl[0, col] - n0 * nj)
            jac[3 * i + 1, col] = scale * (jl[1, col] - n1 * nj)
            jac[3 * i + 2, col] = scale * (jl[2, col] - n2 * nj)


@numba.njit(**_JIT)
def fill_point_parameters(index, theta, beta, alpha_gain, w_r, d_unit, lever, near_limit, dist, normal, far,
                          delta, weight, out):
    """The rows of :func:`controllers.dirigid_residual.point_parameters` for the points ``index``, into
    ``out`` (N, point_rows(G)): per gripper ``theta beta``, ``alpha_gain``, ``theta w_r``, ``d_unit``
    (3), ``r`` (3); the plane (normal and ``max(dist, 0)`` where ``dist < near_limit``, else none at
    ``far``), ``delta`` (3) and ``weight``. ``dist`` and ``normal`` are (0,) and (0, 3) without obstacles."""
    num_g = theta.shape[1]
    o = 9 * num_g
    has_planes = dist.size > 0
    for k in range(index.size):
        i = index[k]
        for g in range(num_g):
            c = 9 * g
            out[k, c] = theta[i, g] * beta[i, g]
            out[k, c + 1] = alpha_gain[i, g]
            out[k, c + 2] = theta[i, g] * w_r[i, g]
            for j in range(3):
                out[k, c + 3 + j] = d_unit[i, g, j]
                out[k, c + 6 + j] = lever[i, g, j]
        if has_planes and dist[i] < near_limit:
            for j in range(3):
                out[k, o + j] = normal[i, j]
            out[k, o + 3] = max(dist[i], 0.0)
        else:
            for j in range(3):
                out[k, o + j] = 0.0
            out[k, o + 3] = far
        for j in range(3):
            out[k, o + 4 + j] = delta[i, j]
        out[k, o + 7] = weight[i]


@numba.njit(**_JIT)
def _dot(a, b):
    acc = 0.0
    for i in range(a.size):
        acc += a[i] * b[i]
    return acc


@numba.njit(**_JIT)
def _quad(h, x):
    """x' h x."""
    n = x.size
    acc = 0.0
    for i in range(n):
        row = 0.0
        for j in range(n):
            row += h[i, j] * x[j]
        acc += x[i] * row
    return acc


@numba.njit(**_JIT)
def _model(jac, r, x, ridge, h, g, q):
    """``h = 2 J'J + ridge mean(diag) I``, ``g = 2 J'r``, ``q = g - h x`` (the subproblem's data)."""
    m, n = jac.shape
    for i in range(n):
        for j in range(i + 1):
            acc = 0.0
            for k in range(m):
                acc += jac[k, i] * jac[k, j]
            h[i, j] = h[j, i] = 2.0 * acc
    trace = 0.0
    for i in range(n):
        trace += h[i, i]
    shift = ridge * max(trace / n, 1e-12)
    for i in range(n):
        h[i, i] += shift
    for i in range(n):
        acc = 0.0
        for k in range(m):
            acc += jac[k, i] * r[k]
        g[i] = 2.0 * acc
    for i in range(n):
        acc = 0.0
        for j in range(n):
            acc += h[i, j] * x[j]
        q[i] = g[i] - acc


@numba.njit(**_JIT)
def gauss_newton(q_points, d_max, x0, feasible, a, b, nl, sizes, num_g, qp_tol, qp_max_iter, z, has_z,
                 lin, soc_rows, step_heads, rot_heads, scale2, rows_d, radius, rot_radius, max_iter, rtol, ridge,
                 armijo, shrink, max_backtracks):
    """Gauss-Newton from ``x0`` (feasible or not) on :func:`point_residuals` over the set ``b - A x in K``.

    Args:
        q_points: (N, point_rows(G)) the points' parameters; d_max [m]; x0: (6G,) the start.
        a, b, nl, sizes, num_g, qp_tol, qp_max_iter: the subproblems' rows, cones and settings, as
            :func:`controllers.dense_conic.solve` takes them.
        z: (m,) the last solved subproblem's dual (this set's structure), used by the Lagrangian
            bound when ``has_z``; lin, soc_rows, step_heads, rot_heads, scale2, rows_d, radius,
            rot_radius: the blocks' layout and scale for the bounds (:class:`controllers.conic.ConicQP`).
        max_iter, rtol, ridge, armijo, shrink, max_backtracks: as
            :func:`controllers.gauss_newton.gauss_newton`.

    Returns:
        ``(status, x, f, solves, evals, qp_iterations, z, has_z, farkas)``: :data:`OK`,
        :data:`INFEASIBLE` (the first subproblem's set is empty; ``x`` the start) or :data:`FALLBACK`;
        the last iterate and its objective; subproblems solved, residual evaluations, interior-point
        iterations; the last solve's dual; the dual proving the set empty (empty unless INFEASIBLE).
    """
    n = x0.size
    m_res = 3 * q_points.shape[0]
    x = x0.copy()
    r, jac = np.empty(m_res), np.empty((m_res, n))
    rt, jt = np.empty(m_res), np.empty((m_res, n))
    point_residuals(x, d_max, q_points, num_g, r, jac)
    f = _dot(r, r)
    evals, solves, qp_iterations, status = 1, 0, 0, OK
    h, g, qv = np.empty((n, n)), np.empty(n), np.empty(n)
    trial = np.empty(n)
    d = np.empty(n)
    a_lin, a_soc = a[:nl], a[b.size - soc_rows.size :]
    b_lin, b_soc = b[lin], b[soc_rows]
    z_last = z.copy()
    farkas = np.zeros(0)
    predicted = np.inf
    while solves < max_iter:
        _model(jac, r, x, ridge, h, g, qv)
        if has_z and predicted <= CERTIFY_WITHIN * rtol * f:
            model = 0.5 * _quad(h, x) + _dot(qv, x)
            gap = model - dual_bounds.previous_dual_bound(h, qv, z_last, lin, soc_rows, step_heads, rot_heads,
                                                          a_lin, a_soc, b, scale2, rows_d, radius, rot_radius)
            if gap <= rtol * f:
                break
            if gap <= REFIT_WITHIN * rtol * f and model - dual_bounds.refitted_bound(
                    h, qv, x, a_lin, b_lin, a_soc, b_soc, scale2, radius, rot_radius, 1e-6) <= rtol * f:
                break
        sub, y, _, zs, its = dense_conic.solve(h, qv, a, b, nl, sizes, num_g, qp_tol, qp_max_iter)
        solves += 1
        qp_iterations += its
        if sub == dense_conic.INFEASIBLE:
            status = INFEASIBLE
            farkas = zs.copy()
            break
        if sub != dense_conic.SOLVED:
            status = FALLBACK
            break
        z_last[:] = zs
        has_z = True
        for j in range(n):
            d[j] = y[j] - x[j]
        if not feasible:  # the first feasible point: take it whatever its objective
            x[:] = y
            feasible = True
            point_residuals(x, d_max, q_points, num_g, r, jac)
            f = _dot(r, r)
            evals += 1
            predicted = 0.0
            continue
        slope = _dot(g, d)
        predicted = -(slope + 0.5 * _quad(h, d))
        if predicted <= rtol * f:
            break
        t, accepted = 1.0, False
        ft = f
        for _ in range(max_backtracks):
            for j in range(n):
                trial[j] = x[j] + t * d[j]
            point_residuals(trial, d_max, q_points, num_g, rt, jt)
            evals += 1
            ft = _dot(rt, rt)
            if ft <= f + armijo * t * slope:
                accepted = True
                break
            t *= shrink
        if not accepted:
            break
        x[:] = trial
        r, rt = rt, r
        jac, jt = jt, jac
        f = ft
    return status, x, f, solves, evals, qp_iterations, z_last, has_z, farkas
