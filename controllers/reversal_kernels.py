"""The reversal damping's per-gripper norms and cosines (:mod:`controllers.reversal`) as one
compiled loop (Numba): as a Python loop over floats it cost 20-40 us of every ``dirigid`` call.
The sums run in the order of the NumPy expressions they replace, so the numbers are the same:
squares left to right (``np.add.reduce``), products by even then odd lanes (``np.einsum``).
Compiled on first use and cached on disk (``cache=True``); nothing is compiled at import.
"""

from __future__ import annotations

import math

import numba
import numpy as np


@numba.njit(cache=True)
def scaled_norms_and_cosines(dq, previous, scale):
    """Per gripper, in the step norm's metric (``z = dq_g * scale``): ``|z|``, ``|z_prev|`` and the
    cosine between them, each (G,), for the commands ``dq``, ``previous`` (6G,) and ``scale`` (6,)."""
    num_g = dq.size // 6
    norms, prev, cos = np.empty(num_g), np.empty(num_g), np.empty(num_g)
    a, b = np.empty(6), np.empty(6)
    for g in range(num_g):
        for k in range(6):
            a[k] = dq[6 * g + k] * scale[k]
            b[k] = previous[6 * g + k] * scale[k]
        na, nb = a[0] * a[0], b[0] * b[0]
        for k in range(1, 6):
            na += a[k] * a[k]
            nb += b[k] * b[k]
        na, nb = math.sqrt(na), math.sqrt(nb)
        dot = ((a[0] * b[0] + a[2] * b[2]) + a[4] * b[4]) + ((a[1] * b[1] + a[3] * b[3]) + a[5] * b[5])
        norms[g], prev[g] = na, nb
        cos[g] = dot / max(na * nb, 1e-300)
    return norms, prev, cos
