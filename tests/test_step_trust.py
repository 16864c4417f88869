"""The trust region on the step bound (controllers/step_trust.py): it shrinks when a step raised the
task error, grows back after calm steps, and the controllers keep the shrunk bound."""

from __future__ import annotations

import numpy as np
import pytest

import controllers
import dirigid_suite
from controllers.step_trust import StepTrust
from dirigid_suite.step_bound import StepBound


def _feed(trust: StepTrust, errors) -> list[float]:
    return [trust.update({"task_error": e}) for e in errors]


def test_a_rise_shrinks_one_level_and_calm_steps_grow_it_back():
    trust = StepTrust(shrink=0.5, levels=3, patience=2)
    assert _feed(trust, [10.0, 11.0]) == [1.0, 0.5]  # the first observation has nothing to judge
    assert _feed(trust, [12.0, 13.0, 14.0]) == [0.25, 0.125, 0.125]  # the floor: 0.5 ** 3
    assert _feed(trust, [13.0, 12.0]) == [0.125, 0.25]  # two calm steps: one level back
    assert _feed(trust, [12.0, 12.5]) == [0.25, 0.125]  # equal is calm; a rise resets the count


def test_rises_at_the_floor_give_the_whole_bound_back():
    trust = StepTrust(shrink=0.5, levels=2, patience=3)
    assert _feed(trust, [10.0, 11.0, 12.0]) == [1.0, 0.5, 0.25]  # at the floor
    # Still rising with the smallest step: the step's length is not the cause; after patience such
    # rises the whole bound again, and a calm step in between starts the count anew.
    assert _feed(trust, [13.0, 14.0, 13.5, 14.5, 15.5]) == [0.25, 0.25, 0.25, 0.25, 0.25]
    assert _feed(trust, [16.5]) == [1.0]
    assert trust.floor_rises == 0 and _feed(trust, [17.5]) == [0.5]  # a rise above the floor shrinks again
    trust.reset()
    assert trust.floor_rises == 0 and trust.level == 0


def test_a_rise_counts_only_when_asked():
    trust = StepTrust(shrink=0.5, levels=3, patience=2)
    # dirigid asks only while the object is taut: a slack object's rises are calm steps.
    assert [trust.update({"task_error": e}, count_rise=False) for e in (1.0, 2.0, 3.0)] == [1.0, 1.0, 1.0]
    assert trust.update({"task_error": 4.0}, count_rise=True) == 0.5
    assert [trust.update({"task_error": e}, count_rise=False) for e in (5.0, 6.0)] == [0.5, 1.0]


def test_off_without_shrink_or_task_error_and_reset_forgets():
    off = StepTrust(shrink=1.0, levels=3, patience=1)
    assert _feed(off, [1.0, 2.0, 3.0]) == [1.0, 1.0, 1.0]
    trust = StepTrust(shrink=0.5, levels=3, patience=1)
    _feed(trust, [1.0, 2.0])
    assert trust.update({}) == 0.5  # a user's own observation without a task error: level kept
    trust.reset()
    assert trust.scale == 1.0 and trust.update({"task_error": 5.0}) == 1.0


def test_the_bound_scales_translation_and_rotation_alike():
    step = StepBound(0.01, max_rotation=0.03)
    trust = StepTrust(shrink=0.5, levels=3, patience=1)
    assert trust.bound(step) is step
    _feed(trust, [1.0, 2.0, 3.0])
    small = trust.bound(step)
    assert small.d_max == pytest.approx(0.0025) and small.max_rotation == pytest.approx(0.0075)
    assert small.rotation_weight == step.rotation_weight


@pytest.mark.parametrize("name", ["dirigid", "dirigid_pgd"])
def test_after_rises_the_command_keeps_the_shrunk_bound(name):
    env = dirigid_suite.load("rope", "wrapping_cylinder", task_kwargs={"random": 0})
    obs = env.reset().observation
    ctrl = controllers.make(name, trust_shrink=0.5, trust_levels=2)
    ctrl.reset(env.task.scene)
    step = env.task.scene.step_bound
    full = np.linalg.norm(step.scale * ctrl(obs).reshape(-1, 6), axis=1).max()
    assert full > 0.9 * step.d_max  # far from the goal: a whole step
    # The same state seen twice with a higher task error: while slack (at rest) the bound stays ...
    for rise in (1.0, 2.0):
        dq = ctrl(dict(obs, task_error=np.float64(obs["task_error"] + rise)))
    assert step.norms(dq).max() > 0.9 * step.d_max
    # ... and while taut (gamma over gamma_s - path_margin) each rise takes it one level down.
    taut = np.float64(env.task.scene.gamma_s)
    for rise in (3.0, 4.0):
        dq = ctrl(dict(obs, task_error=np.float64(obs["task_error"] + rise), stretch_ratio=taut))
    assert step.norms(dq).max() <= 0.25 * step.d_max + 1e-9
    assert step.rotations(dq).max() <= 0.25 * step.max_rotation + 1e-9
    assert step.norms(dq).max() > 0.2 * step.d_max  # it still moves as far as the trust allows


def test_a_rise_within_the_tolerance_is_calm():
    trust = StepTrust(shrink=0.5, levels=3, patience=1, tolerance=1e-3)
    assert _feed(trust, [100.0, 100.05]) == [1.0, 1.0]  # the object settling: 5e-4 of the error
    assert _feed(trust, [100.2]) == [0.5]
