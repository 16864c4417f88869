"""Analytic geometry of static primitive obstacles: signed distance and segment entry.

Shapes are the MuJoCo primitives of :class:`dirigid_suite.spec.Obstacle` (``halfspace``, ``box``,
``cylinder``, ``capsule``, ``sphere``), optionally *inflated*: grown by a ball of radius ``inflate``
(a Minkowski sum), which is how a rope of radius ``r`` sees an obstacle when its centre line is
queried. An inflated box is a box with rounded edges and corners, an inflated cylinder has rounded
rims, an inflated capsule or sphere is a bigger one and an inflated halfspace is shifted along its
normal.

All shapes are convex, which gives the two facts this module relies on:

- the signed distance of the inflated shape is exactly that of the shape minus ``inflate``, inside
  as well as outside (support functions add), so one formula per kind serves every inflation;
- along any line the signed distance is a convex function of the line parameter, so Newton's method
  started outside and before the entry point approaches it monotonically from outside and never
  skips it (each tangent line lies below the function).

Queries are vectorised over points; obstacles of the same kind are stacked and queried in one pass,
so a Python loop runs only over the (at most five) kinds of a set. Lengths are metres, points are
world-frame ``(N, 3)`` float64 arrays; a single ``(3,)`` point is accepted and gives unbatched
results.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Sequence

import numpy as np

from dirigid_suite.spec import OBSTACLE_KINDS, Obstacle

__all__ = ["ObstacleSet", "segment_entry", "signed_distance"]

# An entry point is accepted once it lies this close to the surface (m): far below the 1e-9 m asked
# of the queries, above the float64 rounding of coordinates of order 1 m, and below the offsets by
# which callers lift a point off a surface it touches (1e-10 m) so that it does not count as inside.
_SURFACE_TOL = 1e-12
# Newton converges quadratically at a transversal entry and linearly (the distance falls fourfold per
# step) at an exact tangency, so this cap is not reached in practice; it only bounds the loop.
_MAX_NEWTON = 64
# Accepted at the last iteration (grazing contacts); still far below any physical scale.
_GRAZING_TOL = 1e-9
# Guards divisions by a norm that is zero only where the quotient is not used.
_TINY = 1e-300

# Internally points are stored component-first, (3, M), in the obstacle frame, one column per
# (obstacle, point) pair: each coordinate is then a contiguous row, which makes the elementwise
# arithmetic several times faster than on (M, 3) columns for the few hundred points of a rope.
# Shape parameters travel along as (S, M) or (S, 1) arrays: the MuJoCo size of each column's obstacle.
_LocalDistance = Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]


# ----------------------------------------------------------------------------------------------------
# Input checking.


def _as_points(points, name: str) -> tuple[np.ndarray, bool]:
    """Return ``points`` as a finite (N, 3) float64 array and whether a single (3,) point was given."""
    try:
        p = np.asarray(points, dtype=float)
    except (TypeError, ValueError) as err:
        raise ValueError(f"{name} must be a numeric array of shape (N, 3) or (3,)") from err
    single = p.shape == (3,)
    if single:
        p = p[None, :]
    if p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f"{name} must have shape (N, 3) or (3,), got {p.shape}")
    if not np.isfinite(p).all():
        raise ValueError(f"{name} must be finite (no NaN or inf)")
    return p, single


def _as_segments(starts, ends) -> tuple[np.ndarray, np.ndarray, bool]:
    """Check a batch of segments: both (N, 3), or both (3,) for a single segment."""
    s, single_s = _as_points(starts, "starts")
    e, single_e = _as_points(ends, "ends")
    if s.shape != e.shape or single_s != single_e:
        raise ValueError(
            f"starts and ends must have the same shape, (N, 3) or (3,), got {np.shape(starts)} and "
            f"{np.shape(ends)}"
        )
    return s, e, single_s


def _check_inflate(inflate) -> float:
    """Return ``inflate`` as a float, raising ValueError unless it is finite and >= 0 (m)."""
    value = float(inflate)
    if not np.isfinite(value) or value < 0.0:
        raise ValueError(f"inflate must be a finite distance >= 0 (m), got {inflate!r}")
    return value


def _check_obstacle(obstacle) -> Obstacle:
    if not isinstance(obstacle, Obstacle):
        raise TypeError(f"expected a dirigid_suite.spec.Obstacle, got {type(obstacle).__name__}")
    return obstacle


# ----------------------------------------------------------------------------------------------------
# Signed distance of each uninflated shape: p (3, M), size (S, M) -> (dist (M,), unit normal (3, M)).
# Where the nearest surface point is not unique (on the medial axis: the centre of a sphere, the axis
# of a cylinder, the diagonal planes inside a box) one of the valid normals is returned.


def _unit_or(v: np.ndarray, norm: np.ndarray, fallback: tuple[float, ...]) -> np.ndarray:
    """Columns of v (K, M) divided by norm (M,), or ``fallback`` (K,) where norm is 0 (where any
    direction is valid)."""
    ok = norm > 0.0
    return np.where(ok, v / np.where(ok, norm, 1.0), np.array(fallback)[:, None])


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
    inner = q.max(axis=0)  # > 0 exactly when the point is outside
    outside = inner > 0.0
    out = np.maximum(q, 0.0)
    outer = np.sqrt((out * out).sum(axis=0))
    dist = np.where(outside, outer, inner)
    # Inside: the nearest face is the one of largest excess; keep the first of tied faces so that
    # the normal stays a unit vector on the diagonal planes.
    face = q == inner
    for k in range(1, len(q)):
        face[k] &= ~face[:k].any(axis=0)
    return dist, np.where(outside, out / np.maximum(outer, _TINY), face)


def _sd_box(p: np.ndarray, size: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    dist, direction = _sd_box_core(np.abs(p) - size)
    return dist, np.copysign(direction, p)


def _sd_cylinder(p: np.ndarray, size: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    # A cylinder is a 2D box in (distance from the axis, |z|).
    rho = np.sqrt(p[0] * p[0] + p[1] * p[1])
    dist, direction = _sd_box_core(np.stack([rho - size[0], np.abs(p[2]) - size[1]]))
    normal = np.empty_like(p)
    normal[:2] = _unit_or(p[:2], rho, (1.0, 0.0)) * direction[0]
    normal[2] = np.copysign(direction[1], p[2])
    return dist, normal


_LOCAL_DISTANCE: dict[str, _LocalDistance] = {
    "halfspace": _sd_halfspace,
    "sphere": _sd_sphere,
    "capsule": _sd_capsule,
    "cylinder": _sd_cylinder,
    "box": _sd_box,
}


# ----------------------------------------------------------------------------------------------------
# Exact intersection of segments with a shape that contains the inflated obstacle, obstacle frame.
# o, d (3, M): segment starts (outside the inflated obstacle) and displacements; size (S, M); r: the
# inflation (m). Returns t (M,): the first parameter in [0, 1] at which o + t d is in the bounding
# shape, inf if none. For halfspaces, spheres, capsules and uninflated boxes and cylinders the bounding
# shape is the inflated obstacle itself, so t is its entry; for rounded boxes and cylinders it is the
# box (cylinder) grown by r across every face, a lower bound of the entry that Newton's method then
# carries to the rounded surface.
#
# These run under np.errstate(divide="ignore", invalid="ignore"): an empty interval shows up as NaN
# (no real root, 0/0 for a segment lying in a face plane), and every comparison with NaN is False, so
# it reads as "not entered" without a guard per division.


def _enter(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """First t in [0, 1] of the interval [lo, hi] of a convex set along a segment, inf if none."""
    t = np.maximum(lo, 0.0)
    return np.where((t <= hi) & (t <= 1.0), t, np.inf)


def _ball_interval(o: np.ndarray, d: np.ndarray, radius: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Interval where |o + t d| <= radius (rows of o, d are the coordinates: 3 for a ball, 2 for an
    infinite cylinder along z); NaN when the line misses.

    The roots of a t^2 + 2 b t + c are taken as q / a and c / q with q = -b - sign(b) sqrt(b^2 - ac),
    which avoids the cancellation of the textbook formula when the start lies close to the surface.
    """
    a = (d * d).sum(axis=0)
    b = (o * d).sum(axis=0)
    c = (o * o).sum(axis=0) - radius * radius
    q = -b - np.copysign(np.sqrt(b * b - a * c), b)
    t1, t2 = q / a, c / q
    return np.minimum(t1, t2), np.maximum(t1, t2)


def _disc_interval(o: np.ndarray, d: np.ndarray, radius: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Interval inside the infinite cylinder x^2 + y^2 <= radius^2."""
    lo, hi = _ball_interval(o[:2], d[:2], radius)
    # A segment parallel to the axis stays inside throughout or never.
    along = (d[0] == 0.0) & (d[1] == 0.0)
    if along.any():
        within = o[0] * o[0] + o[1] * o[1] <= radius * radius
        lo = np.where(along, np.where(within, -np.inf, np.nan), lo)
        hi = np.where(along, np.inf, hi)
    return lo, hi


def _slab_interval(o: np.ndarray, d: np.ndarray, half: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Interval where |o_k + t d_k| <= half_k for every row k of o, d (K, M); half (K, M)."""
    # d_k = 0 gives -inf/+inf inside the slab, a same-signed pair outside: both read right below.
    t1 = (-half - o) / d
    t2 = (half - o) / d
    return np.minimum(t1, t2).max(axis=0), np.maximum(t1, t2).min(axis=0)


def _bound_halfspace(o: np.ndarray, d: np.ndarray, size: np.ndarray, r: float) -> np.ndarray:
    del size
    t = (r - o[2]) / d[2]  # starts are above the plane z = r; only a downward segment reaches it
    return np.where((d[2] < 0.0) & (t <= 1.0), np.maximum(t, 0.0), np.inf)


def _bound_sphere(o: np.ndarray, d: np.ndarray, size: np.ndarray, r: float) -> np.ndarray:
    return _enter(*_ball_interval(o, d, size[0] + r))


def _bound_capsule(o: np.ndarray, d: np.ndarray, size: np.ndarray, r: float) -> np.ndarray:
    # The capsule is the union of a finite cylinder and two end balls; its entry is the earliest
    # entry into one of the three convex pieces.
    radius, half = size[0] + r, size[1]
    side_lo, side_hi = _disc_interval(o, d, radius)
    axial_lo, axial_hi = _slab_interval(o[2:], d[2:], half[None])
    t = _enter(np.maximum(side_lo, axial_lo), np.minimum(side_hi, axial_hi))
    for sign in (-1.0, 1.0):
        centre = np.zeros_like(o)
        centre[2] = sign * half
        t = np.minimum(t, _enter(*_ball_interval(o - centre, d, radius)))
    return t


def _bound_cylinder(o: np.ndarray, d: np.ndarray, size: np.ndarray, r: float) -> np.ndarray:
    side_lo, side_hi = _disc_interval(o, d, size[0] + r)
    axial_lo, axial_hi = _slab_interval(o[2:], d[2:], size[1:] + r)
    return _enter(np.maximum(side_lo, axial_lo), np.minimum(side_hi, axial_hi))


def _bound_box(o: np.ndarray, d: np.ndarray, size: np.ndarray, r: float) -> np.ndarray:
    return _enter(*_slab_interval(o, d, size + r))


# Rounded boxes: a start for Newton's method from the entry t of the grown shape, nearer to the entry
# than t and most often on it. o, d (3, M), size (S, M), r > 0, t (M,) -> (M,); the caller verifies it.


def _guess_box(o: np.ndarray, d: np.ndarray, size: np.ndarray, r: float, t: np.ndarray) -> np.ndarray:
    """The rounded box is the union of the box grown across each pair of faces, the cylinders of
    radius r round its edges and the balls round its corners. Guess the piece from where the grown box
    is entered (past the box along one axis: a face; two: an edge; three: a corner) and intersect it:
    the entry into the coordinates past the box, as a ball of radius r in those coordinates only."""
    p = o + t * d
    past = np.abs(p) > size
    nearest = np.clip(p, -size, size)  # on the face, edge or corner beside p
    guess = _enter(*_ball_interval((o - nearest) * past, d * past, r))
    return np.where(guess <= 1.0, guess, t)


# The rim of a rounded cylinder is a torus, with no such closed form; Newton's method reaches it from
# the grown cylinder's entry in a few steps.
_GUESS = {"box": _guess_box}

_BOUND = {
    "halfspace": _bound_halfspace,
    "sphere": _bound_sphere,
    "capsule": _bound_capsule,
    "cylinder": _bound_cylinder,
    "box": _bound_box,
}


def _columns(size: np.ndarray, index: np.ndarray) -> np.ndarray:
    """The columns ``index`` of a size array; a (S, 1) one is shared by every column."""
    return size if size.shape[1] == 1 else size[:, index]


def _newton_entry(
    distance: _LocalDistance,
    o: np.ndarray,
    d: np.ndarray,
    size: np.ndarray,
    t: np.ndarray,
    guess: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Entry of segments o + t d (t in [0, 1]) into a convex body, from lower bounds t (M,) of it.

    ``distance(p, size)`` maps (3, M) points to (signed distance (M,), unit gradient (3, M)).
    Newton's method on f(t) = distance(o + t d) moves monotonically toward the entry from outside
    because f is convex; it stops when the point is within _SURFACE_TOL of the surface, and declares
    a miss when the slope is not negative (f cannot fall any more) or the next iterate passes t = 1.
    Where the starting t is already on the surface (flat, cylindrical and spherical parts, intersected
    exactly) the first evaluation confirms it. ``guess`` (M,), if given, is a likelier entry tried
    first; where it is not on the surface the iteration starts from t, or from the Newton step back
    from the guess when that is inside (both lower bounds: take the later). Returns (t (M,), inf where
    the segment does not enter; outward normal at the entry (3, M), zero where it does not).
    """
    lam = np.full(t.shape, np.inf)
    normal = np.zeros_like(o)
    rows = np.arange(t.size)  # which of the segments o, d, size and t still hold
    if guess is not None:
        f, n = distance(o + guess * d, size)
        done = np.abs(f) <= _SURFACE_TOL
        lam[done], normal[:, done] = guess[done], n[:, done]
        slope = (n * d).sum(axis=0)
        back = guess - f / slope
        # A Newton step is a lower bound from inside, and from outside when the guess fell back to t.
        t = np.where((slope < 0.0) & ((f < 0.0) | (guess <= t)), np.maximum(back, t), t)
        keep = ~done
        if not keep.any():
            return lam, normal
        rows, o, d, size, t = rows[keep], o[:, keep], d[:, keep], _columns(size, keep), t[keep]
    for it in range(_MAX_NEWTON):
        f, n = distance(o + t * d, size)
        done = np.abs(f) <= (_SURFACE_TOL if it < _MAX_NEWTON - 1 else _GRAZING_TOL)
        if done.any():
            lam[rows[done]] = t[done]
            normal[:, rows[done]] = n[:, done]
            if done.all():
                break
        slope = (n * d).sum(axis=0)
        step = t - f / slope
        # Inside (only through rounding of the starting bound) a Newton step lands outside and
        # before the entry as well; if the slope gives no direction there, back off halfway.
        inside = f < 0.0
        step = np.where(inside & ~(slope < 0.0), 0.5 * t, step)
        keep = ~done & (inside | ((slope < 0.0) & (step <= 1.0)))
        if not keep.all():
            if not keep.any():
                break
            rows, o, d, size, step = rows[keep], o[:, keep], d[:, keep], _columns(size, keep), step[keep]
        t = np.maximum(step, 0.0)
    return lam, normal


# ----------------------------------------------------------------------------------------------------
# Obstacles of one kind, stacked.


class _Group:
    """K obstacles of one kind with their frames, queried together.

    Column ``k * N + i`` of the internal (3, K N) arrays is point ``i`` in the frame of obstacle ``k``.
    """

    def __init__(self, kind: str, obstacles: Sequence[Obstacle], inflate: float):
        self.kind = kind
        self.inflate = inflate
        self.distance = _LOCAL_DISTANCE[kind]
        self.bound = _BOUND[kind]
        self.guess = _GUESS.get(kind) if inflate > 0.0 else None
        # rot_t (K, 3, 3) maps world directions into each obstacle frame; local = rot_t x - origin.
        self.rot_t = np.stack([o.rotation().T for o in obstacles])
        self.origin = self.rot_t @ np.array([o.pos for o in obstacles], dtype=float)[:, :, None]
        self.count = len(obstacles)
        self.size = np.array([o.size for o in obstacles], dtype=float).reshape(self.count, -1).T

    def _local(self, x: np.ndarray, offset: bool = True) -> np.ndarray:
        """(N, 3) world points (or directions, offset=False) -> (3, K N) local columns."""
        p = self.rot_t @ x.T  # (K, 3, N)
        if offset:
            p -= self.origin
        return p.transpose(1, 0, 2).reshape(3, -1)

    def _world(self, normal: np.ndarray, n: int) -> np.ndarray:
        """(3, K N) local directions -> (K, N, 3) world directions."""
        return normal.reshape(3, self.count, n).transpose(1, 2, 0) @ self.rot_t

    def _sizes(self, n: int) -> np.ndarray:
        """(S, K N): the size of each column's obstacle."""
        return self.size if self.size.shape[1] == 1 else np.repeat(self.size, n, axis=1)

    def local_distance(self, p: np.ndarray, size: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        dist, normal = self.distance(p, size)
        return dist - self.inflate, normal

    def signed_distance(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(N, 3) world points -> (dist (K, N), world normal (K, N, 3))."""
        n = len(points)
        dist, normal = self.local_distance(self._local(points), self._sizes(n))
        return dist.reshape(self.count, n), self._world(normal, n)

    def segment_entry(self, starts: np.ndarray, ends: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(N, 3), (N, 3) world segments -> (lam (K, N), world normal (K, N, 3))."""
        n = len(starts)
        o, d, size = self._local(starts), self._local(ends - starts, offset=False), self._sizes(n)
        f0, n0 = self.local_distance(o, size)
        inside = f0 <= 0.0
        lam = np.where(inside, 0.0, np.inf)
        normal = n0 * inside
        # The distance is 1-Lipschitz, so a segment shorter than its start's distance cannot reach
        # the surface: most segments of a rollout are dismissed here without further work.
        reach = np.flatnonzero(~inside & (f0 * f0 <= (d * d).sum(axis=0)))
        if reach.size:
            o, d, size = o[:, reach], d[:, reach], _columns(size, reach)
            with np.errstate(divide="ignore", invalid="ignore"):
                t0 = self.bound(o, d, size, self.inflate)
                hit = np.flatnonzero(t0 <= 1.0)
                if hit.size:
                    rows = reach[hit]
                    o, d, size, t0 = o[:, hit], d[:, hit], _columns(size, hit), t0[hit]
                    guess = self.guess(o, d, size, self.inflate, t0) if self.guess else None
                    lam[rows], normal[:, rows] = _newton_entry(self.local_distance, o, d, size, t0, guess)
        return lam.reshape(self.count, n), self._world(normal, n)


@functools.lru_cache(maxsize=256)
def _single(obstacle: Obstacle, inflate: float) -> _Group:
    # Scenes query the same few obstacles every step: keep their frames instead of rebuilding them.
    return _Group(obstacle.kind, [obstacle], inflate)


def _group_of_one(obstacle: Obstacle, inflate: float) -> _Group:
    obstacle, inflate = _check_obstacle(obstacle), _check_inflate(inflate)
    try:
        return _single(obstacle, inflate)
    except TypeError:  # an obstacle built with list fields is not hashable; prepare it uncached
        return _Group(obstacle.kind, [obstacle], inflate)


# ----------------------------------------------------------------------------------------------------
# Public queries.


def signed_distance(
    obstacle: Obstacle, points: np.ndarray, inflate: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """Signed distance of points to an obstacle grown by ``inflate``.

    Args:
        obstacle: the obstacle.
        points: (N, 3) world points, m (or one (3,) point).
        inflate: radius of the ball the obstacle is grown by (Minkowski sum), m, >= 0.

    Returns:
        dist (N,): m, > 0 outside, < 0 inside, 0 on the surface of the inflated obstacle.
        normal (N, 3): outward unit normal, in the world frame, of the surface point nearest to each
        point; defined inside too and on edges and corners (where it is one valid choice).
        For a (3,) input: a 0-d dist and a (3,) normal.
    """
    group = _group_of_one(obstacle, inflate)
    p, single = _as_points(points, "points")
    dist, normal = group.signed_distance(p)
    return (dist[0, 0], normal[0, 0]) if single else (dist[0], normal[0])


def segment_entry(
    obstacle: Obstacle, starts: np.ndarray, ends: np.ndarray, inflate: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """Where segments first enter an obstacle grown by ``inflate``.

    Exact, by ray intersection in closed form wherever the surface has one: planes, cylinders and
    spheres, including the rounded edges and corners of an inflated box (the piece met is guessed from
    the entry into the grown box and verified). The rounded rim of an inflated cylinder (a torus), and
    any guess that fails verification, is reached by Newton's method on the exact signed distance,
    monotone from outside (see the module docstring), until the entry point lies within 1e-12 m of the
    surface. A segment that only touches the surface tangentially (grazing) may count as entering.

    Args:
        obstacle: the obstacle.
        starts, ends: (N, 3) world segment end points, m (or one (3,) segment).
        inflate: radius of the ball the obstacle is grown by, m, >= 0.

    Returns:
        lam (N,): fraction in [0, 1] of the way from start to end at which the segment first enters;
        inf where it never does. A start inside or on the surface (dist <= 0) gives 0.
        normal (N, 3): outward unit world normal at the entry point (at the surface point nearest to
        the start when lam = 0); zeros where lam is inf.
    """
    group = _group_of_one(obstacle, inflate)
    s, e, single = _as_segments(starts, ends)
    lam, normal = group.segment_entry(s, e)
    return (lam[0, 0], normal[0, 0]) if single else (lam[0], normal[0])


class ObstacleSet:
    """Several obstacles queried together; inflation (e.g. by the rope radius) fixed at construction.

    Queries return, per point, the result of the nearest (``signed_distance``) or earliest entered
    (``segment_entry``) obstacle and its index into :attr:`obstacles`; ties go to the lower index.
    Obstacles of one kind are evaluated in one vectorised pass.
    """

    def __init__(self, obstacles: Sequence[Obstacle], inflate: float = 0.0):
        self._obstacles = tuple(_check_obstacle(o) for o in obstacles)
        self._inflate = _check_inflate(inflate)
        self._groups: list[tuple[np.ndarray, _Group]] = []  # (indices into obstacles, group)
        for kind in OBSTACLE_KINDS:
            index = [k for k, o in enumerate(self._obstacles) if o.kind == kind]
            if index:
                group = _Group(kind, [self._obstacles[k] for k in index], self._inflate)
                self._groups.append((np.array(index), group))

    # Read-only: the stacked frames are built from them once.
    @property
    def obstacles(self) -> tuple[Obstacle, ...]:
        return self._obstacles

    @property
    def inflate(self) -> float:
        """Radius (m) by which every obstacle is grown."""
        return self._inflate

    def __len__(self) -> int:
        return len(self.obstacles)

    def __repr__(self) -> str:
        names = ", ".join(repr(o.name) for o in self.obstacles)
        return f"ObstacleSet([{names}], inflate={self.inflate})"

    def inflated(self, extra: float) -> ObstacleSet:
        """A new set with inflation ``inflate + extra`` (m); the total must stay >= 0."""
        return ObstacleSet(self.obstacles, self.inflate + float(extra))

    def signed_distance(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(N, 3) world points -> (dist (N,), normal (N, 3), index (N,) int) of the nearest obstacle.

        An empty set gives dist = +inf, normal = 0 and index = -1.
        """
        p, single = _as_points(points, "points")
        return self._pick([(index, g.signed_distance(p)) for index, g in self._groups], len(p), single)

    def segment_entry(
        self, starts: np.ndarray, ends: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(N, 3), (N, 3) world segments -> (lam (N,), normal (N, 3), index (N,) int) of the earliest
        entry (see :func:`segment_entry`). Where no obstacle is entered: inf, 0 and -1.
        """
        s, e, single = _as_segments(starts, ends)
        return self._pick([(index, g.segment_entry(s, e)) for index, g in self._groups], len(s), single)

    def penetration(self, points: np.ndarray) -> np.ndarray:
        """(N, 3) world points -> depth (N,) inside the deepest obstacle, m; >= 0, and 0 outside all."""
        return np.maximum(-self.signed_distance(points)[0], 0.0)

    def _pick(self, results, n: int, single: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Per point, the (value, normal) of the obstacle with the smallest value, and its index.

        ``results`` holds, per group, (obstacle indices (K,), (values (K, N), normals (K, N, 3))).
        Where no value is finite (an empty set, or no entry) the index is -1 and the normal 0.
        """
        if not results:
            value, normal, index = np.full(n, np.inf), np.zeros((n, 3)), np.full(n, -1)
        else:
            values = np.empty((len(self.obstacles), n))
            normals = np.empty((len(self.obstacles), n, 3))
            for k, (v, nrm) in results:
                values[k], normals[k] = v, nrm
            index = values.argmin(axis=0)
            cols = np.arange(n)
            value, normal = values[index, cols], normals[index, cols]
            index = np.where(np.isfinite(value), index, -1)
        return (value[0], normal[0], index[0]) if single else (value, normal, index)
