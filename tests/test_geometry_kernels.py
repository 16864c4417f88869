"""The compiled obstacle geometry (dirigid_suite/geometry/_kernels.py) gives the numbers of the NumPy
formulas it replaces (tests/geometry_reference.py): the signed distances bit for bit (element-wise
arithmetic only), the whole obstacle projection to 1e-12 m (its frame changes are BLAS matmuls in
the NumPy path, whose fused multiply-adds depend on the platform)."""

from __future__ import annotations

import geometry_reference as ref
import numpy as np
import pytest

from controllers.models import directional_rigidity as dr
from dirigid_suite.geometry import Obstacle, ObstacleSet
from dirigid_suite.geometry import _kernels as kernels

SIZES = {"halfspace": (), "sphere": (0.1,), "capsule": (0.05, 0.2), "cylinder": (0.05, 0.2), "box": (0.1, 0.2, 0.05)}


def _local_points(rng, size, m):
    """(3, m) local points: random, and on faces, rims, edges, the axis and the centre (ties, zeros)."""
    p = rng.normal(scale=0.15, size=(3, m))
    extent = np.array(list(size) + [0.0] * (3 - len(size)))
    special = rng.random(m) < 0.5
    p[:, special] = extent[:, None] * rng.choice([0.0, 1.0, -1.0, 1.0000001], size=(3, int(special.sum())))
    return p


@pytest.mark.parametrize("kind", sorted(SIZES))
def test_compiled_signed_distance_is_the_numpy_formula_bit_for_bit(kind):
    rng = np.random.default_rng(0)
    for trial in range(100):
        m = int(rng.integers(1, 80))
        size = np.array(SIZES[kind], float).reshape(-1, 1)
        if trial % 2 and len(SIZES[kind]):  # one size per column
            size = np.abs(rng.normal(scale=0.1, size=(len(SIZES[kind]), m))) + 0.01
        p = _local_points(rng, SIZES[kind], m)
        want = ref.LOCAL_DISTANCE[kind](p, size)
        got = kernels.local_distance_columns(kernels.KIND_CODES[kind], p, size, 0.0)
        for a, b in zip(got, want, strict=True):
            assert a.shape == b.shape and np.array_equal(a, b)


def _random_set(rng) -> ObstacleSet:
    obstacles = []
    for k in range(int(rng.integers(1, 5))):
        kind = str(rng.choice(sorted(SIZES)))
        quat = rng.normal(size=4)
        size = tuple(float(x) for x in rng.uniform(0.03, 0.2, size=len(SIZES[kind])))
        obstacles.append(Obstacle(f"o{k}", kind, tuple(rng.normal(scale=0.15, size=3)), size,
                                  quat=tuple(quat / np.linalg.norm(quat))))
    return ObstacleSet(obstacles, inflate=float(rng.choice([0.0, 0.005, 0.02])))


def test_compiled_projection_matches_the_numpy_queries():
    """Sets of every kind, turned and inflated; points on, just off and inside surfaces; batches of
    commands, some points still: the projection of every displacement agrees to 1e-12 m."""
    rng = np.random.default_rng(1)
    moved = 0
    for _ in range(300):
        obstacles = _random_set(rng)
        num_p = int(rng.integers(1, 50))
        points = rng.normal(scale=0.2, size=(num_p, 3))
        dist, normal, _ = obstacles.signed_distance(points)
        snap = rng.random(num_p) < 0.5
        offset = rng.choice([0.0, 1e-12, -1e-4, 1e-3], size=int(snap.sum()))
        points[snap] -= (dist[snap] + offset)[:, None] * normal[snap]
        dps = rng.normal(scale=float(rng.choice([0.005, 0.05, 0.2])), size=(int(rng.integers(1, 5)), num_p, 3))
        dps[:, rng.random(num_p) < 0.2] = 0.0
        for v in (dps, dps[0]):
            want = ref.project_numpy(obstacles.distances(points), v.copy())
            got = dr.project_onto_obstacles(points, v, obstacles)
            assert got.shape == v.shape
            assert np.abs(got - want).max() <= 1e-12
            moved += bool(np.abs(got - v).max() > 0)
    assert moved > 200  # most cases project something: the test exercises the slides


def test_compiled_lower_bound_matches_the_numpy_one():
    """The stacked frames and distance bounds of every obstacle (the dismissal test of the segment
    queries), one point or many: the same numbers to 1e-15 m, and a bound of the exact distance."""
    rng = np.random.default_rng(2)
    for _ in range(200):
        obstacles = _random_set(rng)
        points = rng.normal(scale=0.3, size=(int(rng.choice([1, 2, 7, 60])), 3))
        bound, local = obstacles._bounds.lower_bound(points)
        want_bound, want_local = ref.stacked_lower_bound_numpy(obstacles._bounds, points)
        assert np.abs(local - want_local).max() <= 1e-15 and np.abs(bound - want_bound).max() <= 1e-15
        exact = np.stack([ObstacleSet([o], obstacles.inflate).signed_distance(points)[0] for o in obstacles.obstacles])
        assert np.all(bound <= exact)


def test_compiled_box_clearance_is_the_python_one_bit_for_bit():
    rng = np.random.default_rng(3)
    for _ in range(200):
        obstacles = _random_set(rng)
        points = rng.normal(scale=float(rng.choice([0.05, 0.5])), size=(int(rng.choice([1, 5, 60])), 3))
        points += rng.normal(scale=0.5, size=3)
        got = kernels.box_clearance(points, obstacles._box_array)
        assert got == ref.box_clearance_numpy(points, obstacles._boxes)
    assert kernels.box_clearance(np.zeros((0, 3)), obstacles._box_array) == np.inf
