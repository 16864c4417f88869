"""Object metrics shared by the tasks, the models and the controllers.

One implementation of the stretching ratio (the paper's Eq. 11) and of edge strain, so that what a
controller constrains is exactly what the task reports.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import distance


def rest_geodesic(rest_points: np.ndarray, kind: str) -> np.ndarray:
    """(P, P) geodesic distance in the unstretched rest shape [m].

    Args:
        rest_points: (P, 3) rest vertex positions, in flex vertex order.
        kind: ``"rope"`` (arc length along the vertex chain) or ``"cloth"`` (a flat sheet: the
            Euclidean distance between rest positions is the exact geodesic).
    """
    rest_points = np.asarray(rest_points, dtype=float)
    if kind == "rope":
        seg = np.linalg.norm(np.diff(rest_points, axis=0), axis=1)
        s = np.concatenate([[0.0], np.cumsum(seg)])
        return np.abs(s[:, None] - s[None, :])
    if kind == "cloth":
        diff = rest_points[:, None, :] - rest_points[None, :, :]
        return np.linalg.norm(diff, axis=-1)
    raise ValueError(f"unknown object kind {kind!r}; expected 'rope' or 'cloth'")


def stretch_ratio(points: np.ndarray, rest_geodesic: np.ndarray) -> float:
    """gamma = max over i != j of |p_i - p_j| / rho_ij (Eq. 11); 1 at rest, > 1 when stretched.

    Args:
        points: (P, 3) current positions [m].
        rest_geodesic: (P, P) rest geodesic distances [m].
    """
    return StretchRatio(rest_geodesic)(points)


class StretchRatio:
    """gamma of many configurations of one object: the rest metric is condensed once.

    Args:
        rest_geodesic: (P, P) symmetric rest geodesic distances [m], positive off the diagonal.
    """

    def __init__(self, rest_geodesic: np.ndarray):
        rho = distance.squareform(np.asarray(rest_geodesic, dtype=float), checks=False)
        if np.any(rho <= 0):
            raise ValueError("rest geodesic distances between distinct points must be positive")
        self._inv_rho = 1.0 / rho

    def __call__(self, points: np.ndarray) -> float:
        """gamma of the (P, 3) points."""
        return float(np.max(distance.pdist(points) * self._inv_rho))


def edge_strain(points: np.ndarray, edges: np.ndarray, rest_lengths: np.ndarray) -> np.ndarray:
    """(E,) current length / rest length of every edge ((E, 2) vertex index pairs)."""
    lengths = np.linalg.norm(points[edges[:, 1]] - points[edges[:, 0]], axis=1)
    return lengths / rest_lengths


def grid_neighbour_edges(kind: str, count: tuple[int, ...]) -> np.ndarray:
    """(E, 2) structural edges: rope neighbours, or cloth grid 4-neighbours (index ``ix * ny + iy``)."""
    if kind == "rope":
        n = count[0]
        return np.stack([np.arange(n - 1), np.arange(1, n)], axis=1)
    nx, ny = count
    idx = np.arange(nx * ny).reshape(nx, ny)
    along_y = np.stack([idx[:, :-1].ravel(), idx[:, 1:].ravel()], axis=1)
    along_x = np.stack([idx[:-1, :].ravel(), idx[1:, :].ravel()], axis=1)
    return np.concatenate([along_x, along_y])


def control_error(before: dict, after: dict) -> float:
    """Mean over weighted points of |actual - desired displacement| [m] (0 when nothing is asked)."""
    w = before["desired_weight"]
    mask = w > 0
    if not mask.any():
        return 0.0
    actual = after["points"] - before["points"]
    return float(np.linalg.norm(actual[mask] - before["desired_delta"][mask], axis=1).mean())
