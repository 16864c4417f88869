"""Shortest rest paths through the object's mesh between the grippers' grasps (static per scene).

Shared by the stretching cones (the next vertex from ``I_g`` toward ``I_k``) and the path-length rows
(the whole path from ``I_g`` to ``I_k``). Vertex indices follow the flex order of ``scene``.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import numpy as np
from scipy.sparse import csgraph, csr_matrix


class GraspPair(NamedTuple):
    """The closest grasped vertices of grippers ``g`` and ``k`` (``I_g``, ``I_k``, by rest geodesic)
    and the shortest-path predecessors toward ``I_k``: ``predecessor[i]`` is the next vertex from
    ``i`` on a shortest rest path to ``I_k`` (-9999 at ``I_k`` itself, as SciPy marks it)."""

    g: int
    k: int
    i_g: int
    i_k: int
    predecessor: np.ndarray  # (P,) int

    def next_toward(self, i: int) -> int:
        """The vertex after ``i`` on its shortest rest path to ``I_k`` (``I_k`` when ``i`` is ``I_k``)."""
        return int(self.predecessor[i]) if self.predecessor[i] >= 0 else self.i_k

    def path(self) -> np.ndarray:
        """(L,) vertex indices of the shortest rest path from ``I_g`` to ``I_k`` (both included)."""
        out = [self.i_g]
        while out[-1] != self.i_k:
            out.append(int(self.predecessor[out[-1]]))
        return np.array(out)


@functools.lru_cache(maxsize=64)
def grasp_pairs(scene) -> tuple[GraspPair, ...]:
    """One :class:`GraspPair` per ordered gripper pair ``(g, k)``, ``g != k``, in ``(g, k)`` order."""
    rho = scene.rest_geodesic
    graph = csr_matrix((scene.rest_edge_lengths, (scene.edges[:, 0], scene.edges[:, 1])),
                       shape=(scene.num_points, scene.num_points))
    out = []
    for g, held_g in enumerate(scene.grasped):
        for k, held_k in enumerate(scene.grasped):
            if k == g:
                continue
            sub = rho[np.ix_(held_g, held_k)]
            a, b = np.unravel_index(np.argmin(sub), sub.shape)
            i_g, i_k = int(held_g[a]), int(held_k[b])
            _, pred = csgraph.dijkstra(graph, directed=False, indices=i_k, return_predecessors=True)
            out.append(GraspPair(g, k, i_g, i_k, pred))
    return tuple(out)
