"""Obstacles of one kind, stacked, and queried together in their own frames.

Helper of :mod:`dirigid_suite.geometry`: maps world points and segments into the stacked obstacle
frames, applies the inflation, and runs the per-kind distance and entry routines over every
(obstacle, point) pair in one pass.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from dirigid_suite.geometry_primitives import LOCAL_DISTANCE
from dirigid_suite.geometry_segments import BOUND, GUESS, columns, newton_entry
from dirigid_suite.spec import Obstacle

__all__ = ["KindGroup"]


class KindGroup:
    """K obstacles of one kind with their frames, queried together.

    Column ``k * N + i`` of the internal (3, K N) arrays is point ``i`` in the frame of obstacle ``k``.
    """

    def __init__(self, kind: str, obstacles: Sequence[Obstacle], inflate: float):
        self.kind = kind
        self.inflate = inflate
        self.distance = LOCAL_DISTANCE[kind]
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
            o, d, size = o[:, reach], d[:, reach], columns(size, reach)
            with np.errstate(divide="ignore", invalid="ignore"):
                t0 = self.bound(o, d, size, self.inflate)
                hit = np.flatnonzero(t0 <= 1.0)
                if hit.size:
                    rows = reach[hit]
                    o, d, size, t0 = o[:, hit], d[:, hit], columns(size, hit), t0[hit]
                    guess = self.guess(o, d, size, self.inflate, t0) if self.guess else None
                    lam[rows], normal[:, rows] = newton_entry(self.local_distance, o, d, size, t0, guess)
        return lam.reshape(self.count, n), self._world(normal, n)
