"""The compiled stretching rows (controllers/stretching_kernels.py) give the numbers of the NumPy
formulas they replace, bit for bit: a speed-up may not change any command."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from rollout_states import rollout_states
from scipy.spatial import distance

from controllers import stretching_kernels as kernels
from controllers import stretching_rows as sr
from controllers.motion import point_motion_map, vector_norms

TASKS = (("rope", "wrapping_cylinder"), ("rope", "matching_zig_path"), ("cloth", "passing_single_pole"))
# Wide anchors (5 cm) so that the anchored weights are exercised on every state, and the defaults.
PARAMS = (sr.StretchRowParams(), sr.StretchRowParams(anchor_distance=0.05, pair_count=7))


def _reference_pair_rows(scene, points, gripper_pos, obstacle_distance, d_max, params):
    """The pair rows as NumPy expressions: pdist, argpartition, linear_motion and an einsum."""
    top = sr._topology(scene)
    n = scene.num_points
    strain = distance.pdist(points) * top["inv_rho"]
    most = np.argpartition(strain, len(strain) - params.pair_count)[-params.pair_count :]
    keys = np.unique(np.concatenate([top["one_end_keys"], top["pair_keys"][most]]))
    pairs = np.stack([keys // n, keys % n], axis=1)
    anchors = np.zeros(n, bool)
    if obstacle_distance is not None:
        anchors = (obstacle_distance < params.anchor_distance) & ~top["grasped"]
    which = np.unique(pairs)
    motion = sr.linear_motion(scene, points, gripper_pos, anchors, params, which)
    inverse = np.searchsorted(which, pairs)
    i, j = pairs[:, 0], pairs[:, 1]
    vec = points[j] - points[i]
    length = vector_norms(vec, axis=1)
    e = vec / np.maximum(length, 1e-12)[:, None]
    far_i = top["rho_near"][i] >= top["rho_near"][j]
    lag = np.where(top["spanned"][i] & top["spanned"][j], 1.0, params.pair_follow)
    w_j = np.where(far_i, 1.0, lag)
    w_i = np.where(far_i, lag, 1.0)
    a = -np.einsum("rk,rkn->rn", e, w_j[:, None, None] * motion[inverse[:, 1]]
                   - w_i[:, None, None] * motion[inverse[:, 0]])
    block = vector_norms(a.reshape(len(a), -1, 6), axis=2).sum(axis=1)
    s = length / scene.rest_geodesic[i, j]
    gamma_t = scene.gamma_s - params.pair_margin
    rhs = np.minimum(params.kappa * length * (s - gamma_t) / s, params.pair_cap * d_max * block)
    keep = block > 1e-9
    return a[keep], rhs[keep]


def _reference_path_rows(scene, points, gripper_pos, gamma, d_max, params):
    """The path rows as NumPy expressions."""
    gamma_t = scene.gamma_s - params.path_margin
    rows, rhs = [], []
    for g, k, path, rest_length in sr._topology(scene)["paths"]:
        seg = np.diff(points[path], axis=0)
        lengths = vector_norms(seg, axis=1)
        length = float(lengths.sum())
        u_g, u_k = seg[0] / lengths[0], -seg[-1] / lengths[-1]
        row = np.zeros(6 * scene.num_grippers)
        row[6 * g : 6 * g + 6] = u_g @ point_motion_map(points[path[0]] - gripper_pos[g])
        row[6 * k : 6 * k + 6] = u_k @ point_motion_map(points[path[-1]] - gripper_pos[k])
        rows.append(row)
        stretch = length / rest_length if params.path_stretch == "path" else gamma
        rhs.append(min(params.kappa * length * (stretch - gamma_t) / stretch, params.path_cap * d_max))
    return np.array(rows), np.array(rhs)


def _same_bits(x: np.ndarray, y: np.ndarray) -> bool:
    return x.shape == y.shape and np.array_equal(x, y) and np.array_equal(np.signbit(x), np.signbit(y))


@pytest.mark.parametrize("domain,task", TASKS)
@pytest.mark.parametrize("params", PARAMS)
def test_pair_rows_are_the_numpy_formula_bit_for_bit(domain, task, params):
    scene, observations = rollout_states(domain, task)
    obstacles = scene.obstacle_set if scene.obstacles else None
    anchored = 0
    for obs in observations:
        points = np.asarray(obs["points"], float)
        distances = None if obstacles is None else obstacles.distances(points).dist
        anchored += 0 if distances is None else int((distances < params.anchor_distance).sum())
        rows = sr.pair_rows(scene, points, obs["gripper_pos"], distances, scene.d_max, params)
        ref_rows, ref_rhs = _reference_pair_rows(scene, points, obs["gripper_pos"], distances, scene.d_max, params)
        assert len(rows.rhs) > 0
        assert _same_bits(rows.rows, ref_rows) and _same_bits(rows.rhs, ref_rhs)
    if params.anchor_distance > 0.01 and obstacles is not None:
        assert anchored > 0  # the anchored weights were exercised


@pytest.mark.parametrize("domain,task", TASKS)
@pytest.mark.parametrize("path_stretch", sr.PATH_STRETCH_MODES)
def test_path_rows_are_the_numpy_formula_bit_for_bit(domain, task, path_stretch):
    scene, observations = rollout_states(domain, task)
    params = dataclasses.replace(sr.StretchRowParams(), path_stretch=path_stretch)
    for obs in observations:
        points = np.asarray(obs["points"], float)
        rows = sr.path_rows(scene, points, obs["gripper_pos"], 1.13, scene.d_max, params)
        ref_rows, ref_rhs = _reference_path_rows(scene, points, obs["gripper_pos"], 1.13, scene.d_max, params)
        assert _same_bits(rows.rows, ref_rows) and _same_bits(rows.rhs, ref_rhs)


def test_pairwise_sum_is_numpys_sum_at_every_length():
    # NumPy sums in blocks of 8 lanes and halves above 128 elements: the long-path branch too.
    rng = np.random.default_rng(0)
    for n in list(range(1, 300)) + [511, 1000, 2049]:
        a = rng.uniform(0.0, 0.02, n) * 10.0 ** rng.uniform(-3, 3, n)
        assert kernels._pairwise_sum(a, 0, n) == float(a.sum())


def test_strain_top_is_pdist_and_argpartition_or_says_it_is_not_unique():
    rng = np.random.default_rng(3)
    seen = set()
    for trial in range(60):
        n = int(rng.choice([4, 30, 200]))
        points = rng.normal(size=(n, 3))
        if trial % 4 == 1:  # a mirror-symmetric object: equal strains in pairs, also at the cut
            points[n // 2 :] = points[: n - n // 2] * np.array([-1.0, 1.0, 1.0])
        if trial % 9 == 2:
            points[rng.integers(n)] = np.nan
        inv_rho = rng.uniform(0.5, 2.0, n * (n - 1) // 2)
        if trial % 4 == 1:
            inv_rho[:] = 1.0  # mirrored pairs then have equal strains
        count = int(rng.integers(1, min(6, len(inv_rho))))
        strain, top, unique = kernels.strain_top(np.ascontiguousarray(points.T), inv_rho, count)
        seen.add(bool(unique))
        expected = distance.pdist(points) * inv_rho
        assert _same_bits(strain[np.isfinite(strain)], expected[np.isfinite(expected)])
        if unique:
            picked = np.sort(np.argpartition(expected, len(expected) - count)[-count:])
            assert np.array_equal(np.sort(top), picked)
            assert np.isfinite(points).all()
        else:  # a tie at the cut or a point not finite: pair_rows leaves the choice to argpartition
            ordered = np.sort(expected)[::-1]
            assert (not np.isfinite(points).all()) or ordered[count - 1] == ordered[count]
    assert seen == {True, False}
