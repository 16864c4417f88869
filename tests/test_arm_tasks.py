"""Every task in arm mode (``gripper="iiwa"``): tracking, limits, contacts, observations, controllers.

Tracking is tested as in ``tests/test_arms.py``: the command reaches 1 cm per 0.01 s step over a
four-step ramp (0.2, 0.4, 0.6, 0.8 cm), runs at 1 cm per step for eight steps and stops. A 1 m/s
jump from rest is not trackable within 5 mm: it needs about 200 m/s^2 at the hand, beyond the
published joint torques, and the arm ends the first step 7-9 mm behind (torque-limited, not
IK-limited). Each task moves its grippers along a direction the arms can follow at 1 m/s within
the published joint speeds (straight toward or away from a base, or tangentially at full reach, the
tracker slows the motion along the line, by design).
"""

from __future__ import annotations

import functools

import mujoco
import numpy as np
import pytest

import controllers
import dirigid_suite
from dirigid_suite import rope
from dirigid_suite.arms import frames
from dirigid_suite.arms import physics as arm_scene

TASK_IDS = [f"{d}.{t}" for d, t in dirigid_suite.ALL_TASKS]
PULL_TURN = [("rope", "pull_turn"), ("cloth", "pull_turn")]
ARM_KEYS = {"joint_positions", "tracking_error", "link_obstacle_distance", "link_obstacle_normal",
            "link_obstacle_point", "link_command_jacobian"}
# Per task, a direction both grippers move along (see the module docstring).
MOVES = {
    "rope.wrapping_cylinder": (0.0, -1.0, 1.0),
    "rope.matching_zig_path": (1.0, 0.0, 1.0),
    "rope.pull_turn": (-1.0, 0.0, 1.0),
    "cloth.passing_single_pole": (0.0, 0.0, 1.0),
    "cloth.covering_two_cylinders": (-1.0, 0.0, 1.0),
    "cloth.pull_turn": (-1.0, 0.0, 1.0),
}
RAMP, MOVING, STOPPED, SETTLE = 4, 8, 12, 10  # steps; the arm is settled SETTLE steps after the stop


@functools.cache
def _env(domain: str, task: str, gripper: str = "iiwa"):
    return dirigid_suite.load(domain, task, task_kwargs={"random": 0, "gripper": gripper})


@functools.cache
def _tracking_run(domain: str, task: str) -> dict:
    """One short episode of the tracking command; per-step records."""
    env = _env(domain, task)
    ts = env.reset()
    g = env.task.scene.num_grippers
    u = np.asarray(MOVES[f"{domain}.{task}"], float)
    u /= np.linalg.norm(u)
    speeds = [(k + 1) / (RAMP + 1) for k in range(RAMP)] + [1.0] * MOVING + [0.0] * STOPPED
    lo, hi = env.task.grippers.joint_limits()
    out = {"first": ts.observation, "error": [], "link": [], "margin": [], "scale": [], "last": []}
    for s in speeds:
        action = np.zeros((g, 6))
        action[:, :3] = 0.01 * s * u
        ts = env.step(action.ravel())
        obs = ts.observation
        q = obs["joint_positions"]
        out["error"].append(obs["tracking_error"].max())
        out["link"].append(obs["link_obstacle_distance"].min())
        out["margin"].append(np.min(np.minimum(q - lo, hi - q)))
        out["scale"].append(env.task.grippers.last_result.speed_scale.min())
        out["last"].append(ts.last())
    return {k: (np.array(v) if k != "first" else v) for k, v in out.items()}


@pytest.fixture(params=dirigid_suite.ALL_TASKS, ids=TASK_IDS)
def task_id(request):
    return request.param


# -- tracking, limits, contact ----------------------------------------------------------------------


def test_tracks_1cm_per_step_within_5mm_moving_and_1mm_settled(task_id):
    run = _tracking_run(*task_id)
    error = run["error"] * 1e3
    assert not run["last"].any(), "the episode ended (torn or unstable)"
    assert np.all(run["scale"] == 1.0), "the test direction must stay within the joint speeds"
    moving = error[RAMP: RAMP + MOVING]
    assert moving.max() < 5.0, f"tracking error while moving at 1 cm/step: {np.round(moving, 2)} mm"
    settled = error[RAMP + MOVING + SETTLE:]
    assert settled.max() < 1.0, f"tracking error {SETTLE} steps after the stop: {np.round(settled, 3)} mm"


def test_joint_limits_hold_and_no_link_penetrates(task_id):
    run = _tracking_run(*task_id)
    assert run["margin"].min() > 0.0, "a joint left its range"
    # Links 1-7 and the hand, to every obstacle of the task (table, cylinders, poles, boxes, floor).
    assert run["link"].min() > 0.0, f"an arm link penetrates an obstacle by {-run['link'].min() * 1e3:.2f} mm"
    assert np.min(run["first"]["link_obstacle_distance"]) > 0.0


def test_layout_reaches_the_workspace(task_id):
    """Every pose of the layout's workspace (the scripted path, or a box per gripper) is reachable
    with the start orientation: IK converges, joints stay clear of their limits, links clear of
    obstacles (the hand too along a scripted path; in the control tasks the controllers keep it off)."""
    env = _env(*task_id)
    model, grippers = env.physics.model.ptr, env.task.grippers
    assert grippers.layout is env.task.spec.arm_layout  # the registered scene's own bases
    data = mujoco.MjData(model)
    for unit in grippers.units:
        arm_scene.set_hand(model, data, unit, arm_scene.HAND_CLOSURE)
    scripted = bool(env.task.spec.script)
    lo, hi = grippers.joint_limits()
    for g, (pos, rot) in enumerate(arm_scene.workspace_targets(env.task.spec, every=10)):
        q = grippers.q0.copy()
        for p, r in zip(pos, rot, strict=True):
            grippers.tracker.q_ref[:] = q if scripted else grippers.q0
            targets = list(frames.site_targets(grippers._pos0, grippers._rot0, grippers.standoff,
                                               grippers.hand_offset))
            sp, sr = frames.site_targets(p[None], r[None], grippers.standoff[g:g + 1],
                                         grippers.hand_offset[g:g + 1])
            targets[0][g], targets[1][g] = sp[0], sr[0]
            q, err = grippers.tracker.solve(data, *targets, max_iterations=200)
            assert err < 1e-5, f"gripper {g} cannot reach {p} (pose error {err:.2g})"
            assert np.all(q[g] - lo[g] > 0.05) and np.all(hi[g] - q[g] > 0.05), (p, q[g])
            data.qpos[grippers._qadr[g]] = q[g]
            mujoco.mj_kinematics(model, data)
            dist = grippers.link_distances(data)[g]
            assert (dist if scripted else dist[:-1]).min() > 0.0, (p, dist)
        grippers.tracker.q_ref[:] = grippers.q0


# -- the scene --------------------------------------------------------------------------------------


def test_hands_hold_the_object_at_the_grasp_site(task_id):
    env = _env(*task_id)
    env.reset()
    m, d = env.physics.model.ptr, env.physics.data.ptr
    grippers, scene = env.task.grippers, env.task.scene
    pos, _ = grippers.pose(d)
    np.testing.assert_allclose(pos, [np.add(g.pos, env.task.start_offset) for g in env.task.spec.grippers], atol=1e-3)
    points = env.task.observation_values(env.physics)["points"]
    for g, unit in enumerate(grippers.units):
        # The grasped points are where their constraints put them (the rest shape, rigidly held).
        for i in scene.grasped[g]:
            eq = m.equality(f"grasp{g}_{i}")
            assert m.eq_active0[eq.id] and m.eq_objtype[eq.id] == mujoco.mjtObj.mjOBJ_SITE
            np.testing.assert_allclose(d.site(f"grasp{g}_{i}/object").xpos, d.site(f"grasp{g}_{i}/hand").xpos,
                                       atol=1e-3)
        # Closed fingers: every fingertip within 1 cm of the grasp site, around the held point.
        site = d.site(unit.grasp_site).xpos
        tips = np.array([d.site(f"{unit.prefix}hand_{f}_tip").xpos for f in "abc"])
        assert np.all(np.linalg.norm(tips - site, axis=1) < 0.01)
        nearest = np.linalg.norm(points[scene.grasped[g]] - site, axis=1).min()
        at_rest = np.linalg.norm(scene.rest_points[scene.grasped[g]] - env.task.spec.grippers[g].pos, axis=1).min()
        assert nearest <= at_rest + grippers.standoff[g] + 2e-3
        # The controllers' collision rows see the hand: its geoms are the gripper's.
        assert set(env.task.scene.gripper_geoms[g]) == {m.geom(i).name for i in grippers.hand_geoms[g]}
        assert all(name.startswith(unit.prefix + "hand_") for name in env.task.scene.gripper_geoms[g])


def test_a_users_scene_gets_a_default_layout():
    spec = dirigid_suite.rope.pull_turn().replace(name="my.rope", arm_layout=None)
    env = dirigid_suite.load_scene(spec, gripper="iiwa", random=0)
    assert env.task.grippers.layout == arm_scene.default_layout(spec)
    ts = env.reset()
    assert np.all(ts.observation["tracking_error"] < 1e-3)
    ts = env.step(np.array([0.002, 0, 0, 0, 0, 0]))
    assert ts.observation["tracking_error"].max() < 5e-3


# -- observations -----------------------------------------------------------------------------------


def test_observations_are_the_floating_ones_plus_the_arm_keys(task_id):
    env = _env(*task_id)
    floating = _env(*task_id, gripper="floating")
    spec, fspec = env.observation_spec(), floating.observation_spec()
    assert set(spec) == set(fspec) | ARM_KEYS
    for name, array_spec in fspec.items():
        assert spec[name].shape == array_spec.shape and spec[name].dtype == array_spec.dtype, name
    g, n_links = env.task.scene.num_grippers, len(env.task.grippers.link_names[0])
    assert n_links == 8 and env.task.grippers.link_names[0][-1] == "arm0_hand"
    assert spec["joint_positions"].shape == (g, 7) and spec["tracking_error"].shape == (g,)
    assert spec["link_obstacle_distance"].shape == (g, n_links)
    assert spec["link_command_jacobian"].shape == (g, n_links, 3, 6)
    obs = _tracking_run(*task_id)["first"]
    assert set(obs) == set(spec)
    for name, array_spec in spec.items():
        array_spec.validate(obs[name])
        assert np.all(np.isfinite(obs[name])), name
    np.testing.assert_allclose(np.linalg.norm(obs["link_obstacle_normal"], axis=-1), 1.0, atol=1e-9)
    # The hand is the last link: the same geometry as gripper_obstacle_*.
    np.testing.assert_allclose(obs["link_obstacle_distance"][:, -1], obs["gripper_obstacle_distance"], atol=1e-9)


def test_link_command_jacobian_matches_the_inverse_kinematics():
    """``link_command_jacobian`` against finite differences of the tracker's own IK solution, and
    the rigid-body map for the hand."""
    # At the registered start pose (no random start offset), where the arm rests at its reference.
    env = dirigid_suite.load_scene(rope.pull_turn().replace(start_offset=(0.0, 0.0, 0.0)), gripper="iiwa",
                                   random=0)
    env.reset()
    m, d = env.physics.model.ptr, env.physics.data.ptr
    grippers = env.task.grippers
    links = grippers.link_obstacles(d)
    pos0, quat0 = grippers.pose(d)
    body = grippers.tracker._link_bodies[0, 1:]
    local = [d.xmat[b].reshape(3, 3).T @ (links.point[0, k] - d.xpos[b]) for k, b in enumerate(body)]
    eps = 1e-5
    scratch = mujoco.MjData(m)
    for j in range(6):
        dq = np.zeros(6)
        dq[j] = eps
        pos = pos0 + dq[:3]
        rot = arm_scene.quat_to_rot(arm_scene.apply_rotation(quat0[0], dq[3:]))[None]
        site_pos, site_rot = frames.site_targets(pos, rot, grippers.standoff, grippers.hand_offset)
        grippers.tracker.reset(d)
        q, _ = grippers.tracker.solve(d, site_pos, site_rot, max_iterations=5)
        scratch.qpos[:] = d.qpos
        scratch.qpos[grippers._qadr[0]] = q[0]
        mujoco.mj_kinematics(m, scratch)
        moved = np.array([scratch.xpos[b] + scratch.xmat[b].reshape(3, 3) @ p for b, p in zip(body, local,
                                                                                             strict=True)])
        fd = (moved - links.point[0]) / eps
        np.testing.assert_allclose(links.command_jacobian[0, :, :, j], fd, atol=2e-3)
    grippers.tracker.reset(d)
    r = links.point[0, -1] - pos0[0]
    rigid = np.hstack([np.eye(3), -np.array([[0, -r[2], r[1]], [r[2], 0, -r[0]], [-r[1], r[0], 0]])])
    np.testing.assert_allclose(links.command_jacobian[0, -1], rigid, atol=1e-3)


# -- controllers ------------------------------------------------------------------------------------


def _run(env, ctrl, steps: int) -> list:
    ts = env.reset()
    ctrl.reset(env.task.scene)
    out = [ts.observation]
    for _ in range(steps):
        ts = env.step(ctrl(ts.observation))
        out.append(ts.observation)
    return out


def test_zero_controller_runs_unchanged_in_both_modes(task_id):
    for gripper in ("floating", "iiwa"):
        env = _env(*task_id, gripper=gripper)
        obs = _run(env, controllers.make("zero"), 5)
        for prev, cur in zip(obs, obs[1:], strict=False):
            moved = np.linalg.norm(cur["points"] - prev["points"], axis=1).max()
            assert moved < 1e-3, f"{gripper}: the object moved {moved * 1e3:.2f} mm in one step"
        np.testing.assert_allclose(obs[-1]["gripper_pos"], obs[0]["gripper_pos"], atol=2e-4)


@pytest.mark.parametrize("task_id", PULL_TURN, ids=["rope.pull_turn", "cloth.pull_turn"])
def test_scripted_controller_runs_unchanged_in_both_modes(task_id):
    steps = 30
    runs = {g: _run(_env(*task_id, gripper=g), controllers.make("scripted"), steps) for g in ("floating", "iiwa")}
    arm, floating = runs["iiwa"], runs["floating"]
    errors = np.array([o["tracking_error"] for o in arm[1:]])
    assert errors.max() < 2e-3, f"tracking error {errors.max() * 1e3:.2f} mm at 2 mm per step"
    gap = max(np.linalg.norm(a["gripper_pos"] - f["gripper_pos"], axis=1).max()
              for a, f in zip(arm, floating, strict=True))
    assert gap < 2e-3, f"arm and floating grippers {gap * 1e3:.2f} mm apart"
    pulled = arm[-1]["gripper_pos"][:, 0] - arm[0]["gripper_pos"][:, 0]
    np.testing.assert_allclose(pulled, 0.002 * steps, atol=2e-3)
