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

PARAMS = StretchRowParams()


def _rows(scene, obs, offsets=None):
    cons = build_constraints(scene, obs, 0.023, 0.4, stretching=PARAMS, pair_offsets=offsets)
    return cons.stretch


def test_offsets_are_the_observed_minus_the_predicted_lengthening():
    scene, observations = rollout_states("cloth", "passing_single_pole")
    rng = np.random.default_rng(0)
    obs0, obs1 = observations[2], observations[3]
    stretch = _rows(scene, obs0)
    pairs = stretch.pairs[[k == "pair" for k in stretch.kind]]
    assert (stretch.pairs[[k == "path" for k in stretch.kind]] == -1).all() and len(pairs)
    dq = rng.normal(size=6 * scene.num_grippers) * 1e-3
    observer = PairObserver(0.5, scene.num_points)
    observer.record(stretch, obs0["points"], dq)
    got = observer.offsets(obs1["points"])
    p0, p1 = np.asarray(obs0["points"]), np.asarray(obs1["points"])
    rows = stretch.rows[[k == "pair" for k in stretch.kind]]
    n = scene.num_points
    expected = {}
    for (i, j), a in zip(pairs, rows, strict=True):
        observed = np.linalg.norm(p1[j] - p1[i]) - np.linalg.norm(p0[j] - p0[i])
        error = observed - (-a @ dq)
        if error > 0:
            expected[int(i) * n + int(j)] = 0.5 * error
    assert got.keys() == expected.keys() and len(got)
    for k, v in expected.items():
        assert got[k] == pytest.approx(v, rel=1e-12, abs=1e-18)
    # Off: nothing is remembered, nothing corrected.
    off = PairObserver(0.0, scene.num_points)
    off.record(stretch, obs0["points"], dq)
    assert off.offsets(obs1["points"]) is None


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
