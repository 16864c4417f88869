"""The obstacle geometry as NumPy array expressions: the reference the compiled loops of
``dirigid_suite/geometry/_kernels.py`` are tested against (``test_geometry_kernels.py``).

- Signed distance and outward normal of each uninflated primitive, in the obstacle frame (what
  ``local_distance_columns`` compiles), per kind: they know nothing of frames, inflation or sets.
- A model's obstacle projection (Eq. 9) as passes of NumPy queries of ``ObstacleDistances`` and
  ``ObstacleSet`` (what ``project_from_points`` compiles).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from controllers.models.directional_rigidity import _INWARD_TOL, _LIFT, MAX_PROJECTION_PASSES

__all__ = ["LOCAL_DISTANCE", "LocalDistance"]

# Guards divisions by a norm that is zero only where the quotient is not used.
_TINY = 1e-300

# Internally points are stored component-first, (3, M), in the obstacle frame, one column per
# (obstacle, point) pair: each coordinate is then a contiguous row, which makes the elementwise
# arithmetic several times faster than on (M, 3) columns for the few hundred points of a rope.
# Shape parameters travel along as (S, M) or (S, 1) arrays: the MuJoCo size of each column's obstacle.
LocalDistance = Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]


# ----------------------------------------------------------------------------------------------------
# Signed distance of each uninflated shape: p (3, M), size (S, M) -> (dist (M,), unit normal (3, M)).
# Where the nearest surface point is not unique (on the medial axis: the centre of a sphere, the axis
# of a cylinder, the diagonal planes inside a box) one of the valid normals is returned.


# The fallback directions of _unit_or as (K, 1) columns, made once per tuple (a handful of them).
_FALLBACKS: dict[tuple[float, ...], np.ndarray] = {}


def _unit_or(v: np.ndarray, norm: np.ndarray, fallback: tuple[float, ...]) -> np.ndarray:
    """Columns of v (K, M) divided by norm (M,), or ``fallback`` (K,) where norm is 0 (where any
    direction is valid)."""
    column = _FALLBACKS.get(fallback)
    if column is None:
        column = _FALLBACKS[fallback] = np.array(fallback)[:, None]
        column.flags.writeable = False
    ok = norm > 0.0
    return np.where(ok, v / np.where(ok, norm, 1.0), column)


def _sd_halfspace(p: np.ndarray, size: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    del size  # the solid is z <= 0
    normal = np.zeros_like(p)
    normal[2] = 1.0
    return p[2].copy(), normal


def _sd_sphere(p: np.ndarray, size: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    length = np.sqrt((p * p).sum(axis=0))
    return length - size[0], _unit_or(p, length, (0.0, 0.0, 1.0))


def _sd_capsule(p: np.ndarray, size: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    v = p.copy()  # offset from the nearest point of the axis segment
    v[2] -= np.clip(p[2], -size[1], size[1])
    length = np.sqrt((v * v).sum(axis=0))
    return length - size[0], _unit_or(v, length, (1.0, 0.0, 0.0))


def _sd_box_core(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Signed distance to an axis-aligned box from the excesses q (K, M) of |coordinates| over the
    half extents, and the unit direction (K, M) >= 0 of the normal in the positive orthant."""
    inner = np.maximum.reduce(q, axis=0)  # > 0 exactly when the point is outside
    # Inside: the nearest face is the one of largest excess; keep the first of tied faces so that
    # the normal stays a unit vector on the diagonal planes. Every column has one face at least, so
    # more true entries than columns means ties (rare: only those need the loop).
    face = q == inner
    if np.count_nonzero(face) > q.shape[1]:
        for k in range(1, len(q)):
            face[k] &= ~face[:k].any(axis=0)
    outside = inner > 0.0
    # Points inside or beside a face (at most one positive excess, the common case near a table):
    # the distance is the largest excess and the direction that face's, which is what the general
    # formula below gives too, for half the NumPy calls.
    if np.count_nonzero(q > 0.0) == np.count_nonzero(outside):
        return inner, face
    out = np.maximum(q, 0.0)
    outer = np.sqrt((out * out).sum(axis=0))
    dist = np.where(outside, outer, inner)
    return dist, np.where(outside, out / np.maximum(outer, _TINY), face)


def _sd_box(p: np.ndarray, size: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    dist, direction = _sd_box_core(np.abs(p) - size)
    return dist, np.copysign(direction, p)


def _sd_box_core_2d(q0: np.ndarray, q1: np.ndarray) -> tuple[np.ndarray, tuple[np.ndarray, np.ndarray]]:
    """:func:`_sd_box_core` of the two rows ``q0``, ``q1`` (M,) without stacking them: the same
    operations row by row (a maximum of two rows is what its reduction computes), so the same numbers;
    the direction comes as its two rows."""
    inner = np.maximum(q0, q1)
    face0, face1 = q0 == inner, q1 == inner
    if np.count_nonzero(face0) + np.count_nonzero(face1) > len(q0):
        face1 &= ~face0  # ties: keep the first face
    outside = inner > 0.0
    if np.count_nonzero(q0 > 0.0) + np.count_nonzero(q1 > 0.0) == np.count_nonzero(outside):
        return inner, (face0, face1)
    out0, out1 = np.maximum(q0, 0.0), np.maximum(q1, 0.0)
    outer = np.sqrt(out0 * out0 + out1 * out1)
    dist = np.where(outside, outer, inner)
    scale = np.maximum(outer, _TINY)
    return dist, (np.where(outside, out0 / scale, face0), np.where(outside, out1 / scale, face1))


def _sd_cylinder(p: np.ndarray, size: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    # A cylinder is a 2D box in (distance from the axis, |z|).
    rho = np.sqrt(p[0] * p[0] + p[1] * p[1])
    dist, direction = _sd_box_core_2d(rho - size[0], np.abs(p[2]) - size[1])
    normal = np.empty_like(p)
    normal[:2] = _unit_or(p[:2], rho, (1.0, 0.0)) * direction[0]
    normal[2] = np.copysign(direction[1], p[2])
    return dist, normal


LOCAL_DISTANCE: dict[str, LocalDistance] = {
    "halfspace": _sd_halfspace,
    "sphere": _sd_sphere,
    "capsule": _sd_capsule,
    "cylinder": _sd_cylinder,
    "box": _sd_box,
}


# ----------------------------------------------------------------------------------------------------
# The projection of predicted motions onto the obstacles (Eq. 9).

def project_numpy(distances, dp: np.ndarray) -> np.ndarray:
    """``controllers.models.directional_rigidity._project`` of ``dp`` (..., P, 3) (overwritten), as NumPy
    queries: the segments entering an obstacle, their slides, and up to ``MAX_PROJECTION_PASSES``
    entries along the slides."""
    shape = dp.shape
    dp = dp.reshape(-1, 3)
    if distances.clear(dp):  # the common case: the object is clear of every obstacle
        return dp.reshape(shape)
    vlen = np.sqrt(np.einsum("ij,ij->i", dp, dp))
    seg = distances.touched(vlen)
    if not seg.size:  # no segment comes near an obstacle
        return dp.reshape(shape)
    if 2 * seg.size >= len(distances.points) == len(dp):
        # One command touching most points: query them all, without gathers.
        which, lam, n, ndot = distances.entering(None, dp, vlen, _INWARD_TOL)
        idx = which
    else:
        which, lam, n, ndot = distances.entering(seg, dp[seg], vlen[seg], _INWARD_TOL)
        idx = seg[which]
    if not idx.size:
        return dp.reshape(shape)
    obstacles = distances.obstacles
    starts = distances.points[idx % len(distances.points)]
    base, rest, lift = _slide(obstacles, starts, dp[idx], lam, n, ndot)
    dp[idx] = base + rest - starts
    for _ in range(MAX_PROJECTION_PASSES - 1):
        lam, n, ndot, hit = _entries(obstacles, base + lift, rest)
        if not hit.any():
            return dp.reshape(shape)
        idx, starts = idx[hit], starts[hit]
        base, rest, lift = _slide(obstacles, base[hit], rest[hit], lam[hit], n[hit], ndot[hit])
        dp[idx] = base + rest - starts
    lam, _, _, hit = _entries(obstacles, base + lift, rest)
    dp[idx[hit]] = base[hit] + lam[hit, None] * rest[hit] - starts[hit]
    return dp.reshape(shape)


def _entries(obstacles, starts: np.ndarray, v: np.ndarray):
    """First entry of segments ``starts -> starts + v`` ``(M, 3)``: lam, normal, n . v, entering."""
    # Unchecked: the slides are finite float64 arrays made by _project (a non-finite motion is never
    # touched, so it never gets here).
    lam, n, _ = obstacles.segment_entry_unchecked(starts, starts + v)
    ndot = np.einsum("ij,ij->i", n, v)
    vnorm = np.sqrt(np.einsum("ij,ij->i", v, v))
    hit = (lam < 1.0) & (ndot < -_INWARD_TOL * vnorm)
    return lam, n, ndot, hit


def _slide(obstacles, start, v, lam, n, ndot):
    """Entry point, tangential remainder of the motion, and the lift of the next query (all (M, 3))."""
    base = start + lam[:, None] * v
    rest = (1.0 - lam)[:, None] * (v - ndot[:, None] * n)
    depth = np.full(lam.shape, _LIFT)
    inside = lam == 0.0  # in contact or penetrating already: lift the query out of the obstacle
    if inside.any():
        depth[inside] += np.maximum(-obstacles.signed_distance_unchecked(base[inside])[0], 0.0)
    return base, rest, n * depth[:, None]


def stacked_lower_bound_numpy(bounds, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``StackedBounds.lower_bound`` as NumPy expressions: (bound (K, N), local (3K, N))."""
    local = bounds.rot_rows @ points.T  # (3K, N)
    local -= bounds.origin
    if bounds.round.size:
        by_obstacle = local.reshape(bounds.count, 3, -1)
        xy = by_obstacle[bounds.round, :2]
        axial = np.sqrt(np.einsum("kcn,kcn->kn", xy, xy))
        axial -= bounds.radius
    if bounds.all_abs:
        excess = np.abs(local)
    else:
        excess = local.copy()
        np.abs(excess, out=excess, where=bounds.use_abs)
    excess -= bounds.ext
    bound = excess.reshape(bounds.count, 3, -1).max(axis=1)
    if bounds.round.size:
        bound[bounds.round] = np.maximum(bound[bounds.round], axial)
    return bound, local


def box_clearance_numpy(points: np.ndarray, boxes: list) -> float:
    """Lower bound (m) of the distance from any of ``points`` (P, 3) to any obstacle: the distance
    between the points' bounding box and each obstacle's world box, ``(lo, hi)`` corners (inf without
    obstacles). Python floats: a handful of obstacles, and it runs once per state.
    """
    if not boxes or not len(points):
        return math.inf
    # Reduced along rows of a (3, P) copy: NumPy reduces the 3 columns of a (P, 3) array over the
    # long axis several times slower. The ufuncs' own reductions skip the layer of ndarray.min.
    coords = points.T.copy()
    x0, y0, z0 = np.minimum.reduce(coords, axis=1).tolist()
    x1, y1, z1 = np.maximum.reduce(coords, axis=1).tolist()
    clearance2 = math.inf
    for (lx, ly, lz), (hx, hy, hz) in boxes:
        gx = lx - x1 if lx > x1 else (x0 - hx if x0 > hx else 0.0)
        gy = ly - y1 if ly > y1 else (y0 - hy if y0 > hy else 0.0)
        gz = lz - z1 if lz > z1 else (z0 - hz if z0 > hz else 0.0)
        clearance2 = min(clearance2, gx * gx + gy * gy + gz * gz)
    return math.sqrt(clearance2)
