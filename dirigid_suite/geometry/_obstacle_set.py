"""Analytic geometry of static primitive obstacles: signed distance and segment entry.

Shapes are the MuJoCo primitives of :class:`dirigid_suite.geometry.Obstacle` (``halfspace``, ``box``,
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

:class:`ObstacleDistances` (``ObstacleSet.distances(points)``) answers the same queries for segments
that all start at one state's points, as a model's obstacle projection asks them: built once per
state, its exact distances are computed at most once and shared (with constraints and scoring), and
cheap bounds dismiss the (point, obstacle) pairs that a motion cannot bring into contact.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence

import numpy as np

from dirigid_suite.geometry._groups import KindGroup, StackedBounds, world_box
from dirigid_suite.geometry._kernels import KIND_CODES, box_clearance, exact_distances, max_abs, project_from_points
from dirigid_suite.geometry._obstacle import OBSTACLE_KINDS, Obstacle
from dirigid_suite.geometry._segments import GRAZING_TOL

# The work is split over sibling modules: _kernels (compiled loops: signed distance and normal of each
# kind, and a model's whole obstacle projection), _segments (segment entry: closed forms and the
# Newton refinement) and _groups (obstacles of one kind stacked in their frames). This module checks
# inputs and combines the groups.

# A (point, obstacle) pair is dismissed without its exact distance only when the cheap lower bound
# exceeds the segment's length by this much (m): far above the rounding of the bound (about 1e-15 m
# for coordinates of order 1 m) and of the segment's length as the exact query sees it.
_BOUND_MARGIN = 1e-9
# A segment that starts farther than this (m) outside a convex obstacle and does not move toward it
# (v . n0 >= 0, n0 the outward normal of the nearest surface point) stays on the far side of the
# tangent plane at that point, so it never comes closer than its start. The exact query then finds no
# entry either: it accepts a point at most GRAZING_TOL from the surface, and this margin is larger.
_AWAY_MARGIN = 2.0 * GRAZING_TOL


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
        raise TypeError(f"expected a dirigid_suite.geometry.Obstacle, got {type(obstacle).__name__}")
    return obstacle


# ----------------------------------------------------------------------------------------------------
# Groups of a single obstacle, for the one-obstacle queries.


@functools.lru_cache(maxsize=256)
def _single(obstacle: Obstacle, inflate: float) -> KindGroup:
    # Scenes query the same few obstacles every step: keep their frames instead of rebuilding them.
    return KindGroup(obstacle.kind, [obstacle], inflate)


def _group_of_one(obstacle: Obstacle, inflate: float) -> KindGroup:
    obstacle, inflate = _check_obstacle(obstacle), _check_inflate(inflate)
    try:
        return _single(obstacle, inflate)
    except TypeError:  # an obstacle built with list fields is not hashable; prepare it uncached
        return KindGroup(obstacle.kind, [obstacle], inflate)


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
        self._groups: list[tuple[np.ndarray, KindGroup]] = []  # (indices into obstacles, group)
        for kind in OBSTACLE_KINDS:
            index = [k for k, o in enumerate(self._obstacles) if o.kind == kind]
            if index:
                group = KindGroup(kind, [self._obstacles[k] for k in index], self._inflate)
                self._groups.append((np.array(index), group))
        # Lowered by the margin the segment queries of ObstacleDistances dismiss pairs with.
        self._bounds = StackedBounds(self._obstacles, self._inflate, _BOUND_MARGIN)
        self._boxes = [world_box(o, self._inflate) for o in self._obstacles]

    @functools.cached_property
    def _box_array(self) -> np.ndarray:
        """(K, 6) m: each obstacle's world box (``world_box``), lo then hi corners."""
        return np.array([lo + hi for lo, hi in self._boxes], dtype=float).reshape(-1, 6)

    @functools.cached_property
    def _flat(self) -> _FlatObstacles:
        """The obstacles as the compiled projection reads them (built on first use)."""
        return _FlatObstacles.of(len(self._obstacles), self._groups)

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
        return self._pick_signed_distance(p, single)

    def signed_distance_unchecked(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`signed_distance` of points the caller made itself, finite (N, 3) float64, without
        re-checking them (a model's obstacle projection asks this of its own intermediate points)."""
        return self._pick_signed_distance(points, False)

    def _pick_signed_distance(self, p: np.ndarray, single: bool):
        return self._pick([(index, g.signed_distance(p)) for index, g in self._groups], len(p), single)

    def segment_entry(
        self, starts: np.ndarray, ends: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(N, 3), (N, 3) world segments -> (lam (N,), normal (N, 3), index (N,) int) of the earliest
        entry (see :func:`segment_entry`). Where no obstacle is entered: inf, 0 and -1.
        """
        s, e, single = _as_segments(starts, ends)
        return self._pick_segment_entry(s, e, single)

    def segment_entry_unchecked(
        self, starts: np.ndarray, ends: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`segment_entry` of segments the caller made itself, finite (N, 3) float64, unchecked."""
        return self._pick_segment_entry(starts, ends, False)

    def _pick_segment_entry(self, s: np.ndarray, e: np.ndarray, single: bool):
        return self._pick([(index, g.segment_entry(s, e)) for index, g in self._groups], len(s), single)

    def penetration(self, points: np.ndarray) -> np.ndarray:
        """(N, 3) world points -> depth (N,) inside the deepest obstacle, m; >= 0, and 0 outside all."""
        return np.maximum(-self.signed_distance(points)[0], 0.0)

    def distances(self, points: np.ndarray, *, check: bool = True) -> ObstacleDistances:
        """The set seen from the points ``(P, 3)``: see :class:`ObstacleDistances`.

        Cheap to build (the exact distances are computed when first needed): compute it once per state
        and share it between the model's obstacle projection, constraints and scoring.
        ``check=False`` skips the validation and the copy of ``points``, for a caller that owns a
        finite (P, 3) float64 array and never modifies it.
        """
        if check:
            return ObstacleDistances(self, points)
        return ObstacleDistances._of_checked(self, points)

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


# ----------------------------------------------------------------------------------------------------
# Queries from fixed points, reused across many segments.



class _FlatObstacles:
    """Every obstacle of a set in its order, as the compiled projection reads them: kind code (K,),
    sizes (K, 3) (zero-padded), ``rot_t`` (K, 3, 3) and ``origin`` (K, 3), the very numbers of their
    kind groups, and each one's group (K,)."""

    __slots__ = ("kinds", "sizes", "rot_t", "origin", "group_of")

    @classmethod
    def of(cls, count: int, groups: list) -> _FlatObstacles:
        out = cls()
        out.kinds = np.zeros(count, np.int64)
        out.sizes = np.zeros((count, 3))
        out.rot_t = np.zeros((count, 3, 3))
        out.origin = np.zeros((count, 3))
        out.group_of = np.zeros(count, np.int64)
        for g, (index, group) in enumerate(groups):
            out.kinds[index] = KIND_CODES[group.kind]
            out.sizes[index, : group.size.shape[0]] = group.size.T
            out.rot_t[index] = group.rot_t
            out.origin[index] = group.origin[:, :, 0]
            out.group_of[index] = g
        return out


def _at(a: np.ndarray, ip: np.ndarray | None) -> np.ndarray:
    """The columns ``ip`` (axis 1) of a per-(obstacle, point) array; all of them for None."""
    return a if ip is None else a[:, ip]


def _rows(a: np.ndarray, ip: np.ndarray | None) -> np.ndarray:
    """The rows ``ip`` of a per-point array; all of them for None."""
    return a if ip is None else a[ip]


class _GroupExact:
    """Exact signed distances of P points to the K obstacles of one kind group: views of the arrays
    of every obstacle (:meth:`ObstacleDistances._every_group`).

    Attributes: ``local`` (3, K, P) m, the points in each obstacle frame; ``dist`` (K, P) m; ``world``
    (K, P, 3) outward unit normals (world frame).
    """

    __slots__ = ("local", "dist", "world")

    @classmethod
    def of(cls, local: np.ndarray, dist: np.ndarray, world: np.ndarray) -> _GroupExact:
        """From (K, P, 3) local coordinates, (K, P) distances and (K, P, 3) normals."""
        out = object.__new__(cls)
        out.local, out.dist, out.world = local.transpose(2, 0, 1), dist, world
        return out


class ObstacleDistances:
    """An :class:`ObstacleSet` seen from fixed points ``p_i`` (P, 3): distances and segment entries.

    Built by :meth:`ObstacleSet.distances` once per state. It answers, for those points only,

    - the nearest obstacle (:attr:`dist`, :attr:`normal`, :attr:`index`, :attr:`penetration`), equal to
      ``ObstacleSet.signed_distance(points)``, computed on first use and then shared by every caller;
    - the entry of segments ``p_i -> p_i + v`` (:meth:`segment_entry`, for one or many ``v`` per point),
      equal to ``ObstacleSet.segment_entry(points, points + v)`` up to rounding (1e-15).

    Segment queries are cheap because everything that depends only on the points is kept: a lower
    bound of the distance to every obstacle (one stacked pass at construction) dismisses the pairs a
    segment is too short to reach; the exact distances and normals of a kind group are computed at
    most once, when a segment comes near one of its obstacles; a point inside an obstacle enters it at
    lam = 0 whatever the segment; and only pairs that start outside, can reach the surface and move
    toward it run the closed-form and Newton entry code. Not thread-safe while its lazy parts are built.
    """

    def __init__(self, obstacles: ObstacleSet, points: np.ndarray):
        if not isinstance(obstacles, ObstacleSet):
            raise TypeError(f"obstacles must be an ObstacleSet, got {type(obstacles).__name__}")
        p = _as_points(points, "points")[0].copy()  # a copy: the caller may reuse its buffer
        p.flags.writeable = False
        self._setup(obstacles, p)

    @classmethod
    def _of_checked(cls, obstacles: ObstacleSet, points: np.ndarray) -> ObstacleDistances:
        """For callers that own ``points`` (finite, (P, 3) float64, never modified): no check, no copy."""
        out = object.__new__(cls)
        out._setup(obstacles, points)
        return out

    def _setup(self, obstacles: ObstacleSet, points: np.ndarray) -> None:
        self._set = obstacles
        self._points = points
        # A lower bound of every point's distance to every obstacle: their bounding boxes' distance.
        self._clearance = box_clearance(points, obstacles._box_array) - _BOUND_MARGIN
        self._bound_: np.ndarray | None = None  # per (obstacle, point) lower bounds, when needed
        self._stacked_local: np.ndarray | None = None  # (3K, P): the points in every frame, with them
        self._reach_: np.ndarray | None = None
        self._exact: list[_GroupExact | None] = [None] * len(obstacles._groups)
        # Per point: the first obstacle it is inside (-1: none) and that obstacle's normal. Built with
        # the first exact distances; a kind group not computed yet has no point inside (see entries).
        self._inside: np.ndarray | None = None
        self._inside_normal: np.ndarray | None = None
        self._nearest: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self._flat_exact: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None

    def __repr__(self) -> str:
        return f"ObstacleDistances(P={len(self._points)}, obstacles={len(self._set)})"

    @property
    def _bound(self) -> np.ndarray:
        """(K, P) m, lower bounds of the distance of each point to each obstacle, less _BOUND_MARGIN."""
        if self._bound_ is None:
            self._bound_, self._stacked_local = self._set._bounds.lower_bound(self._points)
        return self._bound_

    @property
    def _reach(self) -> np.ndarray:
        """(P,) m: a segment from point i shorter than this enters nothing."""
        if self._reach_ is None:
            count, bound = len(self._set), self._bound
            if count > 1:
                self._reach_ = bound.min(axis=0)
            else:
                self._reach_ = bound[0] if count else np.full(len(self._points), np.inf)
        return self._reach_

    @property
    def obstacles(self) -> ObstacleSet:
        return self._set

    @property
    def points(self) -> np.ndarray:
        """(P, 3) m, the points (read-only)."""
        return self._points

    # Nearest obstacle, as ObstacleSet.signed_distance(points).

    def nearest(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(dist (P,) m, outward normal (P, 3), index (P,) int) of the nearest obstacle of each point."""
        if self._nearest is None:
            if not len(self._set):
                self._nearest = self._set._pick([], len(self._points), False)
            else:
                self._every_group()
        return self._nearest

    @property
    def dist(self) -> np.ndarray:
        """(P,) m, signed distance to the nearest inflated obstacle (> 0 outside)."""
        return self.nearest()[0]

    @property
    def normal(self) -> np.ndarray:
        """(P, 3) outward unit normal at the nearest surface point."""
        return self.nearest()[1]

    @property
    def index(self) -> np.ndarray:
        """(P,) int, index of the nearest obstacle into ``obstacles.obstacles``; -1 for an empty set."""
        return self.nearest()[2]

    @property
    def penetration(self) -> np.ndarray:
        """(P,) m, depth inside the deepest obstacle, 0 outside all (``ObstacleSet.penetration``)."""
        return np.maximum(-self.dist, 0.0)

    def take(self, index) -> ObstacleDistances:
        """The same queries for the points ``index`` only (an index or boolean array into the P points)."""
        index = np.asarray(index)
        out = object.__new__(ObstacleDistances)
        out._set = self._set
        out._points = self._points[index]
        out._points.flags.writeable = False
        # The clearance of the whole set of points bounds that of the subset.
        out._clearance = self._clearance
        out._bound_ = None if self._bound_ is None else self._bound_[:, index]
        out._stacked_local = None if self._stacked_local is None else self._stacked_local[:, index]
        out._reach_ = None if self._reach_ is None else self._reach_[index]
        out._exact = [None] * len(self._exact)  # views, rebuilt from _flat_exact on use
        out._inside, out._inside_normal = None, None
        if self._inside is not None:
            out._inside, out._inside_normal = self._inside[index], self._inside_normal[index]
        out._nearest = None if self._nearest is None else tuple(a[index] for a in self._nearest)
        out._flat_exact = None if self._flat_exact is None else tuple(a[:, index] for a in self._flat_exact)
        return out

    # Segment entry from the points.

    def project(self, dps: np.ndarray, inward_tol: float, lift: float, passes: int) -> None:
        """A model's obstacle projection (Eq. 9, ``controllers.models.project_onto_obstacles``) of the
        displacements ``dps`` (N P, 3) m (segment j from point ``j % P``; C-contiguous float64,
        finite), in place, by the compiled loop
        :func:`~dirigid_suite.geometry._kernels.project_from_points` on this state's distances."""
        if self.clear(dps):
            return
        # The bounds first, as the NumPy queries build them (touched, then the groups): a group of one
        # obstacle then takes its frame from the stacked one, the same numbers as theirs.
        reach, bound = self._reach, self._bound
        flat = self._set._flat
        dist, world, local = self._every_group()
        project_from_points(self._points, dps, reach, bound, dist, world, local,
                            flat.kinds, flat.sizes, flat.rot_t, flat.origin, flat.group_of,
                            len(self._set._groups), self._set.inflate, _BOUND_MARGIN, _AWAY_MARGIN,
                            inward_tol, lift, passes)

    def _every_group(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Exact distances of the points to every obstacle, in the set's order: dist (K, P), world
        normal (K, P, 3), local coordinates (K, P, 3); computed once, by the compiled loop
        :func:`~dirigid_suite.geometry._kernels.exact_distances`, with the nearest obstacle of each
        point and the first one it is inside."""
        if self._flat_exact is None:
            count, num_p = len(self._set), len(self._points)
            local = np.empty((count, num_p, 3))
            for index, group in self._set._groups:
                # A group of one obstacle has its frame among the stacked ones (when the bounds were
                # needed first), bit for bit.
                if len(index) == 1 and self._stacked_local is not None:
                    part = self._stacked_local[3 * index[0] : 3 * index[0] + 3]
                else:
                    part = group._local(self._points)
                local[index] = part.reshape(3, len(index), num_p).transpose(1, 2, 0)
            flat = self._set._flat
            dist, world, value, normal, nearest, inside, inside_normal = exact_distances(
                local, flat.kinds, flat.sizes, flat.rot_t, self._set.inflate, num_p == 1)
            self._flat_exact = dist, world, local
            if self._nearest is None:
                self._nearest = value, normal, nearest
            self._inside, self._inside_normal = inside, inside_normal
        return self._flat_exact

    def segment_entry(self, dps) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Earliest entry of the segments ``p_i -> p_i + dps[..., i, :]``; see :func:`segment_entry`.

        Args:
            dps: (P, 3) or (N, P, 3) m, displacements of the points.

        Returns:
            lam (...,), normal (..., 3), index (...,) int with ``... = dps.shape[:-1]``: as
            ``ObstacleSet.segment_entry(points, points + dps)``.
        """
        v = np.asarray(dps, dtype=float)
        if v.ndim not in (2, 3) or v.shape[-2:] != self._points.shape:
            raise ValueError(f"dps must have shape (P, 3) or (N, P, 3) with P = {len(self._points)}, got {v.shape}")
        if not np.isfinite(v).all():
            raise ValueError("dps must be finite (no NaN or inf)")
        flat = v.reshape(-1, 3)
        lam, normal, index = np.full(len(flat), np.inf), np.zeros_like(flat), np.full(len(flat), -1)
        if not self.clear(flat):
            vlen = np.sqrt(np.einsum("ij,ij->i", flat, flat))
            seg = self.touched(vlen)
            if seg.size:
                lam[seg], normal[seg], index[seg] = self.entries(seg, flat[seg], vlen[seg])
        return lam.reshape(v.shape[:-1]), normal.reshape(v.shape), index.reshape(v.shape[:-1])

    def clear(self, dps: np.ndarray) -> bool:
        """Whether no segment ``p_i -> p_i + v`` for the displacements ``dps`` (..., 3) m enters anything
        (or starts inside): a quick test on the bounding boxes of the points and of the obstacles.
        False says nothing: ask :meth:`touched`.
        """
        # |v| <= sqrt(3) max_k |v_k|; the factor rounds sqrt(3) up.
        if dps.size == 0:
            return True
        if dps.dtype != np.float64 or not dps.flags.c_contiguous:
            dps = np.ascontiguousarray(dps, dtype=np.float64)
        return 1.7320508075688775 * max_abs(dps) < self._clearance

    def touched(self, vlen: np.ndarray) -> np.ndarray:
        """Flat indices of the segments that may enter an obstacle or start inside one.

        ``vlen`` is (N P,) or (N, P): the lengths (m) of segments from point ``j % P``. Every other
        segment enters nothing (its lam is inf).
        """
        return np.flatnonzero(vlen.reshape(-1, len(self._points)) >= self._reach)

    def entries(self, seg: np.ndarray | None, v: np.ndarray, vlen: np.ndarray):
        """Earliest entry of the segments ``seg`` (M,) (flat indices as :meth:`touched` gives them),
        with displacements ``v`` (M, 3) m and lengths ``vlen`` (M,) m. ``seg=None`` means one segment
        from each point, in order (M = P), which saves the gathers when most points are touched.

        Returns (lam (M,), world normal (M, 3), obstacle index (M,)) as :meth:`segment_entry`.
        """
        ip, candidates, _ = self._candidates(seg, v, vlen)
        if candidates:
            return self._pick_entries(ip, v, candidates)
        # Entered at lam = 0 where inside something, else never.
        if self._inside is None:  # no kind group near: nothing inside
            return np.full(len(v), np.inf), np.zeros((len(v), 3)), np.full(len(v), -1)
        inside = _rows(self._inside, ip)
        return np.where(inside >= 0, 0.0, np.inf), _rows(self._inside_normal, ip), inside

    def entering(self, seg: np.ndarray | None, v: np.ndarray, vlen: np.ndarray, inward_tol: float):
        """The segments of :meth:`entries` that enter an obstacle (lam < 1) moving into it
        (``n . v < -inward_tol |v|``), as Eq. 9 needs them.

        Returns (which (H,) indices into the M segments, lam (H,), normal (H, 3), n . v (H,)).
        """
        ip, candidates, dots = self._candidates(seg, v, vlen)
        limit = -inward_tol * vlen
        if candidates:
            lam, normal, _ = self._pick_entries(ip, v, candidates)
            ndot = np.einsum("ij,ij->i", normal, v)
            which = np.flatnonzero((lam < 1.0) & (ndot < limit))
            return which, lam[which], normal[which], ndot[which]
        # Only segments from inside an obstacle enter (at lam = 0), along its normal.
        if self._inside is None:
            return np.zeros(0, dtype=int), np.zeros(0), np.zeros((0, 3)), np.zeros(0)
        normal = _rows(self._inside_normal, ip)
        # One obstacle: the dot products of the candidate test are those with the inside normal.
        ndot = dots[0] if dots is not None else np.einsum("ij,ij->i", normal, v)
        which = np.flatnonzero((_rows(self._inside, ip) >= 0) & (ndot < limit))
        return which, np.zeros(len(which)), normal[which], ndot[which]

    def _candidates(self, seg, v, vlen):
        """Point of each segment (None: all, in order), the candidate pairs per kind group that may
        enter from outside, and (for a set of one obstacle) the dot products ``n0 . v`` (1, M)."""
        ip = None if seg is None else seg % len(self._points)
        # The bounds carry the margin already; the exact reach test gets it here (a prefilter: the
        # 1-Lipschitz test on the displacement as ObstacleSet.segment_entry sees it follows).
        reach = vlen + _BOUND_MARGIN
        candidates = []  # per kind group near the segments: (group, pairs that may enter from outside)
        groups, dots = self._set._groups, None
        for g, (index, _) in enumerate(groups):
            near = _at(self._bound if len(groups) == 1 else self._bound[index], ip) <= vlen  # (K, M)
            if near.any():
                exact = self._group(g)
                # Outside, within reach, and moving toward the surface (or so close to it that the
                # direction does not settle it).
                f0 = _at(exact.dist, ip)
                dots = np.einsum("kmj,mj->km", _at(exact.world, ip), v)
                cand = (f0 > 0.0) & (f0 <= reach) & ((dots < 0.0) | (f0 <= _AWAY_MARGIN))
                if cand.any():
                    candidates.append((g, cand))
        if len(self._set) != 1:
            dots = None
        return (np.arange(len(self._points)) if ip is None and candidates else ip), candidates, dots

    def _group(self, g: int) -> _GroupExact:
        """The exact distances of kind group ``g``: views of every group's, computed on first use."""
        if self._exact[g] is None:
            dist, world, local = self._every_group()
            index = self._set._groups[g][0]
            self._exact[g] = _GroupExact.of(local[index], dist[index], world[index])
        return self._exact[g]

    def _pick_entries(self, ip: np.ndarray, v: np.ndarray, candidates: list):
        """The general case of :meth:`entries`: every obstacle's entry, then the earliest."""
        num = len(ip)
        lam = np.full((len(self._set), num), np.inf)
        normal = np.zeros((len(self._set), num, 3))
        for g, exact in enumerate(self._exact):
            if exact is None:  # no point inside, and (not near) no segment entering
                continue
            index = self._set._groups[g][0]
            kk, jj = np.nonzero(exact.dist[:, ip] <= 0.0)
            lam[index[kk], jj] = 0.0
            normal[index[kk], jj] = exact.world[kk, ip[jj]]
        start = self._points[ip]
        w = (start + v) - start  # the displacement exactly as ObstacleSet.segment_entry sees it
        for g, cand in candidates:
            self._group_entries(g, cand, ip, w, lam, normal)
        if len(lam) == 1:  # one obstacle: nothing to pick (batches of contact scenes are large)
            return lam[0], normal[0], np.where(np.isfinite(lam[0]), 0, -1)
        which = lam.argmin(axis=0)
        cols = np.arange(num)
        lam, normal = lam[which, cols], normal[which, cols]
        return lam, normal, np.where(np.isfinite(lam), which, -1)

    def _group_entries(self, g, cand, ip, w, lam, normal) -> None:
        """Fill ``lam`` (K_all, M) and ``normal`` (K_all, M, 3) for the candidate pairs ``cand`` (K, M)
        of kind group ``g``: the exact reach test and entry in the obstacle frames.
        """
        index, group = self._set._groups[g]
        exact = self._exact[g]
        kk, jj = np.nonzero(cand)
        pts = ip[jj]
        f0, d = exact.dist[kk, pts], group.local_directions(w[jj], kk)
        # The 1-Lipschitz test exactly as KindGroup.segment_entry makes it.
        keep = np.flatnonzero(f0 * f0 <= np.einsum("ij,ij->j", d, d))
        if not keep.size:
            return
        kk, jj, pts, d = kk[keep], jj[keep], pts[keep], d[:, keep]
        t, n = group.entry_outside(exact.local[:, kk, pts], d, group.size_columns(kk))
        hit = np.flatnonzero(np.isfinite(t))
        if hit.size:
            kk, jj = kk[hit], jj[hit]
            lam[index[kk], jj] = t[hit]
            normal[index[kk], jj] = group.world_normals(n[:, hit], kk)
