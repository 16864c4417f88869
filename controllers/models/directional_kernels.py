"""The directional-rigidity prediction (Eq. 6-8) as one compiled loop over commands, points and
grippers (Numba).

Helper of :class:`controllers.models.DirectionalRigidityState`. As NumPy products the prediction of a
command took 30-55 us (ropes to cloths) plus 20-30 us per state to build the block matrices the
products need, mostly call overhead for a few thousand floating-point operations; the loop costs a
few microseconds and evaluates only the points asked for (the scoring of a controller needs the
handful of points with a desired motion, of a cloth's 273). The arithmetic is the model's, in the
order of its formulas, but the NumPy path's matmuls summed in BLAS with fused multiply-adds, so the
two agree to rounding (1e-18 m for motions of millimetres), not bit for bit;
``tests/test_models.py`` compares them. Compiled on first use and cached on disk (``cache=True``).
"""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True, error_model="numpy")
def predict_motion(commands, d_unit, alpha_gain, trans_gain, lever, index, direction_eps):
    """Predicted displacements (N, A, 3) [m] of the points ``index`` (A,) for commands (N, G, 6).

    Per point ``i`` and gripper ``g``: ``alpha = exp(alpha_gain_ig min(d_unit_ig . u_g - 1, 0))``
    with ``u_g`` the unit translation (alpha 1 for a translation shorter than ``direction_eps``),
    ``dp_i = sum_g alpha trans_gain_ig dx_g + dth_g x lever_ig``; ``d_unit`` (P, G, 3), ``alpha_gain``
    and ``trans_gain`` (P, G), ``lever`` (P, G, 3) as :class:`DirectionalRigidityState` holds them.
    """
    num_n, num_g = commands.shape[0], commands.shape[1]
    num_a = index.shape[0]
    out = np.zeros((num_n, num_a, 3))
    unit = np.empty((num_g, 3))
    moving = np.empty(num_g)
    for n in range(num_n):
        for g in range(num_g):
            x, y, z = commands[n, g, 0], commands[n, g, 1], commands[n, g, 2]
            norm = np.sqrt((x * x + y * y) + z * z)
            moving[g] = 1.0 if norm >= direction_eps else 0.0
            inv = moving[g] / max(norm, direction_eps)
            unit[g, 0], unit[g, 1], unit[g, 2] = x * inv, y * inv, z * inv
        for a in range(num_a):
            i = index[a]
            px = py = pz = 0.0
            for g in range(num_g):
                cos_m1 = ((d_unit[i, g, 0] * unit[g, 0] + d_unit[i, g, 1] * unit[g, 1])
                          + d_unit[i, g, 2] * unit[g, 2]) - moving[g]
                w = np.exp(min(cos_m1, 0.0) * alpha_gain[i, g]) * trans_gain[i, g]
                ax, ay, az = commands[n, g, 3], commands[n, g, 4], commands[n, g, 5]
                rx, ry, rz = lever[i, g, 0], lever[i, g, 1], lever[i, g, 2]
                px += w * commands[n, g, 0] + (ay * rz - az * ry)
                py += w * commands[n, g, 1] + (az * rx - ax * rz)
                pz += w * commands[n, g, 2] + (ax * ry - ay * rx)
            out[n, a, 0], out[n, a, 1], out[n, a, 2] = px, py, pz
    return out


@numba.njit(cache=True, error_model="numpy")
def state_factors(d, d_norm, inv_rho, rigid_f, gain, theta, theta_decay, r, k_D, direction_eps):
    """The command-independent factors of one state (``DirectionalRigidityState.build``), per point
    ``i`` and gripper ``g``: ``beta = min(|d| / rho + rigid, 1) ** k_D`` (P, G); the unit ``d_unit``
    (P, G, 3), 0 where ``|d| < direction_eps``; ``alpha_gain`` (``k_g rho``, 0 there) and
    ``trans_gain = theta beta`` (P, G); and the lever ``theta exp(-k_r rho) r`` (P, G, 3)."""
    num_p, num_g = d_norm.shape
    beta = np.empty((num_p, num_g))
    d_unit = np.empty((num_p, num_g, 3))
    alpha_gain = np.empty((num_p, num_g))
    trans_gain = np.empty((num_p, num_g))
    lever = np.empty((num_p, num_g, 3))
    for i in range(num_p):
        for g in range(num_g):
            # |d|/rho is the paper's tautness ratio; a held point (rho = 0) is taut by definition.
            b = min(d_norm[i, g] * inv_rho[i, g] + rigid_f[i, g], 1.0) ** k_D
            beta[i, g] = b
            trans_gain[i, g] = theta[i, g] * b
            defined = d_norm[i, g] >= direction_eps
            inv = 1.0 / d_norm[i, g] if defined else 0.0
            alpha_gain[i, g] = gain[i, g] if defined else 0.0
            for k in range(3):
                d_unit[i, g, k] = d[i, g, k] * inv
                lever[i, g, k] = theta_decay[i, g] * r[i, g, k]
    return beta, d_unit, alpha_gain, trans_gain, lever


@numba.njit(cache=True, error_model="numpy")
def predict_once(commands, d, d_norm, inv_rho, rigid_f, gain, theta, theta_decay, r, k_D, index, direction_eps):
    """:func:`state_factors` then :func:`predict_motion` in one call, for a single prediction (the
    same numbers; the factors stay inside the compiled code instead of becoming five arrays)."""
    _, d_unit, alpha_gain, trans_gain, lever = state_factors(d, d_norm, inv_rho, rigid_f, gain, theta, theta_decay,
                                                             r, k_D, direction_eps)
    return predict_motion(commands, d_unit, alpha_gain, trans_gain, lever, index, direction_eps)
