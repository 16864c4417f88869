"""Obstacles of one kind, stacked, and queried together in their own frames.

Helper of :mod:`dirigid_suite.geometry`: maps world points and segments into the stacked obstacle
frames, applies the inflation, and runs the per-kind distance and entry routines over every
(obstacle, point) pair in one pass.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence

import numpy as np

from dirigid_suite.geometry._kernels import KIND_CODES, local_distance_columns, stacked_lower_bound
from dirigid_suite.geometry._obstacle import Obstacle
from dirigid_suite.geometry._segments import BOUND, GUESS, columns, newton_entry

__all__ = ["KindGroup", "StackedBounds", "world_box"]


class KindGroup:
    """K obstacles of one kind with their frames, queried together.

    Column ``k * N + i`` of the internal (3, K N) arrays is point ``i`` in the frame of obstacle ``k``.
    """

    def __init__(self, kind: str, obstacles: Sequence[Obstacle], inflate: float):
        self.kind = kind
        self.inflate = inflate
        self.bound = BOUND[kind]
        self.guess = GUESS.get(kind) if inflate > 0.0 else None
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
        """Local points (3, M), sizes (S, M) or (S, 1) -> (signed distance (M,) to the inflated shape,
        unit outward normal (3, M)): the kind's formula, compiled
        (:func:`~dirigid_suite.geometry._kernels.local_distance_columns`)."""
        return local_distance_columns(KIND_CODES[self.kind], np.ascontiguousarray(p), np.ascontiguousarray(size),
                                      self.inflate)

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
            lam[reach], normal[:, reach] = self.entry_outside(o[:, reach], d[:, reach], columns(size, reach))
        return lam.reshape(self.count, n), self._world(normal, n)

    def entry_outside(self, o: np.ndarray, d: np.ndarray, size: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Entry of local segments ``o -> o + d`` (3, M) that start outside, with sizes (S, M) or (S, 1).

        Returns (lam (M,), inf where not entered; local outward normal (3, M), zero there).
        """
        lam = np.full(o.shape[1], np.inf)
        normal = np.zeros_like(o)
        with np.errstate(divide="ignore", invalid="ignore"):
            t0 = self.bound(o, d, size, self.inflate)
            hit = np.flatnonzero(t0 <= 1.0)
            if hit.size:
                o, d, size, t0 = o[:, hit], d[:, hit], columns(size, hit), t0[hit]
                guess = self.guess(o, d, size, self.inflate, t0) if self.guess else None
                lam[hit], normal[:, hit] = newton_entry(self.local_distance, o, d, size, t0, guess)
        return lam, normal

    def size_columns(self, which: np.ndarray) -> np.ndarray:
        """(S, M) sizes of the obstacles ``which`` (M,) (indices into the group), or the shared (S, 1)."""
        return self.size if self.size.shape[1] == 1 else self.size[:, which]

    def world_normals(self, normal: np.ndarray, which: np.ndarray) -> np.ndarray:
        """Local directions (3, M) in the frames of obstacles ``which`` (M,) -> (M, 3) world directions."""
        return np.matmul(normal.T[:, None, :], self.rot_t[which])[:, 0]

    def local_directions(self, v: np.ndarray, which: np.ndarray) -> np.ndarray:
        """World directions (M, 3) -> (3, M) in the frames of obstacles ``which`` (M,)."""
        return np.matmul(self.rot_t[which], v[:, :, None])[:, :, 0].T


# Lower bound of each kind's uninflated signed distance from local coordinates p:
# max_k (|p_k| - e_k) <= dist, with e_k the half extent of the shape's bounding box (its support in
# direction +-x_k), since the shape lies inside that box. A halfspace (z <= 0) uses z itself, which is
# its exact distance: no absolute value there, and x, y unbounded.


def _extent(kind: str, size: np.ndarray) -> tuple[tuple[float, float, float], tuple[bool, bool, bool]]:
    """Half extents of the bounding box of one uninflated obstacle and which coordinates take ``|p|``."""
    if kind == "halfspace":
        return (np.inf, np.inf, 0.0), (True, True, False)
    if kind == "box":
        return tuple(size[:3]), (True, True, True)
    if kind == "sphere":
        return (size[0],) * 3, (True, True, True)
    radius, half = size[0], size[1]
    return (radius, radius, half + radius if kind == "capsule" else half), (True, True, True)


class StackedBounds:
    """Every obstacle of a set in one stack, for a cheap lower bound of the signed distance.

    One (3K, 3) matrix maps points into all K frames at once; ``lower_bound`` (one compiled loop,
    whatever the kinds) is what a query needs to dismiss the many (point, obstacle) pairs that are
    far apart before running the exact per-kind code on the rest.
    Round obstacles (cylinder, capsule, sphere) also get the distance from their axis, which the box
    bound underestimates by up to 40 % of the radius off the diagonals.
    """

    def __init__(self, obstacles: Sequence[Obstacle], inflate: float, margin: float = 0.0):
        self.count = len(obstacles)
        rot_t = np.stack([o.rotation().T for o in obstacles]) if obstacles else np.zeros((0, 3, 3))
        self.rot_rows = rot_t.reshape(-1, 3)  # (3K, 3)
        pos = np.array([o.pos for o in obstacles], dtype=float).reshape(-1, 3)
        self.origin = (rot_t @ pos[:, :, None]).reshape(-1, 1)  # (3K, 1)
        ext, mask = [], []
        for o in obstacles:
            e, m = _extent(o.kind, np.asarray(o.size, dtype=float).ravel())
            ext.append(e)
            mask.append(m)
        # Inflation grows each bounding box by the same amount: fold it into the extents, and the
        # margin the bounds are to be lowered by too.
        self.ext = (np.array(ext, dtype=float).reshape(-1, 3) + (inflate + margin)).reshape(-1, 1)
        self.use_abs = np.array(mask, dtype=bool).reshape(-1, 1)
        self.all_abs = bool(self.use_abs.all())
        self.round = np.array([k for k, o in enumerate(obstacles) if o.kind in ("cylinder", "capsule", "sphere")])
        self.radius = np.array([obstacles[k].size[0] + inflate + margin for k in self.round], dtype=float)[:, None]

    def lower_bound(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(N, 3) world points -> (K, N) lower bounds (m) of the signed distance to each inflated obstacle,
        less the ``margin`` given at construction (m); and the points in the obstacle frames (3K, N).

        Exact up to rounding (about 1e-15 m for coordinates of order 1 m) where it is not loose. The
        frames of obstacle k (rows 3k..3k+2) are computed exactly as a :class:`KindGroup` of that one
        obstacle computes them. A compiled loop
        (:func:`~dirigid_suite.geometry._kernels.stacked_lower_bound`).
        """
        if not self.count:
            return np.zeros((0, len(points))), np.zeros((0, len(points)))
        is_round, radius = self._round_columns
        local, bound = stacked_lower_bound(np.ascontiguousarray(points), self.rot_rows, self.origin[:, 0],
                                           self.ext[:, 0], self.use_abs[:, 0], is_round, radius)
        return bound, local

    @functools.cached_property
    def _round_columns(self) -> tuple[np.ndarray, np.ndarray]:
        """Per obstacle (K,): whether it is round, and its axis radius (inflated, less the margin)."""
        is_round = np.zeros(self.count, np.bool_)
        radius = np.zeros(self.count)
        if self.round.size:
            is_round[self.round] = True
            radius[self.round] = self.radius[:, 0]
        return is_round, radius


def world_box(obstacle: Obstacle, inflate: float) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """(lo, hi) corners (m) of a world axis-aligned box containing the obstacle grown by ``inflate``.

    The bounding box of the shape in its own frame, turned: half extents ``|R| e``. A halfspace is
    bounded only along a world axis its normal is parallel to (otherwise the box is all of space).
    """
    rot = obstacle.rotation()
    centre = np.asarray(obstacle.pos, dtype=float)
    if obstacle.kind == "halfspace":
        lo, hi = [-np.inf] * 3, [np.inf] * 3
        normal = rot[:, 2]
        axis = int(np.argmax(np.abs(normal)))
        if np.count_nonzero(normal) == 1:  # z <= 0 in the frame: x_axis <= c + r or >= c - r
            if normal[axis] > 0.0:
                hi[axis] = centre[axis] + inflate
            else:
                lo[axis] = centre[axis] - inflate
        return tuple(lo), tuple(hi)
    ext, _ = _extent(obstacle.kind, np.asarray(obstacle.size, dtype=float).ravel())
    half = np.abs(rot) @ np.array(ext) + inflate
    return tuple((centre - half).tolist()), tuple((centre + half).tolist())
