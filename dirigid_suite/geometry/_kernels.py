"""Compiled loops of the obstacle geometry: each kind's signed distance, the stacked distance bounds
and exact distances of one state's points to every obstacle, and a model's whole obstacle projection
(Eq. 9) from those points.

Helpers of :mod:`dirigid_suite.geometry` and of :func:`controllers.models.project_onto_obstacles`.
Written as NumPy array expressions (``tests/geometry_reference.py`` keeps them as the reference),
one projection of a rope's predicted motion onto a cylinder took about 350 NumPy calls, 400-500 us
per controller call on ``rope.wrapping_cylinder``; compiled, 30-40 us. The loops run, per element,
**the operations of the NumPy expressions in their order**:

- sums over a leading axis of 3 add in order (``(x^2 + y^2) + z^2``); ``np.einsum("ij,ij->i")``
  over a 3-vector pairs its products in two lanes, ``(a0 b0 + a2 b2) + a1 b1`` (:func:`_einsum3`);
- ``np.minimum``, ``np.maximum`` and ``np.clip`` propagate NaN (an empty interval), as in NumPy;
- the frame changes are NumPy matmuls of 3 x 3 matrices, which BLAS computes with fused
  multiply-adds in an order that depends on the shapes. :func:`_dot3` reproduces the orders measured
  with OpenBLAS: ``fma(a2, b2, fma(a1, b1, a0 b0))`` for a batch of several points or normals,
  plain ``(a0 b0 + a1 b1) + a2 b2`` for one point in a kind group's frames and for the per-pair
  directions, and ``fma(a2, b2, fma(a0, b0, a1 b1))`` for one normal, the per-pair normals and one
  point in the stacked frames.

So where BLAS does what it did when measured, every number is the NumPy path's bit for bit (up to the
sign of a zero: the commands of every controller on 540 recorded states were unchanged), and
elsewhere the same to rounding; ``tests/test_geometry_kernels.py`` checks the signed distances bit
for bit and the projection to 1e-12 m. Numba compiles without fast-math (no reassociation, no
implicit fused multiply-adds: only the explicit ``llvm.fma`` calls of :func:`fma`), on first use
(about 10 s, once per install) and cached on disk (``cache=True``); nothing is compiled at import.
"""

from __future__ import annotations

import numba
import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic

# The kinds of dirigid_suite.geometry._obstacle.OBSTACLE_KINDS as the kernels' integer codes.
KIND_CODES = {"halfspace": 0, "sphere": 1, "capsule": 2, "cylinder": 3, "box": 4}
_HALFSPACE, _SPHERE, _CAPSULE, _CYLINDER, _BOX = 0, 1, 2, 3, 4

# The constants of _segments (the same values).
_TINY = 1e-300
_SURFACE_TOL = 1e-12
_MAX_NEWTON = 64
_GRAZING_TOL = 1e-9

# How a 3-term product is summed (module docstring).
PLAIN, FMA_FORWARD, FMA_MIDDLE = 0, 1, 2

_jit = numba.njit(cache=True, error_model="numpy")


@intrinsic
def fma(typingctx, a, b, c):
    """``a * b + c`` rounded once (LLVM's ``llvm.fma.f64``)."""
    sig = types.float64(types.float64, types.float64, types.float64)

    def codegen(context, builder, signature, args):
        d = ir.DoubleType()
        fn = builder.module.declare_intrinsic("llvm.fma", [d], ir.FunctionType(d, [d, d, d]))
        return builder.call(fn, args)

    return sig, codegen


@_jit
def _dot3(order, a0, a1, a2, b0, b1, b2):
    if order == FMA_FORWARD:
        return fma(a2, b2, fma(a1, b1, a0 * b0))
    if order == FMA_MIDDLE:
        return fma(a2, b2, fma(a0, b0, a1 * b1))
    return (a0 * b0 + a1 * b1) + a2 * b2


@_jit
def _einsum3(a0, a1, a2, b0, b1, b2):
    """``np.einsum("ij,ij->i")`` of one row pair: NumPy's inner loop pairs the products in two lanes."""
    return (a0 * b0 + a2 * b2) + a1 * b1


@_jit
def _nmax(a, b):
    """np.maximum of two floats (NaN propagates)."""
    if a != a:
        return a
    if b != b:
        return b
    return a if a >= b else b


@_jit
def _nmin(a, b):
    """np.minimum of two floats (NaN propagates)."""
    if a != a:
        return a
    if b != b:
        return b
    return a if a <= b else b


# ----------------------------------------------------------------------------------------------------
# Signed distance of the uninflated primitives (the formulas of tests/geometry_reference.py), one
# local point at a time.


@_jit
def _box_core_3(q0, q1, q2):
    """_sd_box_core of one column: (dist, direction (3,) in the positive orthant). With ``q2 = -inf``
    it is _sd_box_core_2d of (q0, q1), the same numbers (the third excess is never the largest, never
    positive, and adds 0 to the sum of squares)."""
    inner = _nmax(_nmax(q0, q1), q2)
    face0 = q0 == inner
    face1 = (q1 == inner) and not face0
    face2 = (q2 == inner) and not (face0 or face1)
    positive = (q0 > 0.0) + (q1 > 0.0) + (q2 > 0.0)
    if inner > 0.0 and positive > 1:  # beside an edge or a corner: the general formula
        o0, o1, o2 = max(q0, 0.0), max(q1, 0.0), max(q2, 0.0)
        outer = np.sqrt((o0 * o0 + o1 * o1) + o2 * o2)
        scale = max(outer, _TINY)
        return outer, o0 / scale, o1 / scale, o2 / scale
    return inner, 1.0 if face0 else 0.0, 1.0 if face1 else 0.0, 1.0 if face2 else 0.0


@_jit
def _distance(kind, s0, s1, s2, x, y, z):
    """Uninflated signed distance and unit outward normal of one local point: (f, nx, ny, nz)."""
    if kind == _HALFSPACE:
        return z, 0.0, 0.0, 1.0
    if kind == _SPHERE:
        length = np.sqrt((x * x + y * y) + z * z)
        if length > 0.0:
            return length - s0, x / length, y / length, z / length
        return length - s0, 0.0, 0.0, 1.0
    if kind == _CAPSULE:
        vz = z - _nmin(_nmax(z, -s1), s1)
        length = np.sqrt((x * x + y * y) + vz * vz)
        if length > 0.0:
            return length - s0, x / length, y / length, vz / length
        return length - s0, 1.0, 0.0, 0.0
    if kind == _CYLINDER:
        rho = np.sqrt(x * x + y * y)
        dist, d0, d1, _ = _box_core_3(rho - s0, abs(z) - s1, -np.inf)
        if rho > 0.0:
            ux, uy = x / rho, y / rho
        else:
            ux, uy = 1.0, 0.0
        return dist, ux * d0, uy * d0, np.copysign(d1, z)
    dist, d0, d1, d2 = _box_core_3(abs(x) - s0, abs(y) - s1, abs(z) - s2)
    return dist, np.copysign(d0, x), np.copysign(d1, y), np.copysign(d2, z)


@_jit
def local_distance_columns(kind: int, p: np.ndarray, size: np.ndarray, inflate: float):
    """Signed distance of the inflated shape at local points ``p`` (3, M), sizes ``size`` (S, M) or
    (S, 1): (dist (M,) m, unit outward normal (3, M)), as ``KindGroup.local_distance``."""
    m = p.shape[1]
    dist = np.empty(m)
    normal = np.empty((3, m))
    shared = size.shape[1] == 1
    rows = size.shape[0]
    for j in range(m):
        c = 0 if shared else j
        s0 = size[0, c] if rows > 0 else 0.0  # a halfspace has no size
        s1 = size[1, c] if rows > 1 else 0.0
        s2 = size[2, c] if rows > 2 else 0.0
        f, nx, ny, nz = _distance(kind, s0, s1, s2, p[0, j], p[1, j], p[2, j])
        dist[j] = f - inflate
        normal[0, j], normal[1, j], normal[2, j] = nx, ny, nz
    return dist, normal


# ----------------------------------------------------------------------------------------------------
# Segment entry into one inflated obstacle, local frame (_segments), one segment at a time.


@_jit
def _enter(lo, hi):
    t = _nmax(lo, 0.0)
    return t if (t <= hi and t <= 1.0) else np.inf


@_jit
def _ball_interval3(o0, o1, o2, d0, d1, d2, radius):
    a = (d0 * d0 + d1 * d1) + d2 * d2
    b = (o0 * d0 + o1 * d1) + o2 * d2
    c = ((o0 * o0 + o1 * o1) + o2 * o2) - radius * radius
    q = -b - np.copysign(np.sqrt(b * b - a * c), b)
    t1, t2 = q / a, c / q
    return _nmin(t1, t2), _nmax(t1, t2)


@_jit
def _ball_interval2(o0, o1, d0, d1, radius):
    a = d0 * d0 + d1 * d1
    b = o0 * d0 + o1 * d1
    c = (o0 * o0 + o1 * o1) - radius * radius
    q = -b - np.copysign(np.sqrt(b * b - a * c), b)
    t1, t2 = q / a, c / q
    return _nmin(t1, t2), _nmax(t1, t2)


@_jit
def _disc_interval(o0, o1, d0, d1, radius):
    if d0 == 0.0 and d1 == 0.0:  # parallel to the axis: inside throughout or never
        within = o0 * o0 + o1 * o1 <= radius * radius
        return (-np.inf if within else np.nan), np.inf
    return _ball_interval2(o0, o1, d0, d1, radius)


@_jit
def _slab1(o, d, half):
    t1 = (-half - o) / d
    t2 = (half - o) / d
    return _nmin(t1, t2), _nmax(t1, t2)


@_jit
def _bound(kind, s0, s1, s2, r, o0, o1, o2, d0, d1, d2):
    """Entry t of the bounding shape (_segments.BOUND), inf if none."""
    if kind == _HALFSPACE:
        t = (r - o2) / d2
        return max(t, 0.0) if (d2 < 0.0 and t <= 1.0) else np.inf
    if kind == _SPHERE:
        lo, hi = _ball_interval3(o0, o1, o2, d0, d1, d2, s0 + r)
        return _enter(lo, hi)
    if kind == _CAPSULE:
        radius, half = s0 + r, s1
        side_lo, side_hi = _disc_interval(o0, o1, d0, d1, radius)
        axial_lo, axial_hi = _slab1(o2, d2, half)
        t = _enter(_nmax(side_lo, axial_lo), _nmin(side_hi, axial_hi))
        for sign in (-1.0, 1.0):
            lo, hi = _ball_interval3(o0 - 0.0, o1 - 0.0, o2 - sign * half, d0, d1, d2, radius)
            t = _nmin(t, _enter(lo, hi))
        return t
    if kind == _CYLINDER:
        side_lo, side_hi = _disc_interval(o0, o1, d0, d1, s0 + r)
        axial_lo, axial_hi = _slab1(o2, d2, s1 + r)
        return _enter(_nmax(side_lo, axial_lo), _nmin(side_hi, axial_hi))
    lo0, hi0 = _slab1(o0, d0, s0 + r)
    lo1, hi1 = _slab1(o1, d1, s1 + r)
    lo2, hi2 = _slab1(o2, d2, s2 + r)
    return _enter(_nmax(_nmax(lo0, lo1), lo2), _nmin(_nmin(hi0, hi1), hi2))


@_jit
def _guess_box(s0, s1, s2, r, o0, o1, o2, d0, d1, d2, t):
    """_segments._guess_box for one segment."""
    p0, p1, p2 = o0 + t * d0, o1 + t * d1, o2 + t * d2
    w0 = 1.0 if abs(p0) > s0 else 0.0
    w1 = 1.0 if abs(p1) > s1 else 0.0
    w2 = 1.0 if abs(p2) > s2 else 0.0
    n0, n1, n2 = _nmin(_nmax(p0, -s0), s0), _nmin(_nmax(p1, -s1), s1), _nmin(_nmax(p2, -s2), s2)
    lo, hi = _ball_interval3((o0 - n0) * w0, (o1 - n1) * w1, (o2 - n2) * w2, d0 * w0, d1 * w1, d2 * w2, r)
    guess = _enter(lo, hi)
    return guess if guess <= 1.0 else t


@_jit
def _newton(kind, s0, s1, s2, r, o0, o1, o2, d0, d1, d2, t, use_guess, guess):
    """_segments.newton_entry for one segment: (lam, local normal), inf and 0 if not entered."""
    if use_guess:
        f, nx, ny, nz = _distance(kind, s0, s1, s2, o0 + guess * d0, o1 + guess * d1, o2 + guess * d2)
        f -= r
        if abs(f) <= _SURFACE_TOL:
            return guess, nx, ny, nz
        slope = (nx * d0 + ny * d1) + nz * d2
        back = guess - f / slope
        if slope < 0.0 and (f < 0.0 or guess <= t):
            t = _nmax(back, t)
    for it in range(_MAX_NEWTON):
        f, nx, ny, nz = _distance(kind, s0, s1, s2, o0 + t * d0, o1 + t * d1, o2 + t * d2)
        f -= r
        if abs(f) <= (_SURFACE_TOL if it < _MAX_NEWTON - 1 else _GRAZING_TOL):
            return t, nx, ny, nz
        slope = (nx * d0 + ny * d1) + nz * d2
        step = t - f / slope
        inside = f < 0.0
        if inside and not slope < 0.0:
            step = 0.5 * t
        if not (inside or (slope < 0.0 and step <= 1.0)):
            break
        t = _nmax(step, 0.0)
    return np.inf, 0.0, 0.0, 0.0


@_jit
def _entry_outside(kind, s0, s1, s2, r, o0, o1, o2, d0, d1, d2):
    """KindGroup.entry_outside for one segment that starts outside: (lam, local normal)."""
    t0 = _bound(kind, s0, s1, s2, r, o0, o1, o2, d0, d1, d2)
    if not t0 <= 1.0:
        return np.inf, 0.0, 0.0, 0.0
    use_guess = kind == _BOX and r > 0.0
    guess = _guess_box(s0, s1, s2, r, o0, o1, o2, d0, d1, d2, t0) if use_guess else 0.0
    return _newton(kind, s0, s1, s2, r, o0, o1, o2, d0, d1, d2, t0, use_guess, guess)


# ----------------------------------------------------------------------------------------------------
# World-frame queries over every obstacle of a set (_groups.KindGroup, ObstacleSet._pick).


@_jit
def _to_local(rot_t, origin, k, order, x, y, z, offset):
    """Point (offset) or direction in the frame of obstacle k, as ``KindGroup._local``."""
    a0 = _dot3(order, rot_t[k, 0, 0], rot_t[k, 0, 1], rot_t[k, 0, 2], x, y, z)
    a1 = _dot3(order, rot_t[k, 1, 0], rot_t[k, 1, 1], rot_t[k, 1, 2], x, y, z)
    a2 = _dot3(order, rot_t[k, 2, 0], rot_t[k, 2, 1], rot_t[k, 2, 2], x, y, z)
    if offset:
        return a0 - origin[k, 0], a1 - origin[k, 1], a2 - origin[k, 2]
    return a0, a1, a2


@_jit
def _to_world(rot_t, k, order, nx, ny, nz):
    """Local direction -> world (row vector times rot_t[k])."""
    return (_dot3(order, nx, ny, nz, rot_t[k, 0, 0], rot_t[k, 1, 0], rot_t[k, 2, 0]),
            _dot3(order, nx, ny, nz, rot_t[k, 0, 1], rot_t[k, 1, 1], rot_t[k, 2, 1]),
            _dot3(order, nx, ny, nz, rot_t[k, 0, 2], rot_t[k, 1, 2], rot_t[k, 2, 2]))


@_jit
def _signed_distance(kinds, sizes, rot_t, origin, inflate, order, x, y, z):
    """ObstacleSet.signed_distance's distance of one world point (the nearest obstacle's)."""
    best = np.inf
    for k in range(len(kinds)):
        lx, ly, lz = _to_local(rot_t, origin, k, order, x, y, z, True)
        f = _distance(kinds[k], sizes[k, 0], sizes[k, 1], sizes[k, 2], lx, ly, lz)[0] - inflate
        if k == 0 or f < best:
            best = f
    return best


@_jit
def _segment_entry(kinds, sizes, rot_t, origin, inflate, local_order, world_order, sx, sy, sz, vx, vy, vz):
    """ObstacleSet.segment_entry(s, s + v) of one segment: (lam, world normal), inf and 0 if none."""
    ex, ey, ez = sx + vx, sy + vy, sz + vz
    wx, wy, wz = ex - sx, ey - sy, ez - sz
    best, bx, by, bz = np.inf, 0.0, 0.0, 0.0
    for k in range(len(kinds)):
        kind, s0, s1, s2 = kinds[k], sizes[k, 0], sizes[k, 1], sizes[k, 2]
        o0, o1, o2 = _to_local(rot_t, origin, k, local_order, sx, sy, sz, True)
        d0, d1, d2 = _to_local(rot_t, origin, k, local_order, wx, wy, wz, False)
        f0, nx, ny, nz = _distance(kind, s0, s1, s2, o0, o1, o2)
        f0 -= inflate
        if f0 <= 0.0:
            lam = 0.0
        elif f0 * f0 <= (d0 * d0 + d1 * d1) + d2 * d2:
            lam, nx, ny, nz = _entry_outside(kind, s0, s1, s2, inflate, o0, o1, o2, d0, d1, d2)
        else:
            lam, nx, ny, nz = np.inf, 0.0, 0.0, 0.0
        if k == 0 or lam < best:
            best = lam
            bx, by, bz = _to_world(rot_t, k, world_order, nx, ny, nz)
    if best == np.inf:
        return best, 0.0, 0.0, 0.0
    return best, bx, by, bz


@_jit
def project_from_points(points, dp, reach, bound, dist, world, local, kinds, sizes, rot_t, origin, group_of,
                        num_groups, inflate, bound_margin, away_margin, inward_tol, lift, passes):
    """Eq. 9 on the displacements ``dp`` (N P, 3) (segment j from point ``j % P``), in place: the
    operations of ``controllers.models.directional_rigidity._project`` with the queries of
    ``ObstacleDistances`` (its state: ``reach`` (P,), ``bound``/``dist`` (K, P), ``world``/``local``
    (K, P, 3), every obstacle of the set in its order; ``group_of`` (K,) each obstacle's kind group)
    and ``ObstacleSet.segment_entry``. The caller has tested ``ObstacleDistances.clear`` already."""
    num = dp.shape[0]
    num_p = points.shape[0]
    num_k = len(kinds)
    # The segments that may enter something (touched), and the kind groups near any of them: as in
    # ObstacleDistances._candidates, only those groups' pairs are candidates.
    vlens = np.empty(num)
    active = np.zeros(num_groups, np.bool_)
    for j in range(num):
        i = j % num_p
        vlens[j] = np.sqrt(_einsum3(dp[j, 0], dp[j, 1], dp[j, 2], dp[j, 0], dp[j, 1], dp[j, 2]))
        if vlens[j] >= reach[i]:
            for k in range(num_k):
                if bound[k, i] <= vlens[j]:
                    active[group_of[k]] = True
    # Pass 1: the segments from the points that enter something, moving into it (entering()).
    idx = np.empty(num, np.int64)
    lam_h = np.empty(num)
    n_h = np.empty((num, 3))
    dot_h = np.empty(num)
    hits = 0
    for j in range(num):
        i = j % num_p
        vx, vy, vz = dp[j, 0], dp[j, 1], dp[j, 2]
        vlen = vlens[j]
        if not vlen >= reach[i]:
            continue
        start = points[i]
        wx, wy, wz = (start[0] + vx) - start[0], (start[1] + vy) - start[1], (start[2] + vz) - start[2]
        best, bx, by, bz = np.inf, 0.0, 0.0, 0.0
        for k in range(num_k):
            f0 = dist[k, i]
            if f0 <= 0.0:
                lam, nx, ny, nz = 0.0, world[k, i, 0], world[k, i, 1], world[k, i, 2]
            else:
                lam, nx, ny, nz = np.inf, 0.0, 0.0, 0.0
                if active[group_of[k]] and f0 <= vlen + bound_margin:
                    dots = _einsum3(world[k, i, 0], world[k, i, 1], world[k, i, 2], vx, vy, vz)
                    if dots < 0.0 or f0 <= away_margin:
                        d0, d1, d2 = _to_local(rot_t, origin, k, PLAIN, wx, wy, wz, False)
                        if f0 * f0 <= (d0 * d0 + d1 * d1) + d2 * d2:
                            t, lx, ly, lz = _entry_outside(kinds[k], sizes[k, 0], sizes[k, 1], sizes[k, 2],
                                                           inflate, local[k, i, 0], local[k, i, 1],
                                                           local[k, i, 2], d0, d1, d2)
                            if t < np.inf:
                                lam = t
                                nx, ny, nz = _to_world(rot_t, k, FMA_MIDDLE, lx, ly, lz)
            if k == 0 or lam < best:
                best, bx, by, bz = lam, nx, ny, nz
        ndot = _einsum3(bx, by, bz, vx, vy, vz)
        if best < 1.0 and ndot < -inward_tol * vlen:
            idx[hits], lam_h[hits], dot_h[hits] = j, best, ndot
            n_h[hits, 0], n_h[hits, 1], n_h[hits, 2] = bx, by, bz
            hits += 1
    if hits == 0:
        return
    # The slides (_slide), then up to passes - 1 more entries along them (_entries).
    start = np.empty((hits, 3))
    base = np.empty((hits, 3))
    rest = np.empty((hits, 3))
    up = np.empty((hits, 3))
    for h in range(hits):
        i = idx[h] % num_p
        for c in range(3):
            start[h, c] = points[i, c]
            base[h, c] = points[i, c] + lam_h[h] * dp[idx[h], c]
            rest[h, c] = (1.0 - lam_h[h]) * (dp[idx[h], c] - dot_h[h] * n_h[h, c])
    _lifts(base, up, hits, n_h, lam_h, kinds, sizes, rot_t, origin, inflate, lift)
    for h in range(hits):
        for c in range(3):
            dp[idx[h], c] = (base[h, c] + rest[h, c]) - start[h, c]
    for pass_ in range(passes):
        # The frame changes of a batch of one segment run in other BLAS kernels (module docstring).
        local_order = PLAIN if hits == 1 else FMA_FORWARD
        world_order = FMA_MIDDLE if hits == 1 else FMA_FORWARD
        kept = 0
        for h in range(hits):
            sx, sy, sz = base[h, 0] + up[h, 0], base[h, 1] + up[h, 1], base[h, 2] + up[h, 2]
            vx, vy, vz = rest[h, 0], rest[h, 1], rest[h, 2]
            lam, nx, ny, nz = _segment_entry(kinds, sizes, rot_t, origin, inflate, local_order, world_order,
                                             sx, sy, sz, vx, vy, vz)
            ndot = _einsum3(nx, ny, nz, vx, vy, vz)
            vnorm = np.sqrt(_einsum3(vx, vy, vz, vx, vy, vz))
            if lam < 1.0 and ndot < -inward_tol * vnorm:  # kept in order: rows before h are done
                idx[kept], start[kept], lam_h[kept], dot_h[kept] = idx[h], start[h], lam, ndot
                n_h[kept, 0], n_h[kept, 1], n_h[kept, 2] = nx, ny, nz
                base[kept], rest[kept] = base[h], rest[h]
                kept += 1
        if kept == 0:
            return
        hits = kept
        if pass_ == passes - 1:  # the last: stop at the next surface
            for h in range(hits):
                for c in range(3):
                    dp[idx[h], c] = (base[h, c] + lam_h[h] * rest[h, c]) - start[h, c]
            return
        for h in range(hits):
            for c in range(3):
                base[h, c] = base[h, c] + lam_h[h] * rest[h, c]
                rest[h, c] = (1.0 - lam_h[h]) * (rest[h, c] - dot_h[h] * n_h[h, c])
        _lifts(base, up, hits, n_h, lam_h, kinds, sizes, rot_t, origin, inflate, lift)
        for h in range(hits):
            for c in range(3):
                dp[idx[h], c] = (base[h, c] + rest[h, c]) - start[h, c]


@_jit
def _lifts(base, up, hits, normal, lam, kinds, sizes, rot_t, origin, inflate, lift):
    """The lifts of the next queries off the surface (``_slide``): ``up[h] = n_h depth_h``, h < hits;
    the depth inside an obstacle comes from one signed-distance query of the rows with lam = 0."""
    inside = 0
    for h in range(hits):
        inside += lam[h] == 0.0
    order = PLAIN if inside == 1 else FMA_FORWARD
    for h in range(hits):
        depth = lift
        if lam[h] == 0.0:  # in contact or penetrating already: lift the query out of the obstacle
            depth += max(-_signed_distance(kinds, sizes, rot_t, origin, inflate, order,
                                           base[h, 0], base[h, 1], base[h, 2]), 0.0)
        for c in range(3):
            up[h, c] = normal[h, c] * depth


@_jit
def exact_distances(local, kinds, sizes, rot_t, inflate, one_point):
    """Signed distance of P points to every obstacle of a set, from their local coordinates ``local``
    (K, P, 3): dist (K, P) m and world normals (K, P, 3), as ``_GroupExact``; the nearest obstacle
    (dist (P,), normal (P, 3), index (P,), -1 where no distance is finite), as
    ``ObstacleSet.signed_distance``; and the first obstacle each point is inside (-1: none) with its
    normal, as ``ObstacleDistances._inside``. ``one_point``: P is 1 (its normals' BLAS order)."""
    num_k, num_p = local.shape[0], local.shape[1]
    order = FMA_MIDDLE if one_point else FMA_FORWARD
    dist = np.empty((num_k, num_p))
    world = np.empty((num_k, num_p, 3))
    for k in range(num_k):
        for i in range(num_p):
            f, nx, ny, nz = _distance(kinds[k], sizes[k, 0], sizes[k, 1], sizes[k, 2],
                                      local[k, i, 0], local[k, i, 1], local[k, i, 2])
            dist[k, i] = f - inflate
            world[k, i, 0], world[k, i, 1], world[k, i, 2] = _to_world(rot_t, k, order, nx, ny, nz)
    value = np.empty(num_p)
    normal = np.zeros((num_p, 3))
    index = np.full(num_p, -1, np.int64)
    inside = np.full(num_p, -1, np.int64)
    inside_normal = np.zeros((num_p, 3))
    if num_k == 0:  # an empty set: nothing near, as ObstacleSet.signed_distance
        value[:] = np.inf
        return dist, world, value, normal, index, inside, inside_normal
    for i in range(num_p):
        best = 0
        for k in range(num_k):
            if dist[k, i] < dist[best, i]:
                best = k
            if inside[i] < 0 and dist[k, i] <= 0.0:
                inside[i] = k
                inside_normal[i] = world[k, i]
        value[i] = dist[best, i]
        normal[i] = world[best, i]
        if np.isfinite(value[i]):
            index[i] = best
    return dist, world, value, normal, index, inside, inside_normal


@_jit
def stacked_lower_bound(points, rot_rows, origin, ext, use_abs, is_round, radius):
    """``StackedBounds.lower_bound`` of points (P, 3): the points in every obstacle's frame (3K, P)
    and the lower bounds (K, P) m of their signed distances, ``max_k (|p_k| - e_k)`` (``p_k`` itself
    where ``use_abs`` is off), raised to the distance from the axis less ``radius`` for the round
    obstacles (``is_round`` (K,), ``radius`` (K,)). ``rot_rows`` (3K, 3), ``origin``/``ext``/``use_abs``
    (3K,), as ``StackedBounds`` holds them."""
    num_p = points.shape[0]
    num_k = rot_rows.shape[0] // 3
    order = FMA_MIDDLE if num_p == 1 else FMA_FORWARD  # (3K, 3) @ (3, 1) runs in another BLAS kernel
    local = np.empty((3 * num_k, num_p))
    bound = np.empty((num_k, num_p))
    for k in range(num_k):
        for i in range(num_p):
            x, y, z = points[i, 0], points[i, 1], points[i, 2]
            best = -np.inf
            for c in range(3):
                r = 3 * k + c
                v = _dot3(order, rot_rows[r, 0], rot_rows[r, 1], rot_rows[r, 2], x, y, z) - origin[r]
                local[r, i] = v
                best = _nmax(best, (abs(v) if use_abs[r] else v) - ext[r])
            if is_round[k]:
                lx, ly = local[3 * k, i], local[3 * k + 1, i]
                best = _nmax(best, np.sqrt(lx * lx + ly * ly) - radius[k])
            bound[k, i] = best
    return local, bound


@_jit
def box_clearance(points, boxes):
    """Lower bound (m) of the distance from any of ``points`` (P, 3) to any obstacle: the distance
    between the points' bounding box and each obstacle's world box, ``boxes`` (K, 6) ``lo, hi``
    corners (inf without obstacles or points)."""
    num_p = points.shape[0]
    if boxes.shape[0] == 0 or num_p == 0:
        return np.inf
    x0, y0, z0 = points[0, 0], points[0, 1], points[0, 2]
    x1, y1, z1 = x0, y0, z0
    for i in range(1, num_p):
        x0, y0, z0 = min(x0, points[i, 0]), min(y0, points[i, 1]), min(z0, points[i, 2])
        x1, y1, z1 = max(x1, points[i, 0]), max(y1, points[i, 1]), max(z1, points[i, 2])
    clearance2 = np.inf
    for k in range(boxes.shape[0]):
        lx, ly, lz, hx, hy, hz = boxes[k, 0], boxes[k, 1], boxes[k, 2], boxes[k, 3], boxes[k, 4], boxes[k, 5]
        gx = lx - x1 if lx > x1 else (x0 - hx if x0 > hx else 0.0)
        gy = ly - y1 if ly > y1 else (y0 - hy if y0 > hy else 0.0)
        gz = lz - z1 if lz > z1 else (z0 - hz if z0 > hz else 0.0)
        clearance2 = min(clearance2, (gx * gx + gy * gy) + gz * gz)
    return np.sqrt(clearance2)


@_jit
def max_abs(values):
    """``np.abs(values).max()`` of a non-empty C-contiguous float64 array: NaN if any entry is NaN
    (one loop instead of two array passes, a third of the time on a rope's displacements)."""
    flat = values.reshape(-1)
    out = 0.0
    for k in range(flat.size):
        a = abs(flat[k])
        if a > out or a != a:
            out = a
            if a != a:
                return a
    return out
