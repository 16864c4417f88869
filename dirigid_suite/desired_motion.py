"""The obstacle-aware desired-motion field (the paper's Dijkstra field) and the task error.

A regular grid is laid over the task's bounds (26-connected, Euclidean edge weights); cells inside
the obstacles, inflated by the object's radius, are removed. One shortest-path solve per target
(``scipy.sparse.csgraph.dijkstra``) gives, for every free cell, its path distance to the target and
the next cell toward it. Fields are cached in memory and on disk (``cache_dir()``, cleared by
``clear_cache()``), keyed by a hash of everything they depend on.
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import os
import pathlib
import shutil

import numpy as np
from scipy import ndimage, sparse
from scipy.sparse import csgraph
from scipy.spatial import distance as spatial_distance

from dirigid_suite.geometry import Obstacle
from dirigid_suite.spec import Bounds, GoalSpec

_FIELD_VERSION = "1"
_MEMORY: dict[str, ShortestPathField] = {}


def cache_dir() -> pathlib.Path:
    """Where fields are cached on disk: ``$DIRIGID_CACHE_DIR`` or ``~/.cache/dirigid``."""
    return pathlib.Path(os.environ.get("DIRIGID_CACHE_DIR", pathlib.Path.home() / ".cache" / "dirigid"))


def clear_cache() -> None:
    """Forget every cached field, in memory and on disk."""
    _MEMORY.clear()
    shutil.rmtree(cache_dir() / "fields", ignore_errors=True)


@dataclasses.dataclass(frozen=True)
class ShortestPathField:
    """Shortest paths from every free grid cell to every target.

    Attributes:
        origin: (3,) world position of cell (0, 0, 0) [m]; ``resolution`` the cell size [m].
        shape: grid shape (nx, ny, nz).
        nodes: (N, 3) world positions of the free cells.
        cell_to_node: (nx*ny*nz,) index of the nearest free cell of every cell (free cells map to
            themselves), so that a point inside an inflated obstacle still finds the field.
        distance: (T, N) float32 path distance from each free cell to target t [m].
        next_node: (T, N) int32 next free cell on the path toward target t (-1 at the target's cell).
    """

    origin: np.ndarray
    resolution: float
    shape: tuple[int, int, int]
    nodes: np.ndarray
    cell_to_node: np.ndarray
    distance: np.ndarray
    next_node: np.ndarray

    def node_of(self, points: np.ndarray) -> np.ndarray:
        """(P,) free-cell index of each (P, 3) point (points outside the bounds are clamped)."""
        ijk = np.rint((points - self.origin) / self.resolution).astype(np.int64)
        ijk = np.clip(ijk, 0, np.asarray(self.shape) - 1)
        flat = np.ravel_multi_index(ijk.T, self.shape)
        return self.cell_to_node[flat]


def _blocked(centres: np.ndarray, obstacles: tuple[Obstacle, ...], inflate: float) -> np.ndarray:
    from dirigid_suite.geometry import ObstacleSet

    if not obstacles:
        return np.zeros(len(centres), dtype=bool)
    dist, _, _ = ObstacleSet(obstacles, inflate=inflate).signed_distance(centres)
    return dist < 0


def _grid_graph(shape: tuple[int, int, int], free: np.ndarray, res: float) -> sparse.csr_matrix:
    """26-connected graph over the free cells (indices into the free-cell list)."""
    n_cells = int(np.prod(shape))
    node_id = -np.ones(n_cells, dtype=np.int64)
    node_id[free] = np.arange(int(free.sum()))
    grid = np.arange(n_cells).reshape(shape)
    rows, cols, weights = [], [], []
    for off in itertools.product((-1, 0, 1), repeat=3):
        if off <= (0, 0, 0):  # each undirected edge once
            continue
        src = grid[tuple(slice(max(0, -o), s - max(0, o)) for o, s in zip(off, shape, strict=True))].ravel()
        dst = grid[tuple(slice(max(0, o), s - max(0, -o)) for o, s in zip(off, shape, strict=True))].ravel()
        ok = free[src] & free[dst]
        rows.append(node_id[src[ok]])
        cols.append(node_id[dst[ok]])
        weights.append(np.full(int(ok.sum()), res * np.linalg.norm(off)))
    r, c, w = np.concatenate(rows), np.concatenate(cols), np.concatenate(weights)
    n = int(free.sum())
    return sparse.csr_matrix((w, (r, c)), shape=(n, n))


def _key(bounds: Bounds, obstacles, inflate: float, targets: np.ndarray) -> str:
    h = hashlib.sha256()
    h.update(repr((_FIELD_VERSION, bounds, obstacles, round(inflate, 12))).encode())
    h.update(np.ascontiguousarray(targets, dtype=np.float64).tobytes())
    return h.hexdigest()[:24]


def _compute(bounds: Bounds, obstacles, inflate: float, targets: np.ndarray) -> ShortestPathField:
    res = float(bounds.resolution)
    low, high = np.asarray(bounds.low, float), np.asarray(bounds.high, float)
    shape = tuple(int(n) for n in np.floor((high - low) / res + 1e-9).astype(int) + 1)
    axes = [low[k] + res * np.arange(shape[k]) for k in range(3)]
    centres = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    free = ~_blocked(centres, tuple(obstacles), inflate)
    if not free.any():
        raise ValueError("the desired-motion grid has no free cell: check the bounds and obstacles")
    # Nearest free cell of every cell (a point sunk into an obstacle still gets a direction).
    _, nearest = ndimage.distance_transform_edt(~free.reshape(shape), return_indices=True)
    node_id = -np.ones(free.size, dtype=np.int64)
    node_id[free] = np.arange(int(free.sum()))
    cell_to_node = node_id[np.ravel_multi_index(nearest.reshape(3, -1), shape)]
    nodes = centres[free]
    graph = _grid_graph(shape, free, res)
    field = ShortestPathField(low, res, shape, nodes, cell_to_node, np.empty(0), np.empty(0))
    sources = field.node_of(targets)
    dist, pred = csgraph.dijkstra(graph, directed=False, indices=sources, return_predecessors=True)
    # The path target -> cell, read backwards, gives the next cell toward the target.
    pred = np.where(pred < 0, -1, pred).astype(np.int32)
    # Cells cut off from a target (a pocket sealed by obstacles) get a large finite distance, so
    # that weights and argmins stay finite; they are never chosen while a reachable cell exists.
    dist[~np.isfinite(dist)] = 1e3
    return dataclasses.replace(field, distance=dist.astype(np.float32), next_node=pred)


def shortest_path_field(bounds: Bounds, obstacles, inflate: float, targets: np.ndarray) -> ShortestPathField:
    """The field for ``targets`` ((T, 3)), from memory, the disk cache, or computed and cached."""
    key = _key(bounds, tuple(obstacles), inflate, targets)
    if key in _MEMORY:
        return _MEMORY[key]
    path = cache_dir() / "fields" / f"{key}.npz"
    field = None
    if path.is_file():
        try:
            with np.load(path) as z:
                field = ShortestPathField(
                    z["origin"], float(z["resolution"]), tuple(int(s) for s in z["shape"]), z["nodes"],
                    z["cell_to_node"], z["distance"], z["next_node"],
                )
        except (OSError, KeyError, ValueError):
            field = None  # a damaged cache file is recomputed, never trusted
    if field is None:
        field = _compute(bounds, obstacles, inflate, targets)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(f".{os.getpid()}.tmp.npz")
        np.savez(
            tmp, origin=field.origin, resolution=field.resolution, shape=np.asarray(field.shape),
            nodes=field.nodes, cell_to_node=field.cell_to_node, distance=field.distance,
            next_node=field.next_node,
        )
        os.replace(tmp, path)  # atomic: parallel workers never read half a file
    _MEMORY[key] = field
    return field


@dataclasses.dataclass(frozen=True)
class DesiredMotion:
    """Per-step output of :class:`DesiredMotionGoal`.

    delta: (P, 3) desired displacement of each point [m]; weight: (P,) its weight [m];
    task_error: sum over unsatisfied targets of their distance to the object [m];
    covered: (T,) bool; correspondence: (T,) object point index serving each target.
    """

    delta: np.ndarray
    weight: np.ndarray
    task_error: float
    covered: np.ndarray
    correspondence: np.ndarray


class DesiredMotionGoal:
    """Turns the object's current points into a desired motion and a task error, for one goal."""

    def __init__(self, goal: GoalSpec, bounds: Bounds, obstacles, inflate: float):
        self.goal = goal
        self.field = None
        if goal.kind != "none":
            self.field = shortest_path_field(bounds, obstacles, inflate, goal.targets)
        self._near = np.sqrt(2.0) * bounds.resolution

    def __call__(self, points: np.ndarray) -> DesiredMotion:
        """Desired motion for the (P, 3) current points."""
        p = len(points)
        if self.field is None:
            return DesiredMotion(np.zeros((p, 3)), np.zeros(p), 0.0, np.zeros(0, bool), np.zeros(0, int))
        targets = self.goal.targets
        t_idx = np.arange(len(targets))
        nodes = self.field.node_of(points)
        path_dist = self.field.distance[:, nodes]  # (T, P)
        euclid = spatial_distance.cdist(targets, points)  # (T, P)
        if self.goal.kind == "match":
            corr = np.asarray(self.goal.correspondence)
            gap = euclid[t_idx, corr]
        else:
            corr = np.argmin(path_dist, axis=1)
            gap = euclid.min(axis=1)
        covered = gap <= self.goal.cover_distance
        active = np.flatnonzero(~covered)
        delta = np.zeros((p, 3))
        weight = np.zeros(p)
        if active.size:
            i = corr[active]
            nxt = self.field.next_node[active, nodes[i]]
            dist_i = np.maximum(path_dist[active, i].astype(float), euclid[active, i])
            close = (euclid[active, i] <= self._near) | (nxt < 0)
            step_to = np.where(close[:, None], targets[active], self.field.nodes[np.maximum(nxt, 0)])
            np.add.at(delta, i, step_to - points[i])
            np.maximum.at(weight, i, dist_i)
        return DesiredMotion(delta, weight, float(gap[~covered].sum()), covered, corr)
