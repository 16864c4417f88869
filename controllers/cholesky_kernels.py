"""Cholesky factorisation and triangular solves for the controllers' small dense systems (Numba).

A dozen unknowns: these loops cost less than the NumPy/LAPACK call overhead they replace. Shared by
the dense interior-point method (:mod:`controllers.dense_conic`, one factor, two solves per
iteration) and the Lagrangian bounds (:mod:`controllers.dual_bounds`).
"""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True)
def factor(h: np.ndarray, fac: np.ndarray) -> bool:
    """The Cholesky factor of ``h`` (n, n), read from its lower triangle, into ``fac``'s lower
    triangle; False if ``h`` is not positive definite."""
    n = h.shape[0]
    for j in range(n):
        acc = h[j, j]
        for k in range(j):
            acc -= fac[j, k] * fac[j, k]
        if not acc > 0.0:
            return False
        fac[j, j] = np.sqrt(acc)
        inv = 1.0 / fac[j, j]
        for i in range(j + 1, n):
            acc = h[i, j]
            for k in range(j):
                acc -= fac[i, k] * fac[j, k]
            fac[i, j] = acc * inv
    return True


@numba.njit(cache=True)
def solve_factored(fac: np.ndarray, r: np.ndarray, x: np.ndarray) -> None:
    """``x = (fac fac')^-1 r`` (n,) for a lower-triangular ``fac``: forward then back substitution,
    in place in ``x``."""
    n = len(r)
    for i in range(n):
        acc = r[i]
        for k in range(i):
            acc -= fac[i, k] * x[k]
        x[i] = acc / fac[i, i]
    for i in range(n - 1, -1, -1):
        acc = x[i]
        for k in range(i + 1, n):
            acc -= fac[k, i] * x[k]
        x[i] = acc / fac[i, i]
