"""Short episodes of :mod:`dirigid_suite.experiments.model_error` (the Fig. 4/5 measurement)."""

from __future__ import annotations

import functools

import numpy as np
import pytest

import controllers
import dirigid_suite
from controllers import ControllerInfo
from dirigid_suite import rope
from dirigid_suite.experiments.model_error import model_errors, paper_models, predict_all, rms

STEPS = 20


@functools.cache
def _env(domain: str):
    return dirigid_suite.load(domain, "pull_turn", task_kwargs={"random": 0})


class Wrapper:
    """``inner`` as it is: its phase, its info, its commands (subclasses change one thing)."""

    def __init__(self, inner):
        self.inner = inner

    @property
    def phase(self) -> str:
        return self.inner.phase

    @property
    def last_info(self) -> ControllerInfo:
        return self.inner.last_info

    def reset(self, scene) -> None:
        self.inner.reset(scene)

    def __call__(self, observation: dict) -> np.ndarray:
        return self.inner(observation)


class RecordingController(Wrapper):
    """Keeps every observation the controller was given (the states before each step)."""

    def reset(self, scene) -> None:
        super().reset(scene)
        self.seen: list[dict] = []

    def __call__(self, observation: dict) -> np.ndarray:
        self.seen.append({k: np.array(v, copy=True) for k, v in observation.items()})
        return super().__call__(observation)


class ZeroWithPhase:
    """Sends no motion; labels every step ``"still"``."""

    phase = "still"
    last_info = ControllerInfo()

    def reset(self, scene) -> None:
        self.size = scene.action_size

    def __call__(self, observation: dict) -> np.ndarray:
        return np.zeros(self.size)


class SkipAhead(Wrapper):
    """A scripted controller whose script starts ``offset`` steps in (the object does not move
    during the skipped steps: the test only needs the labels)."""

    def __init__(self, inner, offset: int):
        super().__init__(inner)
        self.offset = offset

    def reset(self, scene) -> None:
        super().reset(scene)
        for _ in range(self.offset):
            self.inner({})


def test_rms_is_root_mean_square_of_point_norms():
    v = np.array([[3.0, 4.0, 0.0], [0.0, 0.0, 0.0]])
    assert rms(v) == pytest.approx(np.sqrt(25.0 / 2))
    assert rms(np.zeros((5, 3))) == 0.0


@pytest.mark.parametrize("domain", ["rope", pytest.param("cloth", marks=pytest.mark.slow)])
def test_errors_are_finite_non_negative_and_shaped(domain):
    env = _env(domain)
    trace = model_errors(env, controllers.make("scripted"), paper_models(env.task.scene), steps=STEPS)
    assert trace.steps == STEPS and trace.kind == domain
    assert set(trace.errors) == {"directional", "diminishing"}
    for err in (*trace.errors.values(), trace.simulated_rms):
        assert err.shape == (STEPS,)
        assert np.all(np.isfinite(err)) and np.all(err >= 0)
    assert trace.commands.shape == (STEPS, env.task.scene.action_size)
    np.testing.assert_allclose(trace.times, 0.01 * np.arange(1, STEPS + 1))


def test_simulated_displacement_is_the_difference_of_point_observations():
    env = _env("rope")
    rec = RecordingController(controllers.make("scripted"))
    trace = model_errors(env, rec, paper_models(env.task.scene), steps=STEPS)
    points = np.array([o["points"] for o in rec.seen] + [env.task.get_observation(env.physics)["points"]])
    simulated = np.diff(points, axis=0)
    expected = np.sqrt(np.mean(np.sum(simulated**2, axis=2), axis=1))
    np.testing.assert_allclose(trace.simulated_rms, expected, rtol=1e-12, atol=1e-15)
    # Each model's error is its prediction at the recorded state minus exactly this difference.
    models = paper_models(env.task.scene)
    for k in range(STEPS):
        predicted = predict_all(models, env.task.scene, rec.seen[k], trace.commands[k])
        for name, dp in predicted.items():
            d = dp - simulated[k]
            assert trace.errors[name][k] == pytest.approx(np.sqrt(np.mean(np.sum(d * d, axis=1))), rel=1e-12)


def test_commands_are_the_executed_clipped_ones():
    # A rotation bound below the script's turn (0.05 rad per step), so that the turn is clipped.
    env = dirigid_suite.load_scene(rope.pull_turn().replace(max_rotation=0.02), random=0)
    scene = env.task.scene
    # Two steps of pull, then into the turn, whose 0.05 rad per step exceeds the bound and is clipped.
    ctrl = SkipAhead(controllers.make("scripted"), scene.script[0].steps - 2)
    trace = model_errors(env, ctrl, paper_models(scene), steps=4)
    requested = np.linalg.norm(trace.requested.reshape(4, -1, 6)[..., 3:], axis=2)
    assert np.all(requested[2:] > scene.max_rotation)  # the turn asks for more than the bound ...
    turned = np.linalg.norm(trace.commands.reshape(trace.steps, -1, 6)[..., 3:], axis=2)
    np.testing.assert_allclose(turned[2:], scene.max_rotation, rtol=1e-12)  # ... and executes the bound
    np.testing.assert_array_equal(trace.commands[:2], trace.requested[:2])
    for k in range(trace.steps):
        np.testing.assert_allclose(trace.commands[k], env.task.validate_action(trace.requested[k]))


@pytest.mark.parametrize("domain", ["rope", pytest.param("cloth", marks=pytest.mark.slow)])
def test_zero_command_predicts_no_motion_so_error_is_the_simulated_rms(domain):
    env = _env(domain)
    scene = env.task.scene
    trace = model_errors(env, ZeroWithPhase(), paper_models(scene), steps=10)
    assert not trace.commands.any()
    for err in trace.errors.values():
        np.testing.assert_allclose(err, trace.simulated_rms, rtol=1e-12, atol=1e-15)
    assert trace.phases == ("still",) * 10
    obs = env.task.get_observation(env.physics)
    for name, dp in predict_all(paper_models(scene), scene, obs, np.zeros(scene.action_size)).items():
        assert not dp.any(), name


def test_phase_labels_follow_the_script():
    env = _env("rope")
    scene = env.task.scene
    pull, turn = scene.script[0].steps, scene.script[1].steps
    # The script from 10 steps before the end of the pull: the change of label is in range.
    steps = 30
    offset = pull - 10
    ctrl = controllers.make("scripted")
    labels = [seg.label for seg in scene.script for _ in range(seg.steps)]
    trace = model_errors(env, SkipAhead(ctrl, offset), paper_models(scene), steps=steps)
    assert trace.phases == tuple(labels[offset : offset + steps])
    assert [s[0] for s in trace.phase_segments()] == ["pull", "turn"]
    assert trace.phase_segments()[0] == ("pull", 0, 10)
    means = trace.phase_means()
    assert list(means) == ["pull", "turn"]
    assert means["pull"]["steps"] == 10 and means["turn"]["steps"] == min(turn, steps - 10)
    for row in means.values():
        assert row["directional"] >= 0 and row["diminishing"] >= 0
