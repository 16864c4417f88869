"""A dense primal-dual interior-point solver for the tiny conic QPs of :mod:`controllers.conic`.

    min 1/2 x' P x + q' x   s.t.   s = b - A x in K,   K = R+^nl x SOC(k_1) x ... x SOC(k_C),

with ``n = 6G`` variables (a dozen) and a few dozen rows, where a general sparse solver's
per-iteration and per-call overheads dominate. The method is the standard one of the
cone-programming literature (Vandenberghe's "The CVXOPT linear and quadratic cone program
solvers", 2010): an infeasible-start path-following method on the central path, Nesterov-Todd
scaling ``W`` per cone (``W z = W^-1 s = lam``), Mehrotra's predictor-corrector, each Newton system
reduced to the normal equations ``(P + A' W^-2 A) dx = r`` and solved by a Cholesky factorisation.
Everything is a compiled loop (Numba) over preallocated arrays: measured on 1,095 subproblems of
the four Table I tasks, 5-11 us an iteration and 0.06-0.13 ms a solve, against Clarabel's 0.11-0.30
ms (the objectives agree to 1e-8 of the scaled objective, see :mod:`tests.test_dense_conic`).

An empty set is reported only with a proof: the dual iterate ``z`` (in the self-dual ``K``) gives
``z'(b - A x) >= 0`` for every feasible ``x``, and over the step balls ``|S x_g| <= r_g`` (the first
``2G`` second-order cones, as :func:`controllers.conic.conic_rows` orders them) ``(A'z)'x >=
-sum_g r_g |S^-1 (A'z)_g|``; so ``b'z + sum_g r_g |S^-1 (A'z)_g| < 0`` certifies that no ``x`` is
feasible. Anything else that does not converge (iteration limit, a numerical breakdown) is reported
as such, and the caller falls back to Clarabel.

Statuses: :data:`SOLVED`, :data:`INFEASIBLE`, :data:`MAX_ITER`, :data:`NUMERICAL`.
"""

from __future__ import annotations

import numba
import numpy as np

from controllers.cholesky_kernels import factor, solve_factored

# Division by zero gives inf/nan (checked) instead of raising inside the loop.
_JIT = dict(cache=True, error_model="numpy")

SOLVED, INFEASIBLE, MAX_ITER, NUMERICAL = 0, 1, 2, 3


@numba.njit(**_JIT)
def _soc_step(u, du, o, k):
    """The largest ``t`` keeping ``u + t du`` in the second-order cone of rows ``o:o+k`` (inf if
    unbounded): the first positive root of ``(u0 + t du0)^2 - |u1 + t du1|^2`` or of ``u0 + t du0``."""
    c = u[o] * u[o]
    b = u[o] * du[o]
    a = du[o] * du[o]
    for i in range(o + 1, o + k):
        c -= u[i] * u[i]
        b -= u[i] * du[i]
        a -= du[i] * du[i]
    b *= 2.0
    amax = np.inf
    if du[o] < 0.0:
        amax = -u[o] / du[o]
    if abs(a) < 1e-300:
        if b < 0.0:
            r = -c / b
            if r < amax:
                amax = r
        return amax
    disc = b * b - 4.0 * a * c
    if disc < 0.0:
        return amax
    sq = np.sqrt(disc)
    t = -0.5 * (b + sq) if b >= 0.0 else -0.5 * (b - sq)
    r1 = t / a
    if r1 > 0.0 and r1 < amax:
        amax = r1
    if t != 0.0:
        r2 = c / t
        if r2 > 0.0 and r2 < amax:
            amax = r2
    return amax


@numba.njit(**_JIT)
def _max_step(s, ds, z, dz, nl, offs, sizes):
    """The largest step keeping both ``s + t ds`` and ``z + t dz`` in ``K``."""
    a = np.inf
    for i in range(nl):
        if ds[i] < 0.0:
            r = -s[i] / ds[i]
            if r < a:
                a = r
        if dz[i] < 0.0:
            r = -z[i] / dz[i]
            if r < a:
                a = r
    for j in range(len(sizes)):
        r = _soc_step(s, ds, offs[j], sizes[j])
        if r < a:
            a = r
        r = _soc_step(z, dz, offs[j], sizes[j])
        if r < a:
            a = r
    return a


@numba.njit(**_JIT)
def _scaling(s, z, nl, offs, sizes, wl, beta, v, lam):
    """Nesterov-Todd scaling at interior ``s``, ``z``: ``wl`` (nl,) the diagonal ``sqrt(s/z)``; per
    second-order cone ``W = beta (2 v v' - J)`` (``J = diag(1, -1, ...)``, ``v'Jv = 1``, ``v`` the
    Jordan square root of the normalised scaling point, kept in that cone's rows of ``v``);
    ``lam = W z``. False if ``s`` or ``z`` left the interior (rounding)."""
    for i in range(nl):
        if not (s[i] > 0.0 and z[i] > 0.0):
            return False
        wl[i] = np.sqrt(s[i] / z[i])
        lam[i] = np.sqrt(s[i] * z[i])
    for j in range(len(sizes)):
        o, k = offs[j], sizes[j]
        sd = s[o] * s[o]
        zd = z[o] * z[o]
        for i in range(o + 1, o + k):
            sd -= s[i] * s[i]
            zd -= z[i] * z[i]
        if not (sd > 0.0 and zd > 0.0):
            return False
        sd = np.sqrt(sd)
        zd = np.sqrt(zd)
        beta[j] = np.sqrt(sd / zd)
        dot = 0.0
        for i in range(o, o + k):
            dot += (s[i] / sd) * (z[i] / zd)
        gam = np.sqrt(0.5 * (1.0 + dot))
        w0 = (s[o] / sd + z[o] / zd) / (2.0 * gam)
        cv = 1.0 / np.sqrt(2.0 * (w0 + 1.0))
        v[o] = (w0 + 1.0) * cv
        for i in range(o + 1, o + k):
            v[i] = (s[i] / sd - z[i] / zd) / (2.0 * gam) * cv
    _apply_w(z, nl, offs, sizes, wl, beta, v, lam, False)
    return True


@numba.njit(**_JIT)
def _apply_w(u, nl, offs, sizes, wl, beta, v, out, inverse):
    """out = W u (or W^-1 u)."""
    for i in range(nl):
        out[i] = u[i] / wl[i] if inverse else u[i] * wl[i]
    for j in range(len(sizes)):
        o, k = offs[j], sizes[j]
        if inverse:
            # (1/beta) (2 Jv (Jv)'u - J u)
            t = v[o] * u[o]
            for i in range(o + 1, o + k):
                t -= v[i] * u[i]
            out[o] = (2.0 * v[o] * t - u[o]) / beta[j]
            for i in range(o + 1, o + k):
                out[i] = (-2.0 * v[i] * t + u[i]) / beta[j]
        else:
            t = 0.0
            for i in range(o, o + k):
                t += v[i] * u[i]
            out[o] = beta[j] * (2.0 * v[o] * t - u[o])
            for i in range(o + 1, o + k):
                out[i] = beta[j] * (2.0 * v[i] * t + u[i])


@numba.njit(**_JIT)
def _winv_cols(a, nl, offs, sizes, wl, beta, v, out):
    """out = W^-1 A, column by column on each block (m, n)."""
    m, n = a.shape
    for i in range(nl):
        inv = 1.0 / wl[i]
        for c in range(n):
            out[i, c] = a[i, c] * inv
    for j in range(len(sizes)):
        o, k = offs[j], sizes[j]
        ib = 1.0 / beta[j]
        for c in range(n):
            t = v[o] * a[o, c]
            for i in range(o + 1, o + k):
                t -= v[i] * a[i, c]
            out[o, c] = (2.0 * v[o] * t - a[o, c]) * ib
            for i in range(o + 1, o + k):
                out[i, c] = (-2.0 * v[i] * t + a[i, c]) * ib


@numba.njit(**_JIT)
def _jprod(u, w, nl, offs, sizes, out):
    """The Jordan product ``u o w`` (per SOC: ``(u'w, u0 w1 + w0 u1)``)."""
    for i in range(nl):
        out[i] = u[i] * w[i]
    for j in range(len(sizes)):
        o, k = offs[j], sizes[j]
        acc = 0.0
        for i in range(o, o + k):
            acc += u[i] * w[i]
        out[o] = acc
        for i in range(o + 1, o + k):
            out[i] = u[o] * w[i] + w[o] * u[i]


@numba.njit(**_JIT)
def _jdiv(lam, r, nl, offs, sizes, out):
    """``x`` with ``lam o x = r``, ``lam`` interior."""
    for i in range(nl):
        out[i] = r[i] / lam[i]
    for j in range(len(sizes)):
        o, k = offs[j], sizes[j]
        l0 = lam[o]
        det = l0 * l0
        lv = 0.0
        for i in range(o + 1, o + k):
            det -= lam[i] * lam[i]
            lv += lam[i] * r[i]
        x0 = (l0 * r[o] - lv) / det
        out[o] = x0
        for i in range(o + 1, o + k):
            out[i] = (r[i] - x0 * lam[i]) / l0


@numba.njit(**_JIT)
def _shift_into(u, nl, offs, sizes):
    """``u + (1 - e_min) e`` when ``u``'s smallest cone eigenvalue ``e_min`` is not positive: the
    starting point's shift into the interior."""
    mn = np.inf
    for i in range(nl):
        if u[i] < mn:
            mn = u[i]
    for j in range(len(sizes)):
        o, k = offs[j], sizes[j]
        nr = 0.0
        for i in range(o + 1, o + k):
            nr += u[i] * u[i]
        ev = u[o] - np.sqrt(nr)
        if ev < mn:
            mn = ev
    if mn <= 0.0:
        t = 1.0 - mn
        for i in range(nl):
            u[i] += t
        for j in range(len(sizes)):
            u[offs[j]] += t


@numba.njit(**_JIT)
def _certified_empty(a, b, z, nl, offs, sizes, num_g):
    """Whether z proves the set empty: for feasible x, z'(b - A x) >= 0 (z in K), and over the step
    balls |S x_g| <= r_g (the first 2G SOCs) min (A'z)'x >= -sum r_g |S^-1 (A'z)_g|."""
    m, n = a.shape
    c = a.T @ z
    bound = b @ z
    scale = 0.0
    for i in range(m):
        scale += abs(b[i] * z[i])
    for g in range(num_g):
        o = offs[2 * g]
        r = b[o]
        acc = 0.0
        for t in range(6):
            sg = -a[o + 1 + t, 6 * g + t]
            if not sg > 0.0:
                return False
            acc += (c[6 * g + t] / sg) ** 2
        bound += r * np.sqrt(acc)
        scale += abs(r) * np.sqrt(acc)
    return bound < -1e-9 * scale


@numba.njit(**_JIT)
def certifies_empty(a, b, z, nl, sizes, num_g):
    """Whether ``z`` (m,) proves the set ``b - A x in K`` empty (:func:`_certified_empty`): a dual
    that certified an earlier set of the same structure empty, tried on new data before a solve."""
    offs = np.empty(len(sizes), np.int64)
    o = nl
    for j in range(len(sizes)):
        offs[j] = o
        o += sizes[j]
    for i in range(nl):
        if z[i] < 0.0:
            return False
    for j in range(len(sizes)):
        t = 0.0
        for i in range(offs[j] + 1, offs[j] + sizes[j]):
            t += z[i] * z[i]
        if z[offs[j]] < np.sqrt(t):
            return False
    return _certified_empty(a, b, z, nl, offs, sizes, num_g)


@numba.njit(**_JIT)
def _matvec(a, x, out):
    """``out = a x`` (loops: a dozen columns, cheaper than a BLAS call)."""
    m, n = a.shape
    for i in range(m):
        acc = 0.0
        for j in range(n):
            acc += a[i, j] * x[j]
        out[i] = acc


@numba.njit(**_JIT)
def _matTvec(a, y, out):
    """``out = a' y``."""
    m, n = a.shape
    for j in range(n):
        out[j] = 0.0
    for i in range(m):
        yi = y[i]
        if yi != 0.0:
            for j in range(n):
                out[j] += a[i, j] * yi


@numba.njit(**_JIT)
def _gram(p, bw, h):
    """h = p + bw' bw (lower triangle filled, the Cholesky reads it)."""
    m, n = bw.shape
    for i in range(n):
        for j in range(i + 1):
            h[i, j] = p[i, j]
    for r in range(m):
        for i in range(n):
            bi = bw[r, i]
            if bi != 0.0:
                for j in range(i + 1):
                    h[i, j] += bi * bw[r, j]


@numba.njit(**_JIT)
def solve(p, q, a, b, nl, sizes, num_g, tol, max_iter):
    """``argmin 1/2 x'Px + q'x`` over ``b - A x in K``.

    Args:
        p: (n, n) symmetric positive semi-definite (``P + A'A`` positive definite: the step balls
            bound every variable); q: (n,); a: (m, n) C-contiguous; b: (m,).
        nl: rows of the non-negative cone (the first ``nl``); sizes: (C,) int64, the second-order
            cones' sizes in row order after them, the first ``2 num_g`` the step blocks (7, 4) per
            gripper.
        tol: stop when the residuals are within ``tol`` of ``1 + max|b|`` and ``1 + max|q|`` and the
            gap ``s'z`` within ``tol`` of ``max(1, |objective|)``; max_iter: iterations at most.

    Returns:
        ``(status, x (n,), s (m,), z (m,), iterations)``.
    """
    n = len(q)
    m = len(b)
    nc = len(sizes)
    offs = np.empty(nc, np.int64)
    o = nl
    for j in range(nc):
        offs[j] = o
        o += sizes[j]
    deg = nl + nc
    h = p + a.T @ a
    fac = np.zeros((n, n))
    x = np.zeros(n)
    if not factor(h, fac):
        return NUMERICAL, x, np.zeros(m), np.zeros(m), 0
    solve_factored(fac, -q + a.T @ b, x)
    z = a @ x - b
    s = -z
    _shift_into(s, nl, offs, sizes)
    _shift_into(z, nl, offs, sizes)
    # Work arrays, allocated once per solve.
    wl, beta, v, lam = np.ones(nl), np.ones(nc), np.zeros(m), np.zeros(m)
    bw = np.zeros((m, n))
    t1, t2, t3, d, tt = np.zeros(m), np.zeros(m), np.zeros(m), np.zeros(m), np.zeros(m)
    ax, rz, ds, dz, dsa, dza, winv_rz = (np.zeros(m), np.zeros(m), np.zeros(m), np.zeros(m), np.zeros(m),
                                         np.zeros(m), np.zeros(m))
    dx, px, atz, rx, rhs, btt = np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n)
    nb = 1.0 + np.abs(b).max()
    nq = 1.0 + np.abs(q).max()
    status = MAX_ITER
    it = 0
    while it < max_iter:
        _matvec(p, x, px)
        _matTvec(a, z, atz)
        _matvec(a, x, ax)
        gap = 0.0
        for i in range(m):
            rz[i] = ax[i] + s[i] - b[i]
            gap += s[i] * z[i]
        pobj = 0.0
        for j in range(n):
            rx[j] = px[j] + q[j] + atz[j]
            pobj += x[j] * (0.5 * px[j] + q[j])
        if not (np.isfinite(gap) and np.isfinite(pobj)):
            status = NUMERICAL
            break
        rx_max = 0.0
        for j in range(n):
            rx_max = max(rx_max, abs(rx[j]))
        rz_max = 0.0
        for i in range(m):
            rz_max = max(rz_max, abs(rz[i]))
        if rx_max <= tol * nq and rz_max <= tol * nb and gap <= tol * max(1.0, abs(pobj)):
            status = SOLVED
            break
        # An empty set keeps the primal residual from vanishing: only then is a proof looked for.
        if it >= 4 and rz_max > 10.0 * tol * nb and _certified_empty(a, b, z, nl, offs, sizes, num_g):
            status = INFEASIBLE
            break
        mu = gap / deg
        if not _scaling(s, z, nl, offs, sizes, wl, beta, v, lam):
            status = NUMERICAL
            break
        _winv_cols(a, nl, offs, sizes, wl, beta, v, bw)
        _gram(p, bw, h)
        if not factor(h, fac):
            status = NUMERICAL
            break
        _apply_w(rz, nl, offs, sizes, wl, beta, v, winv_rz, True)
        sigma = 0.0
        alpha = 0.0
        for phase in range(2):
            if phase == 0:
                for i in range(m):
                    d[i] = -lam[i]
            else:
                _apply_w(dsa, nl, offs, sizes, wl, beta, v, t1, True)   # W^-1 ds_a
                _apply_w(dza, nl, offs, sizes, wl, beta, v, t2, False)  # W dz_a
                _jprod(t1, t2, nl, offs, sizes, t3)
                _jprod(lam, lam, nl, offs, sizes, t1)
                for i in range(m):
                    t1[i] = -t1[i] - t3[i]
                smu = sigma * mu
                for i in range(nl):
                    t1[i] += smu
                for j in range(nc):
                    t1[offs[j]] += smu
                _jdiv(lam, t1, nl, offs, sizes, d)
            for i in range(m):
                tt[i] = winv_rz[i] + d[i]
            _matTvec(bw, tt, btt)
            for j in range(n):
                rhs[j] = -rx[j] - btt[j]
            solve_factored(fac, rhs, dx)
            _matvec(bw, dx, t3)
            for i in range(m):
                t3[i] += tt[i]
            _apply_w(t3, nl, offs, sizes, wl, beta, v, dz, True)
            _matvec(a, dx, ax)
            for i in range(m):
                ds[i] = -rz[i] - ax[i]
            amax = _max_step(s, ds, z, dz, nl, offs, sizes)
            if phase == 0:
                alpha = min(1.0, amax)
                dsa[:] = ds
                dza[:] = dz
                sa = 0.0
                for i in range(m):
                    sa += (s[i] + alpha * ds[i]) * (z[i] + alpha * dz[i])
                sigma = min(1.0, (sa / gap) ** 3)
            else:
                alpha = min(1.0, 0.99 * amax)
        for j in range(n):
            x[j] += alpha * dx[j]
        for i in range(m):
            s[i] += alpha * ds[i]
            z[i] += alpha * dz[i]
        it += 1
    return status, x, s, z, it
