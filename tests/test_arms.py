"""Tests of the iiwa-like arm, the three-finger hand and the differential-IK tracker.

The tracking tests command the grasp sites along straight lines at 1 cm and 0.02 rad per 0.01 s
control step. The command reaches that speed over the first five steps: a 1 m/s jump from rest
needs about 200 m/s^2 at the hand, which the published joint torque limits do not allow (the
arm is then 8-9 mm behind after the first step, torque-limited, not IK-limited; the IK reference
itself is exact from the first step, see test_ik_reference_reaches_a_step_from_rest).
"""

from __future__ import annotations

import pathlib

import mujoco
import numpy as np
import pytest

from dirigid_suite import arms

ROOT = pathlib.Path(__file__).resolve().parents[1]



IIWA_XML = arms.robot_asset(*arms.IIWA_XML)
HAND_XML = arms.robot_asset(*arms.HAND_XML)
MIRROR = np.diag([-1.0, -1.0, 1.0])  # arm1's base is turned half a turn about z


def rotvec_to_mat(w: np.ndarray) -> np.ndarray:
    angle = np.linalg.norm(w)
    quat = np.array([1.0, 0.0, 0.0, 0.0])
    if angle > 0:
        mujoco.mju_axisAngle2Quat(quat, w / angle, angle)
    mat = np.zeros(9)
    mujoco.mju_quat2Mat(mat, quat)
    return mat.reshape(3, 3)


def two_arm_scene(timestep=0.002, integrator="discrete", extra=""):
    """A table (top z 0.7) with a pole, two arms facing each other 1.5 m apart."""
    spec = mujoco.MjSpec.from_string(f"""
      <mujoco><option integrator="{integrator}" solver="Newton" timestep="{timestep}"/>
        <worldbody>
          <geom name="table" type="box" size="1.2 0.8 0.35" pos="0 0 0.35"/>
          <geom name="pole" type="cylinder" size="0.04 0.3" pos="0 0.35 1.0"/>
          {extra}
        </worldbody></mujoco>""")
    units = arms.add_arms(
        spec,
        [arms.ArmBase((-0.75, 0.0, 0.7)), arms.ArmBase((0.75, 0.0, 0.7), (0.0, 0.0, 0.0, 1.0))],
        obstacle_geoms=["table", "pole"],
    )
    model = spec.compile()
    data = mujoco.MjData(model)
    for unit in units:
        arms.set_arm_qpos(model, data, unit, arms.NOMINAL_QPOS)
        arms.set_hand(model, data, unit, 1.0)
    mujoco.mj_forward(model, data)
    return model, data, units


def track_line(timestep, direction, axis, *, moving=20, holding=10, ramp=5, step=0.01, turn=0.02):
    """Drive both arms along a line (mirrored for arm1); per-step position/rotation errors (steps, 2)."""
    model, data, units = two_arm_scene(timestep)
    tracker = arms.ArmTracker(model, units)
    tracker.reset(data)
    p0, r0 = tracker.site_poses(data)
    u = np.asarray(direction, float) / np.linalg.norm(direction)
    w = np.asarray(axis, float) / np.linalg.norm(axis)
    frames = [np.eye(3), MIRROR]
    substeps = int(round(0.01 / timestep))
    lo = np.stack([model.jnt_range[un.joint_ids(model), 0] for un in units])
    hi = np.stack([model.jnt_range[un.joint_ids(model), 1] for un in units])
    s = 0.0
    pos_err, rot_err, times = [], [], []
    for k in range(moving + holding):
        if k < moving:
            s += min(1.0, (k + 1) / ramp)
        tp = np.stack([p0[i] + s * step * (f @ u) for i, f in enumerate(frames)])
        tr = np.stack([rotvec_to_mat(s * turn * (f @ w)) @ r0[i] for i, f in enumerate(frames)])
        times.append(tracker.step(data, tp, tr).solve_time_s)
        for _ in range(substeps):
            mujoco.mj_step(model, data)
        mujoco.mj_kinematics(model, data)
        p, r = tracker.site_poses(data)
        pos_err.append(np.linalg.norm(p - tp, axis=1).max())
        rot_err.append(max(np.linalg.norm(arms.rotation_error(tr[i], r[i])) for i in range(2)))
        q = np.stack([data.qpos[un.qpos_adr(model)] for un in units])
        assert np.all(q >= lo) and np.all(q <= hi), f"joint limit exceeded at step {k}"
    return np.array(pos_err), np.array(rot_err), np.median(times)


# -- the arm model -----------------------------------------------------------------------------------


def test_iiwa_compiles_with_published_mass():
    model = mujoco.MjModel.from_xml_path(str(IIWA_XML))
    assert (model.nq, model.nu, model.njnt) == (7, 7, 7)
    assert model.body_mass.sum() == pytest.approx(23.9, abs=0.05)
    assert np.all(model.body_gravcomp[1:] == 1.0)
    np.testing.assert_allclose(model.actuator_forcerange[:, 1], [176, 176, 110, 110, 110, 40, 40])


def test_flange_at_published_height_at_zero_configuration():
    model = mujoco.MjModel.from_xml_path(str(IIWA_XML))
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    np.testing.assert_allclose(data.site("flange").xpos, [0.0, 0.0, 0.34 + 0.40 + 0.40 + 0.126], atol=1e-9)
    # Published offsets: joint 2 at 0.34 m, joint 4 at 0.74 m, joint 6 at 1.14 m above the base.
    heights = [data.xanchor[model.joint(f"joint{j}").id][2] for j in (2, 4, 6)]
    np.testing.assert_allclose(heights, [0.34, 0.74, 1.14], atol=1e-9)


def test_joint_axes_alternate_z_y():
    model = mujoco.MjModel.from_xml_path(str(IIWA_XML))
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    expected = [[0, 0, 1], [0, 1, 0]] * 3 + [[0, 0, 1]]
    np.testing.assert_allclose(data.xaxis[:7], expected, atol=1e-12)


def test_joint_ranges_and_speeds_are_the_published_ones():
    model = mujoco.MjModel.from_xml_path(str(IIWA_XML))
    limits = np.deg2rad([170, 120, 170, 120, 170, 120, 175])
    np.testing.assert_allclose(model.jnt_range[:, 1], limits, atol=1e-7)
    np.testing.assert_allclose(model.jnt_range[:, 0], -limits, atol=1e-7)
    speeds = np.deg2rad([98, 98, 100, 130, 140, 180, 180])
    np.testing.assert_allclose(model.numeric("max_joint_speed").data, speeds, atol=1e-7)


def test_two_prefixed_units_compile_without_self_contact():
    model, data, units = two_arm_scene()
    assert [u.prefix for u in units] == ["arm0_", "arm1_"]
    for unit in units:
        for name in unit.joints + (unit.grasp_site, unit.hand_actuator) + unit.actuators:
            assert name in {model.joint(i).name for i in range(model.njnt)} | {
                model.site(i).name for i in range(model.nsite)
            } | {model.actuator(i).name for i in range(model.nu)}
    assert model.nu == 16 and model.nq == 2 * (7 + 6)
    assert data.ncon == 0, [(model.geom(c.geom[0]).name, model.geom(c.geom[1]).name) for c in data.contact]
    # Published kinematics survive the composition: grasp = base + nominal reach.
    g0 = data.site(units[0].grasp_site).xpos
    np.testing.assert_allclose(g0, [-0.75 + 0.5372, 0.0, 0.7 + 0.2323], atol=2e-3)


# -- the hand ---------------------------------------------------------------------------------------------


def test_hand_closes_with_one_actuator_around_the_grasp_site():
    model = mujoco.MjModel.from_xml_path(str(HAND_XML))
    assert model.nu == 1
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    tips = [model.site(f"{f}_tip").id for f in "abc"]
    grasp = model.site("grasp").id
    open_dist = np.linalg.norm(data.site_xpos[tips] - data.site_xpos[grasp], axis=1)
    data.ctrl[0] = 1.0
    for _ in range(int(1.0 / model.opt.timestep)):
        mujoco.mj_step(model, data)
    mujoco.mj_kinematics(model, data)
    assert np.all(data.qpos > 0.5), data.qpos  # every finger joint moved, from 0
    closed_dist = np.linalg.norm(data.site_xpos[tips] - data.site_xpos[grasp], axis=1)
    assert np.all(open_dist > 0.05)
    assert np.all(closed_dist < 0.01), closed_dist
    assert np.all(closed_dist > 0.005)  # stops at the surface of a 1 cm rope: no crushing
    data.ctrl[0] = 0.0
    for _ in range(int(1.0 / model.opt.timestep)):
        mujoco.mj_step(model, data)
    assert np.all(np.abs(data.qpos) < 0.05)


def test_hand_ignores_the_grasped_object_but_touches_obstacles():
    spec = mujoco.MjSpec.from_string("""
      <mujoco><worldbody>
        <geom name="rope_end" type="capsule" size="0.005 0.05" pos="0 0 0.13064" euler="1.5708 0 0"/>
        <geom name="wall" type="box" size="0.2 0.2 0.005" pos="0 0 0.15"/>
      </worldbody></mujoco>""")
    arms.add_arms(spec, [arms.ArmBase((0.0, 0.0, -1.266))], obstacle_geoms=["wall"])
    model = spec.compile()
    data = mujoco.MjData(model)
    unit = arms.unit_names("arm0_")
    arms.set_hand(model, data, unit, 1.0)
    mujoco.mj_forward(model, data)
    pairs = {frozenset((model.geom(c.geom[0]).name, model.geom(c.geom[1]).name)) for c in data.contact}
    assert not any("rope_end" in p for p in pairs)
    # The open hand reaches the wall 14.5 cm above the flange; it collides through the explicit pairs.
    arms.set_hand(model, data, unit, 0.0)
    mujoco.mj_forward(model, data)
    touched = {n for c in data.contact for n in (model.geom(c.geom[0]).name, model.geom(c.geom[1]).name)}
    assert "wall" in touched and "rope_end" not in touched


# -- the tracker ------------------------------------------------------------------------------------------


def test_site_jacobian_matches_finite_differences():
    model, data, units = two_arm_scene()
    tracker = arms.ArmTracker(model, units)
    tracker.reset(data)
    tracker._sync_scratch(data)
    tracker._kinematics()
    jac = tracker._arm_jacobian(0)
    p0, r0 = arms.site_pose(tracker._scratch, tracker._site[0])
    eps = 1e-6
    for j in range(7):
        tracker.q_ref[0, j] += eps
        tracker._kinematics()
        p1, r1 = arms.site_pose(tracker._scratch, tracker._site[0])
        tracker.q_ref[0, j] -= eps
        fd = np.concatenate([(p1 - p0) / eps, arms.rotation_error(r1, r0) / eps])
        np.testing.assert_allclose(jac[:, j], fd, atol=1e-5)


def test_ik_reference_reaches_a_step_from_rest():
    model, data, units = two_arm_scene()
    tracker = arms.ArmTracker(model, units)
    tracker.reset(data)
    p0, r0 = tracker.site_poses(data)
    target_rot = np.stack([rotvec_to_mat(np.array([0.02, 0.0, 0.0])) @ r for r in r0])
    result = tracker.step(data, p0 + [0.0, 0.0, 0.01], target_rot)
    assert np.abs(result.residual).max() < 1e-5
    assert np.all(result.speed_scale == 1.0)
    np.testing.assert_array_equal(data.ctrl[units[0].actuator_ids(model)], result.ctrl[0])


@pytest.mark.parametrize(
    "direction, axis",
    [((0, 0, 1), (1, 0, 0)), ((0, 1, 1), (1, 0, 1)), ((0, 1, 0), (0, 0, 1))],
)
def test_tracks_a_line_at_1cm_per_step_discrete_2ms(direction, axis):
    pos, rot, _ = track_line(0.002, direction, axis)
    assert pos[:20].max() < 0.005, pos
    assert rot[:20].max() < 0.02, rot
    # The command stops dead from 1 m/s; five steps later the arm is back on it.
    assert pos[25:].max() < 0.001, pos
    assert rot[25:].max() < 0.002, rot


def test_tracks_a_line_at_1cm_per_step_discrete_5ms():
    # At h = 5 ms the servo bandwidth is capped (servo_gains): tracking is looser while moving.
    pos, rot, _ = track_line(0.005, (0, 1, 1), (1, 0, 1), holding=12)
    assert pos[:20].max() < 0.006, pos
    assert rot[:20].max() < 0.02, rot
    assert pos[30:].max() < 0.001, pos
    assert rot[30:].max() < 0.002, rot


def test_too_fast_commands_are_slowed_along_the_same_line():
    model, data, units = two_arm_scene()
    tracker = arms.ArmTracker(model, units)
    tracker.reset(data)
    p0, r0 = tracker.site_poses(data)
    direction = np.array([0.0, 0.6, 0.8])
    start = tracker.q_ref.copy()
    result = tracker.step(data, p0 + 0.05 * direction, r0)  # 5 cm in 0.01 s: 5 m/s
    assert np.all(result.speed_scale < 1.0)
    moved = np.abs(result.q_ref - start)
    limit = np.stack([u.max_joint_speed(model) for u in units]) * 0.01
    assert np.all(moved <= limit + 1e-12) and np.any(np.isclose(moved, limit))
    tracker._kinematics()
    for i in range(2):
        p, _ = arms.site_pose(tracker._scratch, tracker._site[i])
        d = p - p0[i]
        # The reference went part of the way, along the commanded line (within 5% of the distance).
        assert 0.005 < d @ direction < 0.05
        assert np.linalg.norm(np.cross(d, direction)) < 0.05 * np.linalg.norm(d)


def test_joint_limits_hold_under_a_command_past_them():
    model, data, units = two_arm_scene()
    start = np.array(arms.NOMINAL_QPOS)
    start[6] = 2.9  # joint 7 close to its 3.054 rad limit
    for unit in units:
        arms.set_arm_qpos(model, data, unit, start)
    mujoco.mj_forward(model, data)
    tracker = arms.ArmTracker(model, units, nominal=start)
    tracker.reset(data)
    p0, r0 = tracker.site_poses(data)
    cfg = tracker.config
    hi = np.stack([model.jnt_range[u.joint_ids(model), 1] for u in units]) - cfg.limit_margin
    lo = np.stack([model.jnt_range[u.joint_ids(model), 0] for u in units]) + cfg.limit_margin
    clamped = False
    for k in range(1, 40):  # roll about the hand axis (joint 7 increasing) at 2 rad/s for 0.8 rad
        rot = np.stack([rotvec_to_mat(np.array([0.0, 0.0, -0.02 * k])) @ r for r in r0])
        result = tracker.step(data, p0, rot)
        for _ in range(5):
            mujoco.mj_step(model, data)
        assert np.all(result.q_ref <= hi + 1e-9) and np.all(result.q_ref >= lo - 1e-9)
        q = np.stack([data.qpos[u.qpos_adr(model)] for u in units])
        assert np.all(q <= hi + cfg.limit_margin) and np.all(q >= lo - cfg.limit_margin)
        clamped |= bool(result.clamped[:, 6].any())
    assert clamped
    assert tracker.q_ref[0, 6] == pytest.approx(hi[0, 6])  # joint 7 stops at its limit


def test_link_distances_are_finite_and_match_geom_distance():
    model, data, units = two_arm_scene()
    pole = model.geom("pole").id
    table = model.geom("table").id
    tracker = arms.ArmTracker(model, units, obstacle_geoms=[pole, table])
    dist = tracker.link_distances(data, distmax=2.0)
    assert dist.distance.shape == (2, 9)
    assert np.all(np.isfinite(dist.distance))
    assert np.all(dist.distance > -1e-6)  # nothing penetrates at the nominal posture
    # The base stands on the table; its distance is zero.
    assert dist.distance[0, 0] == pytest.approx(0.0, abs=1e-6)
    # Cross-check one entry against a direct query.
    g = model.geom(units[0].prefix + "link4_col").id
    direct = min(mujoco.mj_geomDistance(model, data, g, o, 2.0, None) for o in (pole, table))
    assert dist.distance[0, 4] <= direct + 1e-9
    np.testing.assert_allclose(
        np.linalg.norm(dist.link_point - dist.obstacle_point, axis=-1)[:, 1:], dist.distance[:, 1:], atol=1e-6
    )


def test_avoidance_moves_the_elbow_away_without_moving_the_hand():
    # A ball 0.25 m beside arm0's elbow (joint 4 is at (-0.56, 0, 1.39) in the nominal posture).
    ball = '<geom name="ball" type="sphere" size="0.05" pos="-0.56 0.25 1.39"/>'
    model, data, units = two_arm_scene(extra=ball)
    ball_id = model.geom("ball").id
    # Kinematics only (no physics step): never resynchronise the reference with the resting arm.
    plain = arms.TrackerConfig(resync_tolerance=np.inf)
    avoid = arms.TrackerConfig(avoid_distance=0.3, posture_gain=0.0, resync_tolerance=np.inf)
    elbow = []
    for config in (plain, avoid):
        tracker = arms.ArmTracker(model, units[:1], config, obstacle_geoms=[ball_id])
        tracker.reset(data)
        p0, r0 = tracker.site_poses(data)
        for _ in range(30):
            result = tracker.step(data, p0[:1], r0[:1])
        assert np.abs(result.residual).max() < 1e-4  # the hand stays on its pose
        moved = mujoco.MjData(model)
        moved.qpos[:] = data.qpos
        moved.qpos[units[0].qpos_adr(model)] = tracker.q_ref[0]
        mujoco.mj_kinematics(model, moved)
        elbow.append(tracker.link_distances(moved, distmax=2.0).distance[0, 3:5].min())
    assert elbow[1] > elbow[0] + 0.03, elbow


def test_tracker_is_deterministic():
    outs = []
    for _ in range(2):
        model, data, units = two_arm_scene()
        tracker = arms.ArmTracker(model, units)
        tracker.reset(data)
        p0, r0 = tracker.site_poses(data)
        for k in range(5):
            result = tracker.step(data, p0 + [0.0, 0.004 * k, 0.0], r0)
            mujoco.mj_step(model, data)
        outs.append(result.ctrl)
    np.testing.assert_array_equal(outs[0], outs[1])


def test_servo_gains_are_capped_for_coarse_timesteps():
    kp2, kv2 = arms.servo_gains(0.002)
    kp5, kv5 = arms.servo_gains(0.005)
    inertia = np.asarray(arms.model.SERVO_INERTIA)
    np.testing.assert_allclose(np.sqrt(kp2 / inertia), 180.0)
    np.testing.assert_allclose(np.sqrt(kp5 / inertia), 90.0)
    assert np.all(kv5 * 0.005 / inertia < 1.0)  # explicit damping stays below the chatter bound
