"""Tests of the Rerun recording: recordings are read back from the ``.rrd`` files."""

from __future__ import annotations

import dataclasses
import json
import math
import subprocess
import sys
import types

import numpy as np
import pytest
import rerun

import controllers
import dirigid_suite
from controllers.base import Controller, ControllerInfo
from dirigid_suite import recording
from dirigid_suite.geometry import Obstacle
from dirigid_suite.recording import record_episode

STEPS = 6


def _env(domain="rope", task="pull_turn", seed=0):
    return dirigid_suite.load(domain, task, task_kwargs={"random": seed})


def _record(path, controller="scripted", steps=STEPS, **kwargs):
    env = _env()
    ctrl = controllers.make(controller) if isinstance(controller, str) else controller
    result = record_episode(str(path), env, ctrl, steps=steps, **kwargs)
    return env, result


def _canonical(value):
    """Decoded contents with NaN made comparable (NaN != NaN)."""
    if isinstance(value, dict):
        return {k: _canonical(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_canonical(v) for v in value]
    if isinstance(value, float) and math.isnan(value):
        return "nan"
    return value


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    path = tmp_path_factory.mktemp("rec") / "rollout.rrd"
    env, result = _record(path)
    return env, result, recording.read_recording(path), path


def test_every_step_has_points_edges_poses_and_metrics(recorded):
    env, result, data, _ = recorded
    all_steps = set(range(result.steps + 1))
    assert set(data["/object/points"]["Points3D:positions"]) == all_steps
    assert set(data["/object/edges"]["LineStrips3D:strips"]) == all_steps
    assert set(data["/desired/delta"]["Arrows3D:vectors"]) == all_steps
    for g in env.task.scene.spec.grippers:
        assert set(data[f"/grippers/{g.name}"]["Transform3D:translation"]) == all_steps
        assert set(data[f"/grippers/{g.name}"]["Transform3D:quaternion"]) == all_steps
        assert set(data[f"/metrics/min_obstacle_distance/{g.name}"]["Scalars:scalars"]) == all_steps
    for name in recording.STATE_METRICS:
        assert set(data[f"/metrics/{name}"]["Scalars:scalars"]) == all_steps, name
    for name in recording.CONTROL_METRICS:  # the reset (step 0) has no command
        assert set(data[f"/metrics/{name}"]["Scalars:scalars"]) == all_steps - {0}, name
    assert set(data["/command"]["Arrows3D:vectors"]) == all_steps - {0}


def test_recorded_values_match_the_episode(recorded):
    env, result, data, _ = recorded
    scene = env.task.scene
    last = env.task.get_observation(env.physics)
    points = np.asarray(data["/object/points"]["Points3D:positions"][result.steps])
    np.testing.assert_allclose(points, last["points"], atol=1e-6)  # float32 in the file
    strips = data["/object/edges"]["LineStrips3D:strips"][result.steps]
    assert len(strips) == len(scene.edges)
    np.testing.assert_allclose(strips[0], last["points"][scene.edges[0]], atol=1e-6)
    stretch = [data["/metrics/stretch_ratio"]["Scalars:scalars"][k] for k in range(1, result.steps + 1)]
    np.testing.assert_allclose(stretch, result.metrics["stretch_ratio"])
    control = [data["/metrics/control_error"]["Scalars:scalars"][k] for k in range(1, result.steps + 1)]
    np.testing.assert_allclose(control, result.metrics["control_error"])
    q = data[f"/grippers/{scene.spec.grippers[0].name}"]["Transform3D:quaternion"][result.steps]
    w, x, y, z = last["gripper_quat"][0]
    np.testing.assert_allclose(q, [x, y, z, w], atol=1e-6)  # Rerun stores xyzw
    assert isinstance(stretch[0], float)  # a metric decodes to its value, not a one-element list


def test_static_scene_config_and_timelines(recorded):
    env, _, data, path = recorded
    for obstacle in env.task.scene.obstacles:
        assert f"/scene/obstacles/{obstacle.name}" in data
    config = json.loads(data["/config"]["TextDocument:text"][None])
    assert config["task"] == "rope.pull_turn" and config["controller"] == "scripted"
    assert config["controller_config"] == {"repeat": False}
    assert config["task_config"]["gripper"] == "floating"
    for chunk in rerun.chunk.RrdReader(str(path)).stream():
        # Only the rollout's own clocks: no wall-clock ``log_time`` nor ``log_tick``.
        assert set(chunk.timeline_names) <= {"step", "sim_time"}, chunk.entity_path
    times = {c.entity_path: c for c in rerun.chunk.RrdReader(str(path)).stream() if not c.is_static}
    assert set(times["/object/points"].timeline_names) == {"step", "sim_time"}


def test_blueprint_is_embedded(recorded):
    *_, path = recorded
    reader = rerun.chunk.RrdReader(str(path))
    assert recording.blueprint_count(path) == 1
    blueprint = reader.blueprints()[0]
    assert blueprint.application_id == recording.APPLICATION_ID
    assert any(True for _ in reader.stream(store=blueprint))


class _RaisesAt(Controller):
    """Sends no motion, then raises on call number ``at`` (0-based)."""

    @dataclasses.dataclass(frozen=True)
    class Config:
        at: int = 3

    def reset(self, scene):
        super().reset(scene)
        self.calls = 0

    def act(self, observation):
        if self.calls == self.config.at:
            raise RuntimeError("controller failure")
        self.calls += 1
        return np.zeros(self.scene.action_size)


def test_a_run_that_raises_leaves_a_readable_file(tmp_path):
    path = tmp_path / "raised.rrd"
    with pytest.raises(RuntimeError, match="controller failure"):
        _record(path, controller=_RaisesAt(), steps=10)
    data = recording.read_recording(path)
    assert set(data["/object/points"]["Points3D:positions"]) == {0, 1, 2, 3}
    assert set(data["/metrics/task_error"]["Scalars:scalars"]) == {0, 1, 2, 3}
    assert recording.blueprint_count(path) == 1


def test_an_interrupted_run_leaves_a_readable_file(tmp_path):
    path = tmp_path / "interrupted.rrd"

    done = []

    def interrupt(before, action, after, info):
        done.append(1)
        if len(done) == 4:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        _record(path, steps=10, observers=(interrupt,))
    data = recording.read_recording(path)
    assert set(data["/object/points"]["Points3D:positions"]) == {0, 1, 2, 3, 4}
    assert set(data["/metrics/stretch_ratio"]["Scalars:scalars"]) == {0, 1, 2, 3, 4}


def test_the_same_rollout_gives_the_same_recording(tmp_path, recorded):
    *_, first = recorded
    second = tmp_path / "again.rrd"
    _record(second)
    ids = [rerun.chunk.RrdReader(str(p)).recordings()[0].recording_id for p in (first, second)]
    assert ids[0] == ids[1]
    # Rerun draws row and chunk ids itself (time-based), so the bytes differ: compare the contents.
    assert _canonical(recording.read_recording(first)) == _canonical(recording.read_recording(second))


def test_recording_ids_differ_between_seeds_and_controllers():
    a = recording.recording_id(recording.resolved_config(_env(seed=0), controllers.make("zero")),
                               recording.random_digest(_env(seed=0).task))
    b = recording.recording_id(recording.resolved_config(_env(seed=0), controllers.make("zero")),
                               recording.random_digest(_env(seed=1).task))
    c = recording.recording_id(recording.resolved_config(_env(seed=0), controllers.make("scripted")),
                               recording.random_digest(_env(seed=0).task))
    assert len({a, b, c}) == 3


class _Debugging(Controller):
    """Reports a prediction, a cone and a collision normal on its first two calls only."""

    @dataclasses.dataclass(frozen=True)
    class Config:
        pass

    def reset(self, scene):
        super().reset(scene)
        self.calls = 0
        self.debug = {}

    @property
    def last_debug(self) -> dict:
        return self.debug

    def act(self, observation):
        self.calls += 1
        p = observation["points"]
        if self.calls <= 2:
            self.debug = {
                "predicted_delta": np.zeros_like(p),
                "cones": [(p[0], np.array([1.0, 0.0, 0.0]), 0.9)],
                "collision_normals": [(observation["gripper_pos"][0], np.array([0.0, 0.0, 1.0]))],
            }
        else:
            self.debug = {}
        self.last_info = ControllerInfo(active_constraints=("stretch_0",) if self.calls <= 2 else ())
        return np.zeros(self.scene.action_size)


def test_controller_debug_entities_are_logged_and_cleared(tmp_path):
    path = tmp_path / "debug.rrd"
    _record(path, controller=_Debugging(), steps=4)
    data = recording.read_recording(path)
    assert set(data["/predicted/delta"]["Arrows3D:vectors"]) == {1, 2}
    assert set(data["/constraints/cones"]["LineStrips3D:strips"]) == {1, 2}
    assert set(data["/constraints/collision_normals"]["Arrows3D:vectors"]) == {1, 2}
    assert set(data["/metrics/model_error"]["Scalars:scalars"]) == {1, 2}
    # Cleared when no longer reported (a Clear writes the ClearIsRecursive component).
    assert 3 in data["/predicted/delta"]["Clear:is_recursive"]
    actives = [data["/metrics/active_constraints"]["Scalars:scalars"][k] for k in (1, 2, 3, 4)]
    assert actives == [1, 1, 0, 0]
    assert set(data["/controller/status"]["TextLog:text"]) == {1, 3}  # only when it changes


def test_every_obstacle_kind_is_drawn(tmp_path):
    env = _env()
    kinds = (
        Obstacle("floor", "halfspace", (0.0, 0.0, 0.0)),
        Obstacle("box", "box", (0.0, 0.0, 0.5), (0.1, 0.2, 0.3)),
        Obstacle("cyl", "cylinder", (0.5, 0.0, 0.5), (0.05, 0.2), quat=(0.7071, 0.7071, 0.0, 0.0)),
        Obstacle("cap", "capsule", (0.0, 0.5, 0.5), (0.03, 0.1)),
        Obstacle("ball", "sphere", (0.5, 0.5, 0.5), (0.1,)),
    )
    scene = dataclasses.replace(env.task.scene, obstacles=kinds)
    fake = types.SimpleNamespace(task=types.SimpleNamespace(scene=scene, config=env.task.config, random=None))
    path = tmp_path / "kinds.rrd"
    with recording.Recorder(path, fake) as rec:
        rec.close()  # closing twice (here and on exit) is harmless
    data = recording.read_recording(path)
    assert "Boxes3D:half_sizes" in data["/scene/obstacles/floor"]
    assert "Boxes3D:half_sizes" in data["/scene/obstacles/box"]
    assert "Cylinders3D:lengths" in data["/scene/obstacles/cyl"]
    cap = data["/scene/obstacles/cap"]
    assert cap["Capsules3D:lengths"][None] == [pytest.approx(0.2)]
    np.testing.assert_allclose(cap["Capsules3D:translations"][None], [[0.0, 0.5, 0.4]], atol=1e-6)
    assert "Ellipsoids3D:half_sizes" in data["/scene/obstacles/ball"]
    with pytest.raises(RuntimeError, match="closed"):
        rec.log_step(0, env.reset().observation)


def test_importing_the_package_does_not_import_rerun():
    code = (
        "import sys, dirigid_suite, controllers, dirigid_suite.cli, dirigid_suite.rollout; "
        "assert 'rerun' not in sys.modules, 'rerun imported'"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def test_arm_mode_records_link_clearance_and_tracking(tmp_path):
    env = dirigid_suite.load("rope", "pull_turn", task_kwargs={"random": 0, "gripper": "iiwa"})
    path = tmp_path / "arm.rrd"
    record_episode(str(path), env, controllers.make("scripted"), steps=3)
    data = recording.read_recording(path)
    name = env.task.scene.spec.grippers[0].name
    assert set(data[f"/metrics/min_link_obstacle_distance/{name}"]["Scalars:scalars"]) == {0, 1, 2, 3}
    assert set(data[f"/metrics/tracking_error/{name}"]["Scalars:scalars"]) == {0, 1, 2, 3}
    assert set(data[f"/arms/{name}/link_points"]["Points3D:positions"]) == {0, 1, 2, 3}
