"""Scenes built as a user would (dirigid_suite/extra_scenes.py): they load, start at rest and clear of
obstacles, and the study runner summarises an episode on them."""

from __future__ import annotations

import numpy as np
import pytest

import controllers
import dirigid_suite
from dirigid_suite.experiments.extra_scenes import EXTRA_SCENES
from dirigid_suite.experiments.stretching_study import Episode, reversals, run
from dirigid_suite.step_bound import StepBound


@pytest.mark.parametrize("name", sorted(EXTRA_SCENES))
def test_extra_scene_starts_at_rest_and_clear(name):
    env = dirigid_suite.load_scene(EXTRA_SCENES[name](), random=0)
    obs = env.reset().observation
    assert 1.0 <= float(obs["stretch_ratio"]) <= 1.02
    assert float(obs["max_penetration"]) < 0.003
    assert float(obs["task_error"]) > env.task.scene.success_threshold  # something to do
    assert np.all(obs["gripper_obstacle_distance"] > 0)


def test_study_episode_summary_counts_what_happened():
    rec = run(Episode("extra.rope_diagonal_drag", "dirigid", "dirigid", (), 0, steps=15))
    assert rec["steps"] == 15 and not rec["torn"]
    assert rec["final_error"] < rec["start_error"]
    assert rec["max_gamma"] >= 1.0 and 0.0 <= rec["reversal_share"] <= 1.0


def test_reversals_count_full_steps_that_turn_back():
    step = StepBound(0.01)
    forth = np.array([[0.01, 0, 0, 0, 0, 0]])
    commands = np.stack([forth, -forth, forth, 0.1 * forth])  # (T, G, 6): two reversals at full step
    assert reversals(commands, step) == pytest.approx(2 / 3)


def test_reversal_damper_halves_full_steps_that_turn_back_and_keeps_the_set():
    from controllers.constraints import ConstraintSet
    from controllers.reversal import ReversalDamper

    cons = ConstraintSet.step_only(1, StepBound(0.01))
    damper = ReversalDamper(0.5)
    forth = np.array([0.01, 0, 0, 0, 0, 0])
    assert np.allclose(damper(forth, cons), forth)
    back = damper(-forth, cons)  # turned back at full step: half a step
    assert np.allclose(back, -0.5 * forth) and cons.feasible(back)
    assert np.allclose(damper(forth, cons), 0.25 * forth)  # and again
    assert np.allclose(ReversalDamper(1.0)(-forth, cons), -forth)  # off


def test_a_damper_proposal_changes_nothing_until_committed():
    from controllers.constraints import ConstraintSet
    from controllers.reversal import ReversalDamper

    cons = ConstraintSet.step_only(1, StepBound(0.01))
    forth = np.array([0.01, 0, 0, 0, 0, 0])
    damper, twin = ReversalDamper(0.5), ReversalDamper(0.5)
    damper(forth, cons), twin(forth, cons)
    for _ in range(3):  # proposals for other commands leave the damper as it was
        out, scale = damper.propose(-forth, cons)
        assert np.allclose(out, -0.5 * forth) and scale == 0.5 and damper.scale == 1.0
        assert damper.propose(0.1 * forth, cons)[0] is not None and np.array_equal(damper.previous, forth)
    damper.commit(out, scale)
    assert np.array_equal(twin(-forth, cons), out) and (twin.scale, twin.previous.tolist()) == (0.5, out.tolist())
    assert damper.propose(0.3 * forth, cons)[0] is not None
    undamped = 0.003 * np.array([0, 1.0, 0, 0, 0, 0])
    assert ReversalDamper(1.0).propose(undamped, cons)[0] is undamped  # not damped: the same object


def test_reversal_damper_counts_reversals_only_while_the_object_is_taut():
    from controllers.constraints import ConstraintSet
    from controllers.reversal import ReversalDamper

    cons = ConstraintSet.step_only(1, StepBound(0.01))
    damper = ReversalDamper(0.5)
    forth = np.array([0.01, 0, 0, 0, 0, 0])
    for k in range(4):  # a slack object: full-step reversals pass unchanged
        sign = 1 if k % 2 == 0 else -1
        assert np.allclose(damper(sign * forth, cons, taut=False), sign * forth)
    assert np.allclose(damper(forth, cons, taut=True), 0.5 * forth)  # taut: the same reversal halves


def test_dirigid_damps_only_while_gamma_is_over_the_path_rows_threshold():
    scene = dirigid_suite.load("rope", "wrapping_cylinder").task.scene
    cfg = controllers.make("dirigid").config
    threshold = scene.gamma_s - cfg.path_margin
    assert cfg.taut(scene, {"stretch_ratio": threshold + 1e-6})
    assert not cfg.taut(scene, {"stretch_ratio": threshold})
