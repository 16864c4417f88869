"""Pair rows corrected by their last prediction error (controllers/pair_observer.py): the correction
is what the pair lengthened beyond its prediction, it only tightens a row, and it is capped."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from rollout_states import rollout_states

import controllers
from controllers.constraints import build_constraints
from controllers.motion import vector_norms
from controllers.pair_observer import PairObserver
from controllers.stretching_rows import OBSERVE_CAP, StretchRowParams, StretchRows, pair_rows
from dirigid_suite.grippers import apply_rotation
from dirigid_suite.transforms import world_rotation_between

PARAMS = StretchRowParams()


def _rows(scene, obs, offsets=None):
    cons = build_constraints(scene, obs, 0.023, 0.4, stretching=PARAMS, pair_offsets=offsets)
    return cons.stretch


def _expected(scene, stretch, obs0, obs1, motion, gain):
    mask = [k == "pair" for k in stretch.kind]
    p0, p1 = np.asarray(obs0["points"]), np.asarray(obs1["points"])
    n, out = scene.num_points, {}
    for (i, j), a in zip(stretch.pairs[mask], stretch.rows[mask], strict=True):
        observed = np.linalg.norm(p1[j] - p1[i]) - np.linalg.norm(p0[j] - p0[i])
        error = observed - (-a @ motion)
        if error > 0:
            out[int(i) * n + int(j)] = gain * error
    return out


def _assert_offsets(got, expected):
    assert got.keys() == expected.keys() and len(got)
    for k, v in expected.items():
        assert got[k] == pytest.approx(v, rel=1e-12, abs=1e-18)


def test_offsets_are_the_observed_minus_the_predicted_lengthening_for_the_motion_that_happened():
    scene, observations = rollout_states("cloth", "passing_single_pole")
    rng = np.random.default_rng(0)
    obs0, obs1 = observations[2], observations[3]
    stretch = _rows(scene, obs0)
    assert (stretch.pairs[[k == "path" for k in stretch.kind]] == -1).all()
    # The rollout's grippers moved by the benchmark's command, not by this one: the prediction
    # compared is the one for the motion read from the two observations' poses.
    dq = rng.normal(size=6 * scene.num_grippers) * 1e-3
    observer = PairObserver(0.5, scene.num_points)
    observer.record(stretch, obs0, dq)
    moved = np.hstack([obs1["gripper_pos"] - obs0["gripper_pos"],
                       world_rotation_between(obs0["gripper_quat"], obs1["gripper_quat"])]).ravel()
    assert np.abs(moved).max() > 1e-4  # the benchmark did move
    _assert_offsets(observer.offsets(obs1), _expected(scene, stretch, obs0, obs1, moved, 0.5))
    # Grippers that moved by the command sent (to rounding): the command itself is compared.
    executed = dict(obs1, gripper_pos=obs0["gripper_pos"] + moved.reshape(-1, 6)[:, :3])
    observer.record(stretch, obs0, moved + 1e-12)
    _assert_offsets(observer.offsets(executed), _expected(scene, stretch, obs0, obs1, moved + 1e-12, 0.5))
    # Off: nothing is remembered, nothing corrected.
    off = PairObserver(0.0, scene.num_points)
    off.record(stretch, obs0, dq)
    assert off.offsets(obs1) is None


def test_the_world_rotation_between_two_orientations_is_the_one_the_grippers_apply():
    rng = np.random.default_rng(3)
    for angle in (1e-9, 1e-4, 0.3, 3.0):  # [rad], below pi
        quat = rng.normal(size=(4, 4))
        quat /= np.linalg.norm(quat, axis=1, keepdims=True)
        rotvec = rng.normal(size=(4, 3))
        rotvec *= angle / np.linalg.norm(rotvec, axis=1, keepdims=True)
        turned = np.array([apply_rotation(q, w) for q, w in zip(quat, rotvec, strict=True)])
        np.testing.assert_allclose(world_rotation_between(quat, turned), rotvec, rtol=1e-9, atol=1e-15)
        np.testing.assert_allclose(world_rotation_between(quat, -turned), rotvec, rtol=1e-9, atol=1e-15)


def test_a_correction_only_tightens_its_row_and_is_capped_at_half_a_step():
    scene, observations = rollout_states("cloth", "passing_single_pole")
    obs = observations[3]
    points, pos = np.asarray(obs["points"]), obs["gripper_pos"]
    base = pair_rows(scene, points, pos, None, scene.d_max, PARAMS)
    n = scene.num_points
    keys = [int(i) * n + int(j) for i, j in base.pairs]
    small = {keys[0]: 1e-5}
    huge = {k: 1.0 for k in keys}  # far beyond any step
    one = pair_rows(scene, points, pos, None, scene.d_max, PARAMS, small)
    capped = pair_rows(scene, points, pos, None, scene.d_max, PARAMS, huge)
    block = vector_norms(base.rows.reshape(len(base.rhs), -1, 6), axis=2).sum(axis=1)
    limit = OBSERVE_CAP * scene.d_max * block
    assert one.rhs[0] == pytest.approx(max(base.rhs[0], min(base.rhs[0] + 1e-5, limit[0])), abs=1e-15)
    assert one.rhs[0] > base.rhs[0]  # a small correction is taken whole
    assert np.array_equal(one.rhs[1:], base.rhs[1:]) and np.array_equal(one.rows, base.rows)
    assert (capped.rhs >= base.rhs).all()
    np.testing.assert_allclose(capped.rhs, np.maximum(base.rhs, limit), rtol=1e-12)
    # Half a step along each row: no motion of the step ball is excluded by a row alone beyond it.
    assert (capped.rhs <= np.maximum(base.rhs, scene.d_max * block)).all()


def test_the_first_step_is_uncorrected_and_later_commands_keep_the_exact_constraints():
    scene, observations = rollout_states("cloth", "passing_single_pole")
    on = controllers.make("dirigid")
    off = controllers.make("dirigid", pair_observe=0.0)
    on.reset(scene)
    off.reset(scene)
    assert np.array_equal(on(observations[0]), off(observations[0]))  # nothing observed yet
    for obs in observations[1:]:
        dq = on(obs)
        _, cons, sent = on._debug
        assert sent is dq and cons.violation(dq).max() <= 1e-9


def test_relaxed_sets_keep_each_row_with_its_pair():
    scene, observations = rollout_states("cloth", "passing_single_pole")
    stretch = _rows(scene, dict(observations[3], stretch_ratio=np.float64(scene.gamma_s + 0.05)))
    grown = dataclasses.replace(stretch, rhs=np.abs(stretch.rhs) + 1e-4)
    cons = build_constraints(scene, observations[3], 0.023, 0.4, stretching=PARAMS)
    cons = dataclasses.replace(cons, stretch=grown)
    for _, relaxed in cons.relaxations():
        st = relaxed.stretch
        if isinstance(st, StretchRows) and st.pairs is not None:
            assert len(st.pairs) == len(st.rhs) == len(st.kind)


def test_the_compiled_motion_and_lengths_are_the_numpy_formulas():
    from controllers.observer_kernels import gripper_motion, pair_lengths

    rng = np.random.default_rng(3)
    for _ in range(50):
        g = int(rng.integers(1, 4))
        q0, q1 = rng.normal(size=(g, 4)), rng.normal(size=(g, 4))
        p0, p1 = rng.normal(size=(g, 3)), rng.normal(size=(g, 3))
        expected = np.hstack([p1 - p0, world_rotation_between(q0, q1)]).ravel()
        np.testing.assert_allclose(gripper_motion(p0, q0, p1, q1), expected, rtol=1e-13, atol=1e-15)
        points = rng.normal(size=(20, 3))
        pairs = np.sort(rng.choice(20, size=(7, 2), replace=True), axis=1).astype(np.int64)
        lengths = vector_norms(points[pairs[:, 1]] - points[pairs[:, 0]], axis=1)
        np.testing.assert_array_equal(pair_lengths(points, pairs), lengths)  # the same sum, bit for bit
