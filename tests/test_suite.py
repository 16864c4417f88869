"""Registry-driven tests of every task (in the manner of dm_control/suite/suite_test.py)."""

from __future__ import annotations

import functools

import mujoco
import numpy as np
import pytest
from dm_control import mujoco as dm_mujoco
from dm_control.rl import control

import dirigid_suite
from dirigid_suite import cloth, rope
from dirigid_suite.loading import time_limit_seconds
from dirigid_suite.mjcf_builder import build_mjcf
from dirigid_suite.task import DeformableTask

TASK_IDS = [f"{d}.{t}" for d, t in dirigid_suite.ALL_TASKS]


@functools.cache
def _env(domain: str, task: str, seed: int = 0):
    return dirigid_suite.load(domain, task, task_kwargs={"random": seed})


@pytest.fixture(params=dirigid_suite.ALL_TASKS, ids=TASK_IDS)
def env(request):
    return _env(*request.param)


def _state(env) -> np.ndarray:
    d = env.physics.data.ptr
    return np.concatenate([d.qpos, d.qvel, d.mocap_pos.ravel(), d.mocap_quat.ravel(), [d.time]])


def test_registry_lists_six_tasks():
    assert len(dirigid_suite.ALL_TASKS) == 6
    assert set(dirigid_suite.TASKS_BY_DOMAIN) == {"rope", "cloth"}


def test_tagged_subsets_are_the_domains_tags_in_registration_order():
    domains = {"rope": rope, "cloth": cloth}
    assert set(dirigid_suite.TASKS_BY_TAG) == {"control", "stretching", "task_performance", "model_accuracy"}
    for tag, tasks in dirigid_suite.TASKS_BY_TAG.items():
        assert tasks == tuple((d, t) for d, t in dirigid_suite.ALL_TASKS if t in domains[d].SUITE.tagged(tag))
    assert dirigid_suite.CONTROL is dirigid_suite.TASKS_BY_TAG["control"]
    goal_tasks = tuple(t for t in dirigid_suite.ALL_TASKS if dirigid_suite.scene_spec(*t).goal.kind != "none")
    assert dirigid_suite.CONTROL == goal_tasks
    assert dirigid_suite.MODEL_ACCURACY == (("rope", "pull_turn"), ("cloth", "pull_turn"))
    assert set(dirigid_suite.STRETCHING) | set(dirigid_suite.TASK_PERFORMANCE) == set(dirigid_suite.CONTROL)


def test_the_environment_is_dm_controls(env):
    assert isinstance(env, control.Environment)
    assert env.control_timestep() == pytest.approx(env.task.spec.control_dt, rel=1e-12)


def test_an_episode_truncates_after_exactly_time_limit_steps():
    zero = np.zeros(6)
    for steps in (1, 3, 7):
        env = dirigid_suite.load("rope", "pull_turn", task_kwargs={"random": 0, "time_limit_steps": steps})
        env.reset()
        for k in range(steps):
            ts = env.step(zero)
            assert ts.last() == (k == steps - 1), (steps, k)
        assert ts.discount == 1.0  # truncated, not terminated
        assert env.step(zero).first()


@pytest.mark.parametrize("task", dirigid_suite.ALL_TASKS, ids=TASK_IDS)
def test_every_episode_length_is_whole_steps_in_dm_controls_arithmetic(task):
    """dm_control ends an episode at the first step count >= time_limit / period: for every length up
    to the registered one (and beyond), the quotient must lie in (steps - 1, steps]."""
    spec = dirigid_suite.scene_spec(*task)
    timestep = dm_mujoco.Physics.from_xml_string(build_mjcf(spec)).timestep()
    period = timestep * control.compute_n_steps(spec.control_dt, timestep)
    for steps in range(1, 2 * spec.time_limit_steps + 1):
        quotient = time_limit_seconds(steps, period) / period
        assert steps - 1 < quotient <= steps, (steps, quotient)


def test_environment_options():
    def load(**environment_kwargs):
        return dirigid_suite.load("rope", "pull_turn", task_kwargs={"random": 0},
                                  environment_kwargs=environment_kwargs)

    for fixed in ({"control_timestep": 0.02}, {"n_sub_steps": 2}, {"legacy_step": False}):
        with pytest.raises(ValueError, match=r"the control period is the scene's SceneSpec.control_dt \(0.01 s\)"):
            load(**fixed)
    with pytest.raises(ValueError, match=r"unknown environment option\(s\) \['frame_skip'\]; valid"):
        load(frame_skip=2)
    with pytest.raises(ValueError, match="positive finite number of seconds"):
        load(time_limit=float("inf"))
    with pytest.raises(ValueError, match="episode length once"):
        dirigid_suite.load("rope", "pull_turn", task_kwargs={"time_limit_steps": 3},
                           environment_kwargs={"time_limit": 0.03})
    env = load(time_limit=0.03, flat_observation=True)  # seconds, as in dm_control: 3 steps
    assert env.task.time_limit_steps == 3
    ts = env.reset()
    sizes = sum(int(np.prod(s.shape)) for s in env.observation_spec().values())
    assert list(ts.observation) == ["observations"] and ts.observation["observations"].shape == (sizes,)
    assert [env.step(np.zeros(6)).last() for _ in range(3)] == [False, False, True]


def test_the_task_needs_the_substep_physics():
    spec = dirigid_suite.scene_spec("rope", "pull_turn")
    with pytest.raises(TypeError, match="SubstepPhysics"):
        DeformableTask(spec).bind(dm_mujoco.Physics.from_xml_string(build_mjcf(spec)))


def test_observations_match_specs_and_are_finite(env):
    ts = env.reset()
    spec = env.observation_spec()
    assert set(ts.observation) == set(spec)
    for name, array_spec in spec.items():
        value = ts.observation[name]
        array_spec.validate(value)
        assert np.all(np.isfinite(value)), name
    assert env.action_spec().shape == (6 * env.task.scene.num_grippers,)


def test_observations_are_copies(env):
    ts = env.reset()
    ts.observation["points"][:] = 123.0
    assert not np.allclose(env.task.get_observation(env.physics)["points"], 123.0)


def test_scene_static_data(env):
    scene = env.task.scene
    p = scene.num_points
    assert scene.rest_geodesic.shape == (p, p)
    np.testing.assert_allclose(scene.rest_geodesic, scene.rest_geodesic.T)
    assert len(scene.grasped) == scene.num_grippers
    assert scene.edges.shape[1] == 2 and scene.tear_strain > 1 and scene.gamma_s > 1
    assert bool(scene.script) == (scene.spec.goal.kind == "none")


def test_reset_is_at_rest_and_unstretched(env):
    ts = env.reset()
    gamma = float(ts.observation["stretch_ratio"])
    # The edge constraints are stiff but soft: pushed by the random start offset, a rope lying on
    # the table may rest a hair compressed (gamma 0.9999).
    assert 0.995 <= gamma <= 1.02
    assert float(ts.observation["max_penetration"]) < 0.005


def test_zero_action_leaves_settled_object_still(env):
    ts = env.reset()
    zero = np.zeros(env.action_spec().shape)
    prev = ts.observation["points"]
    for _ in range(5):
        ts = env.step(zero)
        moved = np.linalg.norm(ts.observation["points"] - prev, axis=1).max()
        assert moved < 1e-3, f"moved {moved * 1e3:.3f} mm in one step"
        prev = ts.observation["points"]


def test_grasped_points_follow_their_gripper(env):
    ts = env.reset()
    scene = env.task.scene
    rng = np.random.default_rng(1)
    direction = rng.normal(size=(scene.num_grippers, 3))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    action = np.zeros((scene.num_grippers, 6))
    action[:, :3] = 0.01 * direction  # 1 cm per gripper
    before = ts.observation
    ts = env.step(action.ravel())
    for g, idx in enumerate(scene.grasped):
        grip_move = ts.observation["gripper_pos"][g] - before["gripper_pos"][g]
        np.testing.assert_allclose(grip_move, action[g, :3], atol=1e-12)
        point_move = ts.observation["points"][idx] - before["points"][idx]
        err = np.linalg.norm(point_move - grip_move, axis=1).max()
        assert err < 2e-3, f"gripper {g}: grasped points lag by {err * 1e3:.2f} mm"


def test_desired_motion_lowers_task_error(env):
    ts = env.reset()
    if env.task.spec.goal.kind == "none":
        assert np.all(ts.observation["desired_delta"] == 0)
        return
    points, delta = ts.observation["points"], ts.observation["desired_delta"]
    assert np.any(delta != 0)
    before = env.task.goal(points).task_error
    assert before == pytest.approx(float(ts.observation["task_error"]))
    after = env.task.goal(points + 0.2 * delta).task_error
    assert after < before


def test_same_seed_same_rollout(env):
    domain, task = env.task.spec.name.split(".")
    # Fresh environments: a seed fixes the whole sequence of episodes, from the first one.
    env = dirigid_suite.load(domain, task, task_kwargs={"random": 3})
    other = dirigid_suite.load(domain, task, task_kwargs={"random": 3})
    rng_a, rng_b = np.random.default_rng(7), np.random.default_rng(7)
    ts_a = env.reset()
    ts_b = other.reset()
    np.testing.assert_array_equal(ts_a.observation["points"], ts_b.observation["points"])
    size = env.action_spec().shape
    for _ in range(5):
        ts_a = env.step(rng_a.uniform(-0.004, 0.004, size))
        ts_b = other.step(rng_b.uniform(-0.004, 0.004, size))
        for key in ts_a.observation:
            np.testing.assert_array_equal(ts_a.observation[key], ts_b.observation[key], err_msg=key)


def test_different_seeds_differ():
    a = dirigid_suite.load("rope", "pull_turn", task_kwargs={"random": 0}).reset()
    b = dirigid_suite.load("rope", "pull_turn", task_kwargs={"random": 1}).reset()
    assert not np.array_equal(a.observation["points"], b.observation["points"])


@pytest.mark.parametrize(
    "bad",
    [np.zeros(5), np.zeros((2, 6)), [np.nan] * 12, [np.inf] * 12, "forward", None],
    ids=["short", "2d", "nan", "inf", "string", "none"],
)
def test_malformed_action_raises_and_leaves_state(bad):
    env = _env("rope", "wrapping_cylinder")
    env.reset()
    before = _state(env)
    with pytest.raises(ValueError, match=r"\(12,\)"):
        env.step(bad)
    np.testing.assert_array_equal(_state(env), before)


def test_action_is_clipped_to_d_max():
    env = _env("rope", "pull_turn")
    ts = env.reset()
    d_max = env.task.scene.d_max
    ts2 = env.step(np.array([1.0, 0, 0, 0, 0, 0]))
    moved = ts2.observation["gripper_pos"][0] - ts.observation["gripper_pos"][0]
    np.testing.assert_allclose(moved, [d_max, 0, 0], atol=1e-12)


def test_unknown_domain_and_task_list_the_valid_ones():
    with pytest.raises(ValueError, match="valid domains.*cloth.*rope"):
        dirigid_suite.load("string", "wrapping_cylinder")
    with pytest.raises(ValueError, match="valid tasks.*rope.matching_zig_path"):
        dirigid_suite.load("rope", "wrapping_pole")
    with pytest.raises(ValueError, match="unknown task option.*valid"):
        dirigid_suite.load("rope", "pull_turn", task_kwargs={"grippers": "floating"})
    with pytest.raises(ValueError, match="gripper must be one of"):
        dirigid_suite.load("rope", "pull_turn", task_kwargs={"gripper": "ur5"})


def test_instability_ends_episode_with_flag():
    env = dirigid_suite.load("rope", "pull_turn", task_kwargs={"random": 0})
    env.reset()
    env.physics.data.ptr.qvel[:] = np.nan  # what a blown-up simulation looks like to MuJoCo
    ts = env.step(np.zeros(6))
    assert ts.last() and ts.discount == 0.0
    assert bool(ts.observation["unstable"])
    assert env.physics.data.ptr.warning[mujoco.mjtWarning.mjWARN_BADQVEL].number > 0
    assert env.step(np.zeros(6)).first()  # the next step starts a new episode, explicitly


def test_tear_terminates_unless_disabled():
    for terminate in (True, False):
        env = dirigid_suite.load(
            "rope", "wrapping_cylinder", task_kwargs={"random": 0, "terminate_on_tear": terminate}
        )
        env.reset()
        apart = np.array([-0.01, 0, 0, 0, 0, 0, 0.01, 0, 0, 0, 0, 0])
        torn_at, over = None, []
        for k in range(40):
            ts = env.step(apart)
            over.append(float(ts.observation["max_edge_strain"]) > env.task.scene.tear_strain)
            if bool(ts.observation["torn"]):
                torn_at = k
                break
        assert torn_at is not None, "pulling the ends 0.8 m apart must tear a 0.58 m rope"
        # Torn once the overstretch has lasted the material's window, not at its first step.
        window = env.task.material.tear_window
        assert all(over[-window:]) and not all(over[-window - 1:])
        assert ts.last() == terminate


def test_a_one_step_strain_spike_is_not_a_tear():
    env = dirigid_suite.load("rope", "wrapping_cylinder", task_kwargs={"random": 0})
    env.reset()
    task = env.task
    # Strain histories as the task keeps them (newest last): spikes shorter than the window are
    # not a tear; a window-long overstretch is.
    high, low = 1.5 * task.scene.tear_strain, 1.0
    task._strain_history = [low] * (task.material.tear_window - 1) + [high]
    assert task.sustained_strain() == low
    task._strain_history = [high] * task.material.tear_window
    assert task.sustained_strain() == high


def test_rotation_counts_one_twentieth_and_is_bounded_on_its_own():
    env = _env("rope", "pull_turn")
    task = env.task
    step = task.scene.step_bound
    # 0.1 m and 1 rad: rotation capped at max_rotation, then the whole scaled to the weighted norm.
    clipped = task.validate_action(np.array([0.1, 0, 0, 0, 0, 1.0]))
    assert np.linalg.norm(clipped[3:]) <= step.max_rotation + 1e-15
    assert np.hypot(np.linalg.norm(clipped[:3]), step.rotation_weight * np.linalg.norm(clipped[3:])) == \
        pytest.approx(step.d_max, rel=1e-12)
    # A pure turn of max_rotation uses only w * max_rotation of the weighted budget: unchanged.
    turn = np.array([0, 0, 0, 0, 0, step.max_rotation])
    np.testing.assert_array_equal(task.validate_action(turn), turn)


def test_seeds_change_the_settled_start(env):
    """The seed moves the start poses (``SceneSpec.start_offset``) by more than settling removes:
    two seeds give initial states millimetres apart, the same seed the same state."""
    domain, task = env.task.spec.name.split(".")
    starts = []
    for seed in (0, 1, 0):
        fresh = dirigid_suite.load(domain, task, task_kwargs={"random": seed})
        starts.append(fresh.reset().observation)
    np.testing.assert_array_equal(starts[0]["points"], starts[2]["points"])
    moved = np.linalg.norm(starts[0]["points"] - starts[1]["points"], axis=1)
    assert moved.max() > 1e-3, f"seeds 0 and 1 start {moved.max() * 1e3:.3f} mm apart"
    offset = np.asarray(env.task.spec.start_offset)
    shift = starts[1]["gripper_pos"] - starts[0]["gripper_pos"]
    assert np.all(np.abs(shift) <= 2 * offset + 1e-9)  # within the documented half-widths
