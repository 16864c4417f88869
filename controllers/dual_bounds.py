"""Lagrangian lower bounds of a conic subproblem's minimum, as compiled loops (Numba).

:class:`controllers.conic.ConicQP` poses ``min 1/2 x' P x + q' x`` over linear rows (``b - A x >= 0``),
per-gripper step and rotation balls and stretching second-order cones. Gauss-Newton stops when a
lower bound of that minimum proves the predicted decrease below its threshold, without solving the
subproblem (:func:`controllers.gauss_newton.gauss_newton`). Any multipliers in the dual cones give
a valid bound:

    L = -b_lin' z_lin - b_soc' z_soc - 1/2 sum_g (lam_g r^2 + lamrot_g r_rot^2)
        - 1/2 rho' K^-1 rho,      rho = q + A_lin' z_lin + A_soc' z_soc,  K = P + D(lam, lamrot),

each step ball ``|S x_g| <= r`` relaxed to ``lam_g / 2 (|S x_g|^2 - r^2) <= 0`` (``D`` adds
``lam_g S^2`` on gripper ``g``'s block and ``lamrot_g`` on its rotation), which keeps ``K`` positive
definite where ``P`` is nearly singular. The bounds only decide whether a solve is needed: a proof
stops the iteration exactly where the solve would have (a predicted decrease below the threshold
takes no step), so their rounding never reaches a command. Here they are loops rather than NumPy
calls because a dozen small array calls cost more than the 12 x 12 factorisation itself.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from controllers.cholesky_kernels import solve_factored


@numba.njit(cache=True)
def _cholesky_solve(k: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """``k^-1 rhs`` for a symmetric positive definite ``k`` (n, n); an empty array if it is not.

    The factor divides by the pivot where :func:`controllers.cholesky_kernels.factor` multiplies by
    its inverse: kept, since the bounds decide which subproblems are solved and their rounding is
    what the measured episodes ran on."""
    n = k.shape[0]
    low = np.zeros((n, n))
    for j in range(n):
        s = k[j, j]
        for m in range(j):
            s -= low[j, m] * low[j, m]
        if not s > 0.0:
            return np.empty(0)
        low[j, j] = math.sqrt(s)
        for i in range(j + 1, n):
            t = k[i, j]
            for m in range(j):
                t -= low[i, m] * low[j, m]
            low[i, j] = t / low[j, j]
    y = np.empty(n)
    solve_factored(low, rhs, y)
    return y


@numba.njit(cache=True)
def lagrangian_bound(p, q, a_lin, b_lin, z_lin, a_soc, b_soc, z_soc, lam, lam_rot, scale2, radius, rot_radius):
    """``L`` of the module docstring for multipliers already in their dual cones (``z_lin >= 0``,
    each 4-row block of ``z_soc`` in the SOC, ``lam, lam_rot >= 0``); -inf if ``K`` is not definite."""
    n = q.size
    rho = q.copy()
    const = 0.0
    for i in range(b_lin.size):
        if z_lin[i] != 0.0:
            const -= b_lin[i] * z_lin[i]
            for j in range(n):
                rho[j] += a_lin[i, j] * z_lin[i]
    for i in range(b_soc.size):
        if z_soc[i] != 0.0:
            const -= b_soc[i] * z_soc[i]
            for j in range(n):
                rho[j] += a_soc[i, j] * z_soc[i]
    k = p.copy()
    for g in range(lam.size):
        const -= 0.5 * (lam[g] * radius * radius + lam_rot[g] * rot_radius * rot_radius)
        for c in range(6):
            k[6 * g + c, 6 * g + c] += lam[g] * scale2[c] + (lam_rot[g] if c >= 3 else 0.0)
    y = _cholesky_solve(k, rho)
    if y.size == 0:
        return -np.inf
    return const - 0.5 * (rho @ y)


@numba.njit(cache=True)
def previous_dual_bound(p, q, z, lin, soc_rows, step_heads, rot_heads, a_lin, a_soc, b, scale2, d, radius,
                        rot_radius):
    """The bound with the last solve's dual ``z`` (the conic solver's, all rows): the linear part clipped to
    ``>= 0``, each stretching SOC block scaled radially into the cone, the ball multipliers from the
    balls' heads (``lam = z_0 d / r``: equal gradients on the boundary)."""
    z_lin = np.maximum(z[lin], 0.0)
    z_soc = z[soc_rows].copy()
    for c in range(z_soc.size // 4):
        head = max(z_soc[4 * c], 0.0)
        tail = math.sqrt(z_soc[4 * c + 1] ** 2 + z_soc[4 * c + 2] ** 2 + z_soc[4 * c + 3] ** 2)
        shrink = min(1.0, head / max(tail, 1e-300))
        z_soc[4 * c] = head
        for j in range(1, 4):
            z_soc[4 * c + j] *= shrink
    lam = np.maximum(z[step_heads], 0.0) * (d / radius)
    lam_rot = np.maximum(z[rot_heads], 0.0) * (d / rot_radius)
    return lagrangian_bound(p, q, a_lin, b[lin], z_lin, a_soc, b[soc_rows], z_soc, lam, lam_rot, scale2, radius,
                            rot_radius)


@numba.njit(cache=True)
def refitted_bound(p, q, x, a_lin, b_lin, a_soc, b_soc, scale2, radius, rot_radius, tight_tol):
    """The bound with multipliers fitted at the feasible point ``x`` (n,): least squares on the
    stationarity ``P x + q + A' z + sum lam S^2 x_g = 0`` over the rows and stretching SOCs within
    ``tight_tol`` of their boundary at ``x`` (an SOC's multiplier along its boundary normal) and
    every ball, negative multipliers clipped to 0."""
    n = x.size
    num_g = n // 6
    grad = p @ x + q
    cols = []  # (n,) columns of the stationarity system
    kinds = []  # 0: linear row, 1: SOC block, 2: step ball, 3: rotation ball; with the row or gripper
    for i in range(b_lin.size):
        if b_lin[i] - a_lin[i] @ x <= tight_tol:
            cols.append(a_lin[i].copy())
            kinds.append((0, i))
    num_soc = b_soc.size // 4
    dirs = np.zeros((num_soc, 4))
    for c in range(num_soc):
        s = np.empty(4)
        for j in range(4):
            s[j] = b_soc[4 * c + j] - a_soc[4 * c + j] @ x
        tail = math.sqrt(s[1] * s[1] + s[2] * s[2] + s[3] * s[3])
        if tail > 0.0 and s[0] - tail <= tight_tol:
            dirs[c, 0] = 1.0
            for j in range(1, 4):
                dirs[c, j] = -s[j] / tail
            col = np.zeros(n)
            for j in range(4):
                for k in range(n):
                    col[k] += a_soc[4 * c + j, k] * dirs[c, j]
            cols.append(col)
            kinds.append((1, c))
    for g in range(num_g):
        col = np.zeros(n)
        for c in range(6):
            col[6 * g + c] = scale2[c] * x[6 * g + c]
        cols.append(col)
        kinds.append((2, g))
        col = np.zeros(n)
        for c in range(3, 6):
            col[6 * g + c] = x[6 * g + c]
        cols.append(col)
        kinds.append((3, g))
    m = len(cols)
    # Normal equations, with a ridge relative to their diagonal (collinear columns): any clipped
    # solution gives a valid bound, the ridge only costs a little tightness.
    gram = np.zeros((m, m))
    rhs = np.zeros(m)
    for a in range(m):
        rhs[a] = -(cols[a] @ grad)
        for c in range(a + 1):
            gram[a, c] = gram[c, a] = cols[a] @ cols[c]
    scale = 0.0
    for a in range(m):
        scale = max(scale, gram[a, a])
    for a in range(m):
        gram[a, a] += 1e-12 * scale + 1e-300
    w = _cholesky_solve(gram, rhs)
    if w.size == 0:
        return -np.inf
    z_lin, z_soc = np.zeros(b_lin.size), np.zeros(b_soc.size)
    lam, lam_rot = np.zeros(num_g), np.zeros(num_g)
    for a in range(m):
        v = max(w[a], 0.0)
        kind, which = kinds[a]
        if kind == 0:
            z_lin[which] = v
        elif kind == 1:
            for j in range(4):
                z_soc[4 * which + j] = v * dirs[which, j]
        elif kind == 2:
            lam[which] = v
        else:
            lam_rot[which] = v
    return lagrangian_bound(p, q, a_lin, b_lin, z_lin, a_soc, b_soc, z_soc, lam, lam_rot, scale2, radius,
                            rot_radius)
