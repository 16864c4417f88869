"""Tests of the analytic obstacle geometry: signed distances, normals, segment entries, sets."""

from __future__ import annotations

import numpy as np
import pytest

from dirigid_suite.geometry import Obstacle, ObstacleDistances, ObstacleSet, segment_entry, signed_distance
from dirigid_suite.geometry._groups import world_box

KINDS = ("halfspace", "box", "cylinder", "capsule", "sphere")
INFLATIONS = (0.0, 0.03)
S2 = np.sqrt(0.5)


def quat(axis, angle: float) -> tuple[float, float, float, float]:
    """wxyz quaternion of a rotation by ``angle`` (rad) about ``axis``."""
    axis = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    return (np.cos(angle / 2), *(np.sin(angle / 2) * axis))


# One rotated, displaced obstacle of each kind, for the randomised tests.
ROTATED = {
    "halfspace": Obstacle("floor", "halfspace", (0.1, -0.2, 0.3), (), quat((1, 1, 0), 0.4)),
    "box": Obstacle("box", "box", (0.2, -0.1, 0.4), (0.3, 0.2, 0.1), quat((1, 2, 3), 0.7)),
    "cylinder": Obstacle("cylinder", "cylinder", (-0.1, 0.2, 0.3), (0.15, 0.25), quat((0, 1, 1), 1.1)),
    "capsule": Obstacle("capsule", "capsule", (0.0, 0.1, -0.2), (0.08, 0.2), quat((1, 0, 1), -0.6)),
    "sphere": Obstacle("sphere", "sphere", (0.3, 0.3, 0.3), (0.2,), quat((0, 0, 1), 0.3)),
}


def local(obstacle: Obstacle, points: np.ndarray) -> np.ndarray:
    """World points (N, 3) in the obstacle frame."""
    return (points - np.asarray(obstacle.pos)) @ obstacle.rotation()


def random_points(obstacle: Obstacle, n: int, rng: np.random.Generator, spread: float = 0.5) -> np.ndarray:
    return np.asarray(obstacle.pos) + rng.uniform(-spread, spread, (n, 3))


def random_segments(obstacle: Obstacle, n: int, rng: np.random.Generator):
    """Segments across the obstacle's neighbourhood: many enter it, many miss, some start inside."""
    return random_points(obstacle, n, rng), random_points(obstacle, n, rng, spread=0.25)


# ----------------------------------------------------------------------------------------------------
# Signed distance: known values.

BOX = Obstacle("b", "box", (0.0, 0.0, 0.0), (0.3, 0.2, 0.1))
CYL = Obstacle("c", "cylinder", (0.0, 0.0, 1.0), (0.2, 0.3))
CAPSULE = Obstacle("k", "capsule", (0.0, 0.0, 0.0), (0.1, 0.3))
SPHERE = Obstacle("s", "sphere", (1.0, 1.0, 1.0), (0.25,))
FLOOR = Obstacle("f", "halfspace", (0.0, 0.0, 0.5))
Z_TO_X = quat((0, 1, 0), np.pi / 2)  # local z axis along world +x

KNOWN = [
    # (obstacle, point, inflate, distance, normal)
    (FLOOR, (1.0, 2.0, 1.5), 0.0, 1.0, (0, 0, 1)),
    (FLOOR, (1.0, 2.0, 1.5), 0.1, 0.9, (0, 0, 1)),
    (FLOOR, (0.0, 0.0, 0.2), 0.0, -0.3, (0, 0, 1)),
    (Obstacle("w", "halfspace", (0.5, 0.0, 0.0), (), Z_TO_X), (2.0, 3.0, -1.0), 0.0, 1.5, (1, 0, 0)),
    (BOX, (1.0, 0.0, 0.0), 0.0, 0.7, (1, 0, 0)),
    (BOX, (0.0, -0.5, 0.0), 0.0, 0.3, (0, -1, 0)),
    (BOX, (0.4, 0.3, 0.2), 0.0, np.sqrt(0.03), np.ones(3) / np.sqrt(3)),  # corner
    (BOX, (0.4, -0.3, 0.05), 0.0, np.sqrt(0.02), (S2, -S2, 0)),  # edge
    (BOX, (0.4, 0.3, 0.2), 0.05, np.sqrt(0.03) - 0.05, np.ones(3) / np.sqrt(3)),
    (BOX, (0.0, 0.0, 0.0), 0.0, -0.1, (0, 0, 1)),  # inside: the nearest face
    (BOX, (0.25, 0.0, -0.02), 0.0, -0.05, (1, 0, 0)),
    (BOX, (0.0, 0.0, -0.08), 0.05, -0.07, (0, 0, -1)),
    (BOX, (0.3, 0.1, 0.0), 0.0, 0.0, (1, 0, 0)),  # on a face
    # Turned by 90 degrees about z: the local y extent (0.2) lies along world x.
    (
        Obstacle("r", "box", (0, 0, 0), (0.3, 0.2, 0.1), quat((0, 0, 1), np.pi / 2)),
        (1, 0, 0),
        0.0,
        0.8,
        (1, 0, 0),
    ),
    (CYL, (0.5, 0.0, 1.0), 0.0, 0.3, (1, 0, 0)),
    (CYL, (0.0, -0.3, 1.1), 0.0, 0.1, (0, -1, 0)),
    (CYL, (0.0, 0.0, 1.5), 0.0, 0.2, (0, 0, 1)),
    (CYL, (0.1, 0.0, 0.5), 0.0, 0.2, (0, 0, -1)),
    (CYL, (0.5, 0.0, 1.7), 0.0, 0.5, (0.6, 0, 0.8)),  # beside the rim
    (CYL, (0.5, 0.0, 1.7), 0.1, 0.4, (0.6, 0, 0.8)),
    (CYL, (0.0, 0.15, 1.0), 0.0, -0.05, (0, 1, 0)),
    (CYL, (0.0, 0.0, 1.25), 0.02, -0.07, (0, 0, 1)),
    (Obstacle("h", "cylinder", (0, 0, 0), (0.2, 0.3), Z_TO_X), (0.6, 0.0, 0.1), 0.0, 0.3, (1, 0, 0)),
    (CAPSULE, (0.0, 0.0, 0.6), 0.0, 0.2, (0, 0, 1)),
    (CAPSULE, (0.5, 0.0, 0.2), 0.0, 0.4, (1, 0, 0)),
    (CAPSULE, (0.3, 0.0, 0.7), 0.05, 0.5 - 0.15, (0.6, 0, 0.8)),
    (CAPSULE, (0.0, 0.05, 0.0), 0.0, -0.05, (0, 1, 0)),
    (Obstacle("k2", "capsule", (0, 0, 0), (0.1, 0.3), Z_TO_X), (0.0, 0.0, 0.5), 0.0, 0.4, (0, 0, 1)),
    (SPHERE, (1.0, 1.0, 2.0), 0.0, 0.75, (0, 0, 1)),
    (SPHERE, (1.0, 1.0, 2.0), 0.05, 0.7, (0, 0, 1)),
    (SPHERE, (1.0, 0.9, 1.0), 0.0, -0.15, (0, -1, 0)),
]


@pytest.mark.parametrize(("obstacle", "point", "inflate", "dist", "normal"), KNOWN)
def test_signed_distance_known_values(obstacle, point, inflate, dist, normal):
    d, n = signed_distance(obstacle, np.array([point]), inflate)
    assert d.shape == (1,) and n.shape == (1, 3)
    np.testing.assert_allclose(d[0], dist, atol=1e-12)
    np.testing.assert_allclose(n[0], normal, atol=1e-12)


def test_single_point_gives_unbatched_results():
    d, n = signed_distance(BOX, [1.0, 0.0, 0.0])
    assert np.ndim(d) == 0 and n.shape == (3,)
    assert d == pytest.approx(0.7)
    lam, n = segment_entry(BOX, [1.0, 0.0, 0.0], [0.0, 0.0, 0.0])
    assert np.ndim(lam) == 0 and n.shape == (3,)
    assert lam == pytest.approx(0.7)


def test_inflation_shifts_the_distance_everywhere():
    rng = np.random.default_rng(0)
    for obstacle in ROTATED.values():
        p = random_points(obstacle, 500, rng)
        d0, n0 = signed_distance(obstacle, p)
        d1, n1 = signed_distance(obstacle, p, inflate=0.04)
        np.testing.assert_allclose(d1, d0 - 0.04, atol=1e-14)
        np.testing.assert_array_equal(n1, n0)


# ----------------------------------------------------------------------------------------------------
# Normals.


def smooth_region(obstacle: Obstacle, p: np.ndarray, margin: float) -> np.ndarray:
    """Which points lie farther than ``margin`` from the set where the signed distance is not smooth:
    the surface's edges and rims and the medial axis inside (halfspace: nowhere)."""
    q = local(obstacle, p)
    base, _ = signed_distance(obstacle, p)
    away = np.abs(base) > margin
    if obstacle.kind == "box":
        excess = np.sort(np.abs(q) - np.asarray(obstacle.size), axis=1)
        return away & ((excess[:, 2] > 0) | (excess[:, 2] - excess[:, 1] > margin))
    if obstacle.kind == "cylinder":
        radius, half = obstacle.size
        rho = np.hypot(q[:, 0], q[:, 1])
        q_r, q_z = rho - radius, np.abs(q[:, 2]) - half
        return away & (rho > margin) & ((np.maximum(q_r, q_z) > 0) | (np.abs(q_r - q_z) > margin))
    if obstacle.kind == "capsule":
        axis_offset = q.copy()
        axis_offset[:, 2] -= np.clip(q[:, 2], -obstacle.size[1], obstacle.size[1])
        return away & (np.linalg.norm(axis_offset, axis=1) > margin)
    if obstacle.kind == "sphere":
        return away & (np.linalg.norm(q, axis=1) > margin)
    return away


@pytest.mark.parametrize("inflate", INFLATIONS)
@pytest.mark.parametrize("kind", KINDS)
def test_normal_is_unit_gradient(kind, inflate):
    obstacle = ROTATED[kind]
    rng = np.random.default_rng(1)
    p = random_points(obstacle, 2000, rng)
    _, n = signed_distance(obstacle, p, inflate)
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0, atol=1e-12)
    p = p[smooth_region(obstacle, p, margin=1e-3)]
    assert len(p) > 1000
    h = 1e-6
    grad = np.stack(
        [
            (
                signed_distance(obstacle, p + h * e, inflate)[0]
                - signed_distance(obstacle, p - h * e, inflate)[0]
            )
            / (2 * h)
            for e in np.eye(3)
        ],
        axis=1,
    )
    np.testing.assert_allclose(signed_distance(obstacle, p, inflate)[1], grad, atol=1e-6)


@pytest.mark.parametrize("inflate", INFLATIONS)
@pytest.mark.parametrize("kind", KINDS)
def test_normal_leads_to_the_nearest_surface_point(kind, inflate):
    # Inside and outside alike, p - dist * n is the nearest surface point, so it lies on the surface.
    obstacle = ROTATED[kind]
    p = random_points(obstacle, 2000, np.random.default_rng(2), spread=0.3)
    d, n = signed_distance(obstacle, p, inflate)
    assert (d < 0).sum() > 50 and (d > 0).sum() > 50
    foot = p - d[:, None] * n
    np.testing.assert_allclose(signed_distance(obstacle, foot, inflate)[0], 0.0, atol=1e-12)


def test_normals_on_edges_corners_and_medial_axis_are_unit():
    points = np.array([[0.3, 0.2, 0.1], [0.3, 0.2, 0.0], [0.0, 0.0, 0.0], [0.1, 0.1, 0.0]])
    for obstacle in (BOX, CYL, CAPSULE, SPHERE):
        p = points + np.asarray(obstacle.pos)
        for inflate in INFLATIONS:
            _, n = signed_distance(obstacle, p, inflate)
            np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0, atol=1e-12)


# ----------------------------------------------------------------------------------------------------
# Segment entry.


@pytest.mark.parametrize("inflate", INFLATIONS)
@pytest.mark.parametrize("kind", KINDS)
def test_entry_point_is_on_the_surface_and_the_way_there_outside(kind, inflate):
    obstacle = ROTATED[kind]
    starts, ends = random_segments(obstacle, 3000, np.random.default_rng(3))
    lam, n = segment_entry(obstacle, starts, ends, inflate)
    d0, n0 = signed_distance(obstacle, starts, inflate)
    entering = np.isfinite(lam) & (lam > 0)
    assert entering.sum() > 100
    # Starts inside or on the surface enter at once, with the normal of their nearest surface point.
    inside = d0 <= 0
    np.testing.assert_array_equal(lam[inside], 0.0)
    np.testing.assert_array_equal(n[inside], n0[inside])
    assert np.all(lam[~inside] > 0)
    # The entry point is on the surface, the segment enters there, and its normal is the surface's.
    seg = ends - starts
    entry = starts[entering] + lam[entering, None] * seg[entering]
    d_entry, n_entry = signed_distance(obstacle, entry, inflate)
    assert np.abs(d_entry).max() < 1e-9
    np.testing.assert_allclose(n[entering], n_entry, atol=1e-6)
    assert np.all(np.einsum("ij,ij->i", n[entering], seg[entering]) <= 1e-12)
    # Before the entry the segment is outside.
    frac = np.linspace(0.0, 1.0, 40, endpoint=False)
    before = starts[entering, None] + (lam[entering, None] * frac)[..., None] * seg[entering, None]
    assert signed_distance(obstacle, before.reshape(-1, 3), inflate)[0].min() > -1e-12
    # Missing segments get inf and zero normals.
    assert np.all(n[np.isinf(lam)] == 0.0)
    assert np.all((lam[np.isfinite(lam)] >= 0) & (lam[np.isfinite(lam)] <= 1))


@pytest.mark.parametrize("inflate", INFLATIONS)
@pytest.mark.parametrize("kind", KINDS)
def test_entry_matches_dense_sampling(kind, inflate):
    obstacle = ROTATED[kind]
    starts, ends = random_segments(obstacle, 400, np.random.default_rng(4))
    lam, _ = segment_entry(obstacle, starts, ends, inflate)
    t = np.linspace(0.0, 1.0, 2001)
    samples = starts[:, None] + t[None, :, None] * (ends - starts)[:, None]
    dist = signed_distance(obstacle, samples.reshape(-1, 3), inflate)[0].reshape(len(starts), -1)
    inside = dist <= 0
    found = inside.any(axis=1)
    first = np.argmax(inside, axis=1)
    assert found.sum() > 50 and (~found).sum() > 50
    # Where a sample is inside, the entry lies between it and the sample before.
    k = first[found]
    assert np.all(lam[found] <= t[k])
    assert np.all(lam[found] >= t[np.maximum(k - 1, 0)])
    # Where none is, the segment misses, or only grazes the obstacle between two samples.
    graze = np.isfinite(lam) & ~found
    step = np.linalg.norm(ends - starts, axis=1) * (t[1] - t[0])
    assert np.all(dist[graze].min(axis=1) <= step[graze])
    assert graze.sum() <= 2


def test_misses_and_inside_starts():
    for inflate in INFLATIONS:
        lam, n = segment_entry(
            BOX, [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]], [[1.0, 1.0, 0.0], [0.0, 2.0, 0.0]], inflate
        )
        np.testing.assert_array_equal(lam, np.inf)
        np.testing.assert_array_equal(n, 0.0)
        # Segment stopping short of the surface.
        lam, _ = segment_entry(BOX, [1.0, 0.0, 0.0], [0.4, 0.0, 0.0], inflate)
        assert lam == np.inf
        # Starting inside, whichever way it goes.
        lam, n = segment_entry(BOX, [[0.25, 0.0, 0.0]] * 2, [[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]], inflate)
        np.testing.assert_array_equal(lam, 0.0)
        np.testing.assert_allclose(n, [[1, 0, 0]] * 2)
    # Starting on the surface counts as entering at once.
    lam, n = segment_entry(BOX, [0.3, 0.0, 0.0], [1.0, 0.0, 0.0])
    assert lam == 0.0 and np.allclose(n, [1, 0, 0])
    # A zero-length segment outside never enters.
    assert segment_entry(SPHERE, [3.0, 3.0, 3.0], [3.0, 3.0, 3.0])[0] == np.inf


ENTRIES = [
    # (obstacle, start, end, inflate, lam, normal)
    (FLOOR, (0, 0, 1.5), (0, 0, 0.5), 0.1, 0.9, (0, 0, 1)),
    (FLOOR, (0, 0, 1.5), (1, 0, 1.4), 0.0, np.inf, (0, 0, 0)),
    (BOX, (1.0, 0.1, 0.0), (0.0, 0.1, 0.0), 0.05, 0.65, (1, 0, 0)),
    # Toward a corner of the rounded box: it is met at the inflation radius from the corner.
    (BOX, (0.5, 0.4, 0.3), (0.3, 0.2, 0.1), 0.05, 1 - 0.05 / np.sqrt(0.12), np.ones(3) / np.sqrt(3)),
    # Toward an edge, across it at 45 degrees.
    (BOX, (0.5, 0.4, 0.0), (0.3, 0.2, 0.0), 0.05, 1 - 0.05 / np.sqrt(0.08), (S2, S2, 0)),
    # Along the axis onto the top of the cylinder.
    (CYL, (0.05, 0.0, 2.0), (0.05, 0.0, 1.0), 0.0, 0.7, (0, 0, 1)),
    (CYL, (0.05, 0.0, 2.0), (0.05, 0.0, 1.0), 0.02, 0.68, (0, 0, 1)),
    (CYL, (-1.0, 0.0, 1.0), (0.0, 0.0, 1.0), 0.02, 0.78, (-1, 0, 0)),
    # Toward the rounded rim, at 45 degrees.
    (CYL, (0.5, 0.0, 1.6), (0.2, 0.0, 1.3), 0.05, 1 - 0.05 / np.sqrt(0.18), (S2, 0, S2)),
    (CAPSULE, (0.0, 0.0, 1.0), (0.0, 0.0, 0.0), 0.05, 0.55, (0, 0, 1)),
    (CAPSULE, (1.0, 0.0, 0.1), (0.0, 0.0, 0.1), 0.0, 0.9, (1, 0, 0)),
    (SPHERE, (1.0, 1.0, 3.0), (1.0, 1.0, 1.0), 0.05, 0.85, (0, 0, 1)),
    (SPHERE, (1.0, 1.3, 3.0), (1.0, 1.3, 1.0), 0.0, np.inf, (0, 0, 0)),
]


@pytest.mark.parametrize(("obstacle", "start", "end", "inflate", "lam", "normal"), ENTRIES)
def test_segment_entry_known_values(obstacle, start, end, inflate, lam, normal):
    got_lam, got_n = segment_entry(obstacle, np.array([start], float), np.array([end], float), inflate)
    np.testing.assert_allclose(got_lam[0], lam, atol=1e-12)
    np.testing.assert_allclose(got_n[0], normal, atol=1e-9)


def test_entry_on_a_rotated_obstacle_matches_the_turned_problem():
    # The same segment, turned with the obstacle, enters at the same fraction.
    turn = quat((1, -2, 0.5), 0.9)
    rot = Obstacle("t", "box", (0, 0, 0), (1, 1, 1), turn).rotation()
    offset = np.array([0.3, -0.2, 0.5])
    rng = np.random.default_rng(5)
    for kind in ("box", "cylinder", "capsule"):
        plain = Obstacle("p", kind, (0, 0, 0), BOX.size if kind == "box" else (0.1, 0.2))
        turned = Obstacle("q", kind, tuple(offset), plain.size, turn)
        starts, ends = random_segments(plain, 500, rng)
        for inflate in INFLATIONS:
            lam, n = segment_entry(plain, starts, ends, inflate)
            lam_t, n_t = segment_entry(turned, starts @ rot.T + offset, ends @ rot.T + offset, inflate)
            hit = np.isfinite(lam)
            np.testing.assert_array_equal(np.isfinite(lam_t), hit)
            np.testing.assert_allclose(lam_t[hit], lam[hit], atol=1e-9)
            np.testing.assert_allclose(n_t[hit], n[hit] @ rot.T, atol=1e-6)


# ----------------------------------------------------------------------------------------------------
# Sets of obstacles.

SCENE = (
    Obstacle("table", "box", (0.0, 0.0, 0.65), (0.6, 0.6, 0.05)),
    Obstacle("block", "box", (0.4, 0.3, 0.8), (0.1, 0.1, 0.1), quat((0, 0, 1), 0.5)),
    Obstacle("post", "cylinder", (-0.3, 0.1, 0.9), (0.05, 0.2)),
    Obstacle("bar", "capsule", (0.0, -0.3, 0.9), (0.03, 0.3), quat((1, 0, 0), np.pi / 2)),
    Obstacle("ball", "sphere", (0.1, 0.1, 1.0), (0.08,)),
    Obstacle("floor", "halfspace", (0.0, 0.0, 0.0)),
    Obstacle("post2", "cylinder", (0.3, -0.1, 0.9), (0.04, 0.2), quat((1, 1, 0), 0.3)),
)


def scene_points(n: int, seed: int) -> np.ndarray:
    return np.random.default_rng(seed).uniform((-0.7, -0.7, 0.2), (0.7, 0.7, 1.2), (n, 3))


@pytest.mark.parametrize("inflate", INFLATIONS)
def test_set_distance_is_the_nearest_obstacle(inflate):
    obstacles = ObstacleSet(SCENE, inflate)
    p = scene_points(3000, 6)
    dist, normal, index = obstacles.signed_distance(p)
    each = [signed_distance(o, p, inflate) for o in SCENE]
    all_d = np.stack([d for d, _ in each])
    np.testing.assert_array_equal(index, np.argmin(all_d, axis=0))
    np.testing.assert_array_equal(dist, all_d.min(axis=0))
    np.testing.assert_array_equal(normal, np.stack([n for _, n in each])[index, np.arange(len(p))])
    assert set(index) == set(range(len(SCENE)))


@pytest.mark.parametrize("inflate", INFLATIONS)
def test_set_entry_is_the_earliest_obstacle(inflate):
    obstacles = ObstacleSet(SCENE, inflate)
    starts = scene_points(3000, 7)
    ends = starts + np.random.default_rng(8).normal(scale=0.2, size=starts.shape)
    lam, normal, index = obstacles.segment_entry(starts, ends)
    each = [segment_entry(o, starts, ends, inflate) for o in SCENE]
    all_lam = np.stack([t for t, _ in each])
    hit = np.isfinite(all_lam).any(axis=0)
    assert hit.sum() > 300 and (~hit).sum() > 300
    np.testing.assert_array_equal(lam, all_lam.min(axis=0))
    np.testing.assert_array_equal(index[hit], np.argmin(all_lam, axis=0)[hit])
    np.testing.assert_array_equal(index[~hit], -1)
    np.testing.assert_array_equal(normal[~hit], 0.0)
    picked = np.stack([n for _, n in each])[index[hit], np.flatnonzero(hit)]
    np.testing.assert_array_equal(normal[hit], picked)


def test_set_picks_the_first_entered_of_two_obstacles():
    near = Obstacle("near", "box", (0.5, 0.0, 0.0), (0.1, 0.1, 0.1))
    far = Obstacle("far", "sphere", (1.0, 0.0, 0.0), (0.1,))
    for order in ((near, far), (far, near)):
        obstacles = ObstacleSet(order, inflate=0.01)
        lam, normal, index = obstacles.segment_entry([0.0, 0.0, 0.0], [2.0, 0.0, 0.0])
        assert obstacles.obstacles[index].name == "near"
        assert lam == pytest.approx(0.39 / 2.0, abs=1e-12)
        np.testing.assert_allclose(normal, [-1, 0, 0])
        dist, _, index = obstacles.signed_distance([0.88, 0.0, 0.0])
        assert obstacles.obstacles[index].name == "far" and dist == pytest.approx(0.01)


def test_penetration_is_the_depth_inside():
    obstacles = ObstacleSet(SCENE, inflate=0.01)
    p = scene_points(2000, 9)
    depth = obstacles.penetration(p)
    dist = obstacles.signed_distance(p)[0]
    assert depth.shape == (2000,) and np.all(depth >= 0)
    np.testing.assert_array_equal(depth[dist < 0], -dist[dist < 0])
    np.testing.assert_array_equal(depth[dist >= 0], 0.0)
    assert (dist < 0).sum() > 100
    assert obstacles.penetration([0.0, 0.0, 0.65]) == pytest.approx(0.06)


def test_empty_set():
    obstacles = ObstacleSet([])
    assert len(obstacles) == 0
    dist, normal, index = obstacles.signed_distance(np.zeros((4, 3)))
    np.testing.assert_array_equal(dist, np.inf)
    np.testing.assert_array_equal(normal, 0.0)
    np.testing.assert_array_equal(index, -1)
    lam, normal, index = obstacles.segment_entry(np.zeros((4, 3)), np.ones((4, 3)))
    np.testing.assert_array_equal(lam, np.inf)
    np.testing.assert_array_equal(normal, 0.0)
    np.testing.assert_array_equal(index, -1)
    np.testing.assert_array_equal(obstacles.penetration(np.zeros((4, 3))), 0.0)


def test_inflated_set_is_a_new_set():
    base = ObstacleSet(SCENE, inflate=0.01)
    grown = base.inflated(0.02)
    assert base.inflate == 0.01 and grown.inflate == pytest.approx(0.03)
    assert grown.obstacles == base.obstacles == SCENE and len(grown) == len(SCENE)
    p = scene_points(500, 10)
    np.testing.assert_allclose(grown.signed_distance(p)[0], base.signed_distance(p)[0] - 0.02, atol=1e-14)
    with pytest.raises(ValueError, match="inflate"):
        base.inflated(-0.02)


def test_empty_batches():
    obstacles = ObstacleSet(SCENE)
    dist, normal, index = obstacles.signed_distance(np.zeros((0, 3)))
    assert dist.shape == (0,) and normal.shape == (0, 3) and index.shape == (0,)
    lam, normal, index = obstacles.segment_entry(np.zeros((0, 3)), np.zeros((0, 3)))
    assert lam.shape == (0,) and normal.shape == (0, 3) and index.shape == (0,)


# ----------------------------------------------------------------------------------------------------
# Distances from fixed points (ObstacleDistances): the set's own answers, computed once.


def points_at_surfaces(obstacles: ObstacleSet, n: int, seed: int) -> np.ndarray:
    """Scene points, a quarter moved onto the nearest surface and some just inside or outside it:
    where contacts are, and where the shortcuts of ObstacleDistances decide."""
    p = scene_points(n, seed)
    dist, normal, _ = obstacles.signed_distance(p)
    q = n // 4
    p[:q] -= dist[:q, None] * normal[:q]
    p[q : 2 * q] -= (dist[q : 2 * q, None] + 1e-3) * normal[q : 2 * q]
    p[2 * q : 3 * q] -= (dist[2 * q : 3 * q, None] - 1e-3) * normal[2 * q : 3 * q]
    return p


@pytest.mark.parametrize("inflate", INFLATIONS)
def test_distances_nearest_is_the_sets_signed_distance(inflate):
    obstacles = ObstacleSet(SCENE, inflate)
    p = points_at_surfaces(obstacles, 800, 11)
    distances = obstacles.distances(p)
    dist, normal, index = obstacles.signed_distance(p)
    np.testing.assert_array_equal(distances.dist, dist)
    # Turned into the world frame by a compiled loop with the fused multiply-adds OpenBLAS used
    # where measured (dirigid_suite/geometry/_kernels.py): elsewhere a last bit may differ.
    np.testing.assert_allclose(distances.normal, normal, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(distances.index, index)
    np.testing.assert_array_equal(distances.penetration, obstacles.penetration(p))
    assert distances.obstacles is obstacles
    np.testing.assert_array_equal(distances.points, p)


@pytest.mark.parametrize("inflate", INFLATIONS)
@pytest.mark.parametrize("scale", [1e-3, 0.02, 0.2])
@pytest.mark.parametrize("batch", [None, 3])
def test_distances_segment_entry_is_the_sets(inflate, scale, batch):
    obstacles = ObstacleSet(SCENE, inflate)
    p = points_at_surfaces(obstacles, 400, 12)
    rng = np.random.default_rng(13)
    dps = rng.normal(scale=scale, size=p.shape if batch is None else (batch, *p.shape))
    lam, normal, index = obstacles.distances(p).segment_entry(dps)
    starts = np.broadcast_to(p, dps.shape).reshape(-1, 3)
    want_lam, want_normal, want_index = obstacles.segment_entry(starts, starts + dps.reshape(-1, 3))
    assert lam.shape == index.shape == dps.shape[:-1] and normal.shape == dps.shape
    lam, normal, index = lam.reshape(-1), normal.reshape(-1, 3), index.reshape(-1)
    hit = np.isfinite(want_lam)
    assert hit.sum() > 50
    np.testing.assert_array_equal(np.isfinite(lam), hit)
    np.testing.assert_array_equal(index, want_index)
    np.testing.assert_allclose(lam[hit], want_lam[hit], rtol=0, atol=1e-12)
    np.testing.assert_allclose(normal, want_normal, rtol=0, atol=1e-12)


@pytest.mark.parametrize("batch", [None, 2])
def test_distances_segment_entry_from_inside_and_moving_away(batch):
    """Short motions of points in contact (inside by a hair) and of points far away: no segment can
    enter from outside, so only the points inside enter, at lam = 0."""
    obstacles = ObstacleSet(SCENE, 0.01)
    p = points_at_surfaces(obstacles, 200, 18)
    dist, normal, _ = obstacles.signed_distance(p)
    p[: len(p) // 2] -= (dist[: len(p) // 2, None] + 1e-4) * normal[: len(p) // 2]  # inside by 0.1 mm
    p[len(p) // 2 :] += [0.0, 0.0, 5.0]  # far above
    rng = np.random.default_rng(19)
    out = obstacles.signed_distance(p)[1] * 1e-3  # outward, 1 mm
    dps = out + rng.normal(scale=2e-4, size=(2, *p.shape) if batch else p.shape)
    lam, normal, index = obstacles.distances(p).segment_entry(dps)
    starts = np.broadcast_to(p, dps.shape).reshape(-1, 3)
    want = obstacles.segment_entry(starts, starts + dps.reshape(-1, 3))
    np.testing.assert_array_equal(lam.reshape(-1), want[0])
    np.testing.assert_allclose(normal.reshape(-1, 3), want[1], rtol=0, atol=1e-15)
    np.testing.assert_array_equal(index.reshape(-1), want[2])
    assert np.all(lam[..., : len(p) // 2] == 0.0) and np.all(np.isinf(lam[..., len(p) // 2 :]))


def test_distances_of_a_subset_and_of_far_points():
    obstacles = ObstacleSet(SCENE, 0.01)
    p = points_at_surfaces(obstacles, 200, 14)
    dps = np.random.default_rng(15).normal(scale=0.05, size=p.shape)
    distances = obstacles.distances(p)
    distances.segment_entry(dps)  # the subset inherits what this computed
    keep = np.arange(0, 200, 3)
    sub = distances.take(keep)
    fresh = obstacles.distances(p[keep])
    for got, want in zip(sub.segment_entry(dps[keep]), fresh.segment_entry(dps[keep]), strict=True):
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-15)  # frames of fewer points: rounding
    np.testing.assert_array_equal(sub.dist, distances.dist[keep])
    # Far above everything: entered nowhere, whatever the batch.
    far = obstacles.distances(p + [0.0, 0.0, 10.0])
    lam, normal, index = far.segment_entry(np.stack([dps, -dps]))
    np.testing.assert_array_equal(lam, np.inf)
    np.testing.assert_array_equal(normal, 0.0)
    np.testing.assert_array_equal(index, -1)
    # An empty set: nothing, anywhere.
    empty = ObstacleSet([]).distances(p)
    assert np.all(empty.dist == np.inf) and np.all(empty.segment_entry(dps)[0] == np.inf)


def test_distances_copy_the_points_and_check_inputs():
    obstacles = ObstacleSet(SCENE)
    p = scene_points(10, 16)
    original = p.copy()
    distances = obstacles.distances(p)
    p += 1.0  # the caller reuses its buffer before the lazy distances are computed
    np.testing.assert_array_equal(distances.points, original)
    np.testing.assert_array_equal(distances.dist, obstacles.signed_distance(original)[0])
    assert not distances.points.flags.writeable
    with pytest.raises(ValueError, match="dps"):
        distances.segment_entry(np.zeros((9, 3)))
    with pytest.raises(ValueError, match="finite"):
        distances.segment_entry(np.full((10, 3), np.nan))
    with pytest.raises(ValueError, match="points"):
        obstacles.distances(np.zeros((4, 2)))
    with pytest.raises(TypeError):
        ObstacleDistances(list(SCENE), p)


@pytest.mark.parametrize("inflate", INFLATIONS)
def test_bounds_lie_below_the_distance(inflate):
    """The cheap bounds that dismiss (point, obstacle) pairs: the stacked per-obstacle lower bound
    and the world box of each obstacle."""
    obstacles = ObstacleSet([*SCENE, *ROTATED.values()], inflate)
    p = scene_points(3000, 17)
    bound, _ = obstacles._bounds.lower_bound(p)
    for k, obstacle in enumerate(obstacles.obstacles):
        dist = signed_distance(obstacle, p, inflate)[0]
        assert np.all(bound[k] <= dist + 1e-12), obstacle.name
        if obstacle.kind == "halfspace":  # exact: z in the frame
            np.testing.assert_allclose(bound[k], dist - 1e-9, atol=1e-12)
        lo, hi = world_box(obstacle, inflate)
        inside = p[dist <= 0.0]
        assert np.all((inside >= np.array(lo) - 1e-12) & (inside <= np.array(hi) + 1e-12)), obstacle.name


# ----------------------------------------------------------------------------------------------------
# Bad inputs.


@pytest.mark.parametrize(
    "points",
    [
        np.zeros((4, 2)),
        np.zeros((2, 3, 3)),
        np.zeros(2),
        np.zeros(()),
        [[0.0, np.nan, 0.0]],
        [[np.inf, 0, 0]],
    ],
)
def test_bad_points_raise(points):
    with pytest.raises(ValueError, match="points"):
        signed_distance(BOX, points)
    with pytest.raises(ValueError, match="points"):
        ObstacleSet([BOX]).signed_distance(points)
    with pytest.raises(ValueError, match="starts"):
        segment_entry(BOX, points, np.zeros((4, 3)))
    with pytest.raises(ValueError, match="starts"):
        ObstacleSet([BOX]).segment_entry(points, np.zeros((4, 3)))


def test_bad_segments_and_inflation_raise():
    with pytest.raises(ValueError, match="same shape"):
        segment_entry(BOX, np.zeros((4, 3)), np.zeros((3, 3)))
    with pytest.raises(ValueError, match="same shape"):
        ObstacleSet([BOX]).segment_entry(np.zeros(3), np.zeros((1, 3)))
    with pytest.raises(ValueError, match="ends"):
        segment_entry(BOX, np.zeros((1, 3)), [[0.0, 0.0, np.nan]])
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        signed_distance(BOX, "not points")
    for inflate in (-1e-3, np.nan, np.inf):
        with pytest.raises(ValueError, match="inflate"):
            signed_distance(BOX, np.zeros((1, 3)), inflate)
        with pytest.raises(ValueError, match="inflate"):
            segment_entry(BOX, np.zeros((1, 3)), np.ones((1, 3)), inflate)
        with pytest.raises(ValueError, match="inflate"):
            ObstacleSet([BOX], inflate)
    with pytest.raises(TypeError):
        ObstacleSet([BOX, "table"])
