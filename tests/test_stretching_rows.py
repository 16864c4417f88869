"""The stretching rows beyond the paper's cone (controllers/stretching_rows.py): what they predict,
that the controllers keep them, and how the set is relaxed when they conflict."""

from __future__ import annotations

import dataclasses
import functools

import numpy as np
import pytest

import controllers
import dirigid_suite
from controllers.constraints import build_constraints
from controllers.models import DirectionalRigidity
from controllers.projection import feasible_set
from controllers.stretching_rows import StretchRowParams, linear_motion, pair_rows, path_rows, strained_pairs
from dirigid_suite.experiments.extra_scenes import EXTRA_SCENES
from dirigid_suite.metrics import stretch_ratio
from dirigid_suite.transforms import quat_to_rot

PARAMS = StretchRowParams()


@functools.cache
def _reset(domain: str, task: str):
    env = dirigid_suite.load(domain, task, task_kwargs={"random": 0})
    return env.task.scene, env.reset().observation


def test_path_row_is_minus_the_length_change_of_a_straight_rope():
    scene, obs = _reset("rope", "wrapping_cylinder")
    points = np.asarray(obs["points"])
    rows = path_rows(scene, points, obs["gripper_pos"], 1.0, scene.d_max, PARAMS)
    assert rows.rows.shape == (1, 12)
    axis = points[-1] - points[0]
    axis /= np.linalg.norm(axis)
    apart = np.zeros((2, 6))
    apart[0, :3], apart[1, :3] = -0.001 * axis, 0.001 * axis  # each end 1 mm outward along the rope
    # The path from I_0 to I_1 lengthens by ~2 mm: the row's value is minus that.
    assert rows.rows[0] @ apart.ravel() == pytest.approx(-0.002, rel=0.05)
    # Below gamma_t the row allows lengthening by kappa L (s - gamma_t) / s, s the path's own stretch
    # L / L_0 (default) or the object's gamma (given here as 1).
    path = np.arange(1, scene.num_points - 1)
    length = np.linalg.norm(np.diff(points[path], axis=0), axis=1).sum()
    stretch = length / scene.rest_geodesic[path[:-1], path[1:]].sum()
    gamma_t = scene.gamma_s - PARAMS.path_margin
    assert rows.rhs[0] == pytest.approx(PARAMS.kappa * length * (stretch - gamma_t) / stretch, rel=1e-9)
    own = path_rows(scene, points, obs["gripper_pos"], 1.0, scene.d_max,
                    dataclasses.replace(PARAMS, path_stretch="object"))
    assert own.rhs[0] == pytest.approx(PARAMS.kappa * length * (1.0 - gamma_t), rel=1e-9)


def test_linear_motion_is_the_model_at_alpha_one_without_anchors():
    scene, obs = _reset("cloth", "passing_single_pole")
    points = np.asarray(obs["points"])
    which = np.arange(scene.num_points)
    motion = linear_motion(scene, points, obs["gripper_pos"], np.zeros(scene.num_points, bool), PARAMS, which)
    model = DirectionalRigidity(k_g=0.0, k_D=PARAMS.k_D, k_r=PARAMS.k_r)  # k_g = 0: alpha = 1
    rng = np.random.default_rng(0)
    for _ in range(3):
        dq = rng.normal(scale=0.003, size=12)
        expected = model.predict(points, scene.rest_geodesic, scene.grasped, obs["gripper_pos"],
                                 quat_to_rot(obs["gripper_quat"]), dq)
        np.testing.assert_allclose(np.einsum("pkn,n->pk", motion, dq), expected, atol=1e-12)


def test_anchored_points_do_not_move_and_shield_what_lies_beyond():
    scene, obs = _reset("rope", "wrapping_cylinder")
    points = np.asarray(obs["points"])
    which = np.arange(scene.num_points)
    anchors = np.zeros(scene.num_points, bool)
    anchors[15] = True
    free = linear_motion(scene, points, obs["gripper_pos"], np.zeros_like(anchors), PARAMS, which)
    held = linear_motion(scene, points, obs["gripper_pos"], anchors, PARAMS, which)
    assert not held[15].any()
    assert np.all(np.abs(held[10]).sum() < np.abs(free[10]).sum())  # nearer the anchor: moves less
    np.testing.assert_allclose(held[0], free[0])  # a grasped point moves rigidly with its gripper


def test_pair_rows_skip_pairs_held_by_one_gripper_and_ask_to_shorten_only_when_strained():
    scene, obs = _reset("cloth", "passing_single_pole")
    points = np.asarray(obs["points"])
    rows = pair_rows(scene, points, obs["gripper_pos"], None, scene.d_max, PARAMS)
    assert len(rows.rhs) > 0
    assert np.all(np.linalg.norm(rows.rows, axis=1) > 1e-9)
    assert np.all(rows.rhs <= 0)  # at rest no pair is strained past gamma_s - pair_margin
    # The free part stretched 30% along x away from the (rigid) grasps: strained pairs must shorten.
    held = np.zeros(scene.num_points, bool)
    held[np.concatenate(scene.grasped)] = True
    stretched = points.copy()
    x0 = obs["gripper_pos"][0, 0]
    stretched[~held, 0] = x0 + 1.3 * (points[~held, 0] - x0)
    rows = pair_rows(scene, stretched, obs["gripper_pos"], None, scene.d_max, PARAMS)
    assert np.any(rows.rhs > 0)


def test_a_slack_rope_between_two_grippers_keeps_only_its_path_row():
    # Slack, a rope's pairs between its two grippers get no pair row (the path row bounds their
    # pull); taut, or with slack_rope_pairs, they keep theirs; a cloth keeps every row either way.
    scene, obs = _reset("rope", "matching_zig_path")
    points = np.asarray(obs["points"])
    taut = pair_rows(scene, points, obs["gripper_pos"], None, scene.d_max, PARAMS)
    slack = pair_rows(scene, points, obs["gripper_pos"], None, scene.d_max, PARAMS, slack=True)
    kept = pair_rows(scene, points, obs["gripper_pos"], None, scene.d_max,
                     dataclasses.replace(PARAMS, slack_rope_pairs=True), slack=True)
    assert len(taut.rhs) > 0 and len(slack.rhs) == 0
    assert np.array_equal(kept.rows, taut.rows) and np.array_equal(kept.rhs, taut.rhs)
    low = dict(obs, stretch_ratio=np.float64(scene.gamma_s - PARAMS.path_margin))
    high = dict(obs, stretch_ratio=np.float64(scene.gamma_s - PARAMS.path_margin + 1e-6))
    kinds = [build_constraints(scene, o, 0.023, 0.4, stretching=PARAMS).stretch.kind for o in (low, high)]
    assert kinds[0] == ("path",) and "pair" in kinds[1]
    cloth, cobs = _reset("cloth", "passing_single_pole")
    cpoints = np.asarray(cobs["points"])
    a = pair_rows(cloth, cpoints, cobs["gripper_pos"], None, cloth.d_max, PARAMS)
    b = pair_rows(cloth, cpoints, cobs["gripper_pos"], None, cloth.d_max, PARAMS, slack=True)
    assert len(a.rhs) > 0 and np.array_equal(a.rows, b.rows) and np.array_equal(a.rhs, b.rhs)


@pytest.mark.parametrize("name", ["dirigid", "dirigid_pgd"])
def test_commands_keep_the_rows_or_say_which_were_relaxed(name):
    scene, obs = _reset("rope", "wrapping_cylinder")
    ctrl = controllers.make(name)
    ctrl.reset(scene)
    # The free part of the rope stretched 15% about its middle (gamma above gamma_s): the path
    # rows ask the path to shorten.
    points = np.array(obs["points"])
    free = np.ones(scene.num_points, bool)
    free[np.concatenate(scene.grasped)] = False
    middle = points[free].mean(axis=0)
    points[free] = middle + 1.15 * (points[free] - middle)
    strained = dict(obs, points=points, stretch_ratio=np.float64(stretch_ratio(points, scene.rest_geodesic)))
    assert strained["stretch_ratio"] > scene.gamma_s
    dq = ctrl(strained)
    full = build_constraints(scene, strained, ctrl.config.l_c, ctrl.config.s_s, stretching=ctrl.config.stretch_params())
    cons, _, status = feasible_set(np.zeros(12), full)
    assert status == ctrl.last_info.status
    assert cons.violation(dq).max() <= 1e-9
    path = [k for k, kind in enumerate(cons.stretch.kind) if kind == "path"]
    if status == "ok":
        assert cons.stretch.rows[path[0]] @ dq >= cons.stretch.rhs[path[0]] - 1e-9 > 0  # shortens


def test_relaxations_end_at_the_safety_rows_and_each_admits_what_it_claims():
    scene, obs = _reset("rope", "wrapping_cylinder")
    strained = dict(obs, stretch_ratio=np.float64(scene.gamma_s + 0.5))
    full = build_constraints(scene, strained, 0.023, 0.4, stretching=PARAMS)
    levels = list(full.relaxations())
    assert levels[0][0] == "ok" and levels[-1][1].stretch is None and not levels[-1][1].cones
    # First the rows as asked without the paper's cones: they measure the stretch itself.
    status, rows_only = levels[1]
    assert status == "cones relaxed, stretching rows kept" and full.cones and not rows_only.cones
    assert rows_only.stretch is full.stretch
    for status, cons in levels[2:]:
        if cons.stretch is not None:
            assert np.all(cons.stretch.rhs <= 0), status  # relaxed rows never ask to shorten
            assert cons.feasible(np.zeros(12)), status  # ... so no motion satisfies them


def test_with_pair_follow_zero_the_far_end_of_a_pair_stays_put():
    scene, obs = _reset("cloth", "passing_single_pole")
    points, pos = np.asarray(obs["points"]), obs["gripper_pos"]
    params = dataclasses.replace(PARAMS, pair_follow=0.0)
    pairs = strained_pairs(scene, points, params.pair_count)
    rows = pair_rows(scene, points, pos, None, scene.d_max, params)
    assert len(rows.rhs) == len(pairs)  # every pair has a moving end: none is dropped
    motion = linear_motion(scene, points, pos, np.zeros(scene.num_points, bool), params, np.arange(scene.num_points))
    near = np.stack([scene.rest_geodesic[:, h].min(axis=1) for h in scene.grasped], axis=1).min(axis=1)
    for (i, j), a in zip(pairs, rows.rows, strict=True):
        e = (points[j] - points[i]) / np.linalg.norm(points[j] - points[i])
        # dl = e . (D_j dq - 0) when i is the far end, e . (0 - D_i dq) when j is; the row is -dl.
        expected = -e @ motion[j] if near[i] >= near[j] else e @ motion[i]
        np.testing.assert_allclose(a, expected, atol=1e-15)
    # With the model as it is (pair_follow 1), a pair of two points moved alike by one gripper
    # predicts almost no change; with the far end lagging it predicts the near end's whole motion.
    as_model = pair_rows(scene, points, pos, None, scene.d_max, dataclasses.replace(PARAMS, pair_follow=1.0))
    assert np.abs(rows.rows).sum() > np.abs(as_model.rows).sum()


def test_a_rope_between_two_grippers_has_no_lag_and_a_lone_gripper_keeps_it():
    # Held at both ends, every pair of the rope lies on the path between the grippers, whose path
    # row bounds a pull along it: pair_follow changes nothing. One gripper has no path row: the
    # lag stays (it is that rope's only brake on a pull).
    scene, obs = _reset("rope", "wrapping_cylinder")
    one_env = dirigid_suite.load_scene(EXTRA_SCENES["rope_one_gripper_pole"](), random=0)
    for sc, ob, changes in ((scene, obs, False), (one_env.task.scene, one_env.reset().observation, True)):
        points, pos = np.asarray(ob["points"]), ob["gripper_pos"]
        lagging = pair_rows(sc, points, pos, None, sc.d_max, dataclasses.replace(PARAMS, pair_follow=0.0))
        as_model = pair_rows(sc, points, pos, None, sc.d_max, dataclasses.replace(PARAMS, pair_follow=1.0))
        assert len(lagging.rhs) > 0
        assert (lagging.rows.shape != as_model.rows.shape or not np.array_equal(lagging.rows, as_model.rows)) == changes


@pytest.mark.parametrize("domain,task", [("rope", "wrapping_cylinder"), ("cloth", "passing_single_pole")])
def test_pair_rows_in_one_call_are_the_step_by_step_rows(domain, task):
    # The compiled pair_rows against its parts called one by one (the NumPy path), with and without
    # the observer's corrections (some rows raised to their cap): the same rows, bit for bit.
    from rollout_states import rollout_states

    from controllers.stretching_rows import _pair_rows_numpy

    scene, observations = rollout_states(domain, task)
    params, rng = StretchRowParams(), np.random.default_rng(5)
    for obs in observations:
        points = np.asarray(obs["points"], float)
        dist = scene.obstacle_set.distances(points).dist
        base = _pair_rows_numpy(scene, points, obs["gripper_pos"], dist, scene.d_max, params)
        keys = [int(i) * scene.num_points + int(j) for i, j in base.pairs]
        offsets = {k: float(rng.choice([0.0, 1e-5, 1.0])) for k in keys[::2]}
        for off in (None, offsets):
            mine = pair_rows(scene, points, obs["gripper_pos"], dist, scene.d_max, params, off)
            ref = _pair_rows_numpy(scene, points, obs["gripper_pos"], dist, scene.d_max, params, off)
            assert mine.kind == ref.kind and np.array_equal(mine.pairs, ref.pairs)
            assert np.array_equal(mine.rows, ref.rows) and np.array_equal(mine.rhs, ref.rhs)
