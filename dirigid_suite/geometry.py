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
from collections.abc import Sequence

import numpy as np

from dirigid_suite.geometry_group import KindGroup
from dirigid_suite.spec import OBSTACLE_KINDS, Obstacle

__all__ = ["ObstacleSet", "segment_entry", "signed_distance"]

# The work is split over sibling modules: geometry_primitives (signed distance and normal of each
# kind), geometry_segments (segment entry: closed forms and the Newton refinement) and geometry_group
# (obstacles of one kind stacked in their frames). This module checks inputs and combines the groups.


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
