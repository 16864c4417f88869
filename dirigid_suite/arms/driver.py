"""The gripper driver of the arm mode: arms with three-finger hands in place of the floating grippers."""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import mujoco
import numpy as np

from dirigid_suite.arms.frames import HAND_CLOSURE, hand_offsets, rot_to_quat, site_targets, standoffs, start_frames
from dirigid_suite.arms.ik import ArmTracker, TrackerConfig
from dirigid_suite.arms.model import NOMINAL_QPOS, set_arm_qpos, set_hand, unit_names
from dirigid_suite.arms.placement import arm_layout
from dirigid_suite.grippers import apply_rotation, quat_to_rot
from dirigid_suite.spec import SceneSpec

_FAR = 1.0  # [m] link-obstacle distances are reported up to this value


class LinkObstacles(NamedTuple):
    """Per arm and moving link (G arms, L links: link1 .. link7, then the hand), the nearest obstacle.

    ``command_jacobian[g, k]`` (3, 6) maps gripper ``g``'s command ``[dx, dth]`` to the displacement of
    the link's witness point under the tracker's (damped least-squares) inverse kinematics, so that a
    controller can write the collision row ``distance + normal . (command_jacobian @ dq_g) >= l_c``
    per link. For the hand it equals the rigid-body map ``dx + dth x (point - gripper_pos)``.
    """

    distance: np.ndarray  # (G, L) signed distance [m], capped at 1 m (negative: penetration)
    normal: np.ndarray  # (G, L, 3) unit normal from the obstacle toward the link (0 when none is near)
    point: np.ndarray  # (G, L, 3) the link's point nearest to that obstacle [m], world frame
    command_jacobian: np.ndarray  # (G, L, 3, 6) d(point) / d(command)


class ArmGrippers:
    """Arms with three-finger hands as the task's grippers (the interface of ``FloatingGrippers``).

    Each control step the command moves the gripper-origin targets; the grasp-site targets follow
    rigidly (:mod:`dirigid_suite.arms.frames`), :class:`~dirigid_suite.arms.ArmTracker` turns them
    into joint references once per step, and the servo targets are interpolated linearly in joint
    space over the physics substeps (with the tracker's velocity lead), so the arms see a smooth ramp
    rather than one jump per control step. Poses are measured: :meth:`pose` reads the grasp sites.

    Args:
        model: the compiled scene of :func:`dirigid_suite.arms.physics.build_arm_physics` for ``spec``.
        spec: the scene description.
        tracker_config: overrides of the tracker settings (``dt`` and ``hold_lead`` are set here).
    """

    def __init__(self, model: mujoco.MjModel, spec: SceneSpec, tracker_config: TrackerConfig | None = None):
        g_count = len(spec.grippers)
        self.units = tuple(unit_names(f"arm{g}_") for g in range(g_count))
        self.layout = arm_layout(spec)
        self._model = model
        # The servo targets are interpolated over the substeps (see substep()), so the tracker's own
        # correction for a target held over the whole step is off; the lead that remains is the
        # servo's velocity feed-forward, (kv + damping) / kp.
        config = dataclasses.replace(tracker_config or TrackerConfig(), dt=spec.control_dt, hold_lead=0.0)
        names = [f"obstacle/{o.name}" for o in spec.obstacles]
        self.obstacle_geoms = np.array([model.geom(n).id for n in names], dtype=int)
        self.tracker = ArmTracker(model, self.units, config, obstacle_geoms=self.obstacle_geoms)
        self._dt = spec.control_dt
        self._lead = self.tracker._lead  # (G, 7) the servos' velocity lead [s]
        self.body_ids = np.array([model.body(u.palm_body).id for u in self.units])
        self.hand_geoms = tuple(
            np.flatnonzero(np.isin(model.geom_bodyid, [model.body(b).id for b in u.hand_bodies])
                           & ((model.geom_contype | model.geom_conaffinity) != 0))
            for u in self.units
        )
        self.link_names = tuple(names[1:] for names in self.tracker.link_names)  # the base never moves
        self._site = np.array([model.site(u.grasp_site).id for u in self.units])
        self._act = np.stack([u.actuator_ids(model) for u in self.units])
        self._qadr = np.stack([u.qpos_adr(model) for u in self.units])
        self._joints = np.stack([u.joint_ids(model) for u in self.units])
        self._ctrl_lo = model.actuator_ctrlrange[self._act, 0]
        self._ctrl_hi = model.actuator_ctrlrange[self._act, 1]
        self.standoff = standoffs(spec)
        self.hand_offset = hand_offsets(self.layout)
        self._pos0, self._rot0 = start_frames(spec)
        self.q0 = self._start_configuration()
        # The posture the IK's null space keeps: the start configuration, so that the arms do not
        # start a self-motion toward NOMINAL_QPOS when the episode begins.
        self.tracker.nominal = self.q0.copy()
        self.reset()

    # -- set-up ----------------------------------------------------------------------------------

    def _start_configuration(self) -> np.ndarray:
        """(G, 7) joint positions that put the grasp sites at the start poses (IK from NOMINAL_QPOS)."""
        scratch = mujoco.MjData(self._model)
        for unit in self.units:
            set_arm_qpos(self._model, scratch, unit, NOMINAL_QPOS)
        mujoco.mj_kinematics(self._model, scratch)
        self.tracker.reset(scratch)
        q, err = self.tracker.solve(scratch, *site_targets(self._pos0, self._rot0, self.standoff,
                                                            self.hand_offset))
        if err > 1e-5:
            raise ValueError(f"the arms cannot reach the grippers' start poses (pose error {err:.3g})")
        return q

    def reset(self) -> None:
        """Back to the start poses (call after ``mj_resetData``; the next :meth:`hold` places the arms)."""
        self._pos, self._rot = self._pos0.copy(), self._rot0.copy()
        self._placed = False
        self._q_start = self.q0.copy()
        self._q_end = self.q0.copy()
        self._v_end = np.zeros_like(self.q0)
        self.last_result = None

    def _place(self, data: mujoco.MjData) -> None:
        m = self._model
        for unit, q in zip(self.units, self.q0, strict=True):
            set_arm_qpos(m, data, unit, q)
            set_hand(m, data, unit, HAND_CLOSURE)
        self.tracker.reset(data)
        self._placed = True

    # -- driving ---------------------------------------------------------------------------------

    def hold(self, data: mujoco.MjData) -> None:
        """Keep the arms at their current joint reference (placing them at the start pose first)."""
        if not self._placed:
            self._place(data)
        data.ctrl[self._act] = self.tracker.q_ref

    def begin_step(self, data: mujoco.MjData, dq: np.ndarray) -> None:
        """Move the targets by the (6G,) command and compute this step's joint references."""
        if not self._placed:
            self._place(data)
        dq = np.asarray(dq, float).reshape(-1, 6)
        self._pos = self._pos + dq[:, :3]
        self._rot = np.stack([quat_to_rot(apply_rotation(rot_to_quat(r), w))
                              for r, w in zip(self._rot, dq[:, 3:], strict=True)])
        self._q_start = self.tracker.q_ref.copy()
        measured = data.qpos[self.tracker._qadr]
        self.last_result = self.tracker.step(data, *self.targets())
        # A tracker that fell too far behind restarts its reference from the measured joints:
        # interpolate those arms from where they are, not from the abandoned reference.
        lagging = np.abs(self._q_start - measured).max(axis=1) > self.tracker.config.resync_tolerance
        self._q_start[lagging] = measured[lagging]
        self._q_end = self.last_result.q_ref
        self._v_end = (self._q_end - self._q_start) / self._dt

    def substep(self, data: mujoco.MjData, k: int, n: int) -> None:
        """Servo targets for substep ``k`` of ``n``: the joint reference interpolated linearly from the
        start to the end of the step, taken at the middle of the substep, plus the velocity lead.

        The force of a substep sets the state at its end: a target taken at the substep's start lags
        about one substep of motion while moving, one taken at its end overshoots more when the
        command stops; the midpoint measured best over the tasks at 1 cm per step.
        """
        f = (k + 0.5) / n
        ctrl = self._q_start + f * (self._q_end - self._q_start) + self._lead * self._v_end
        data.ctrl[self._act] = np.clip(ctrl, self._ctrl_lo, self._ctrl_hi)

    def end_step(self, data: mujoco.MjData) -> None:
        """Nothing to snap: the arms are where the physics put them."""

    # -- measurements ----------------------------------------------------------------------------

    def targets(self) -> tuple[np.ndarray, np.ndarray]:
        """Commanded grasp-site positions (G, 3) and rotations (G, 3, 3) at the end of the step."""
        return site_targets(self._pos, self._rot, self.standoff, self.hand_offset)

    def pose(self, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
        """Measured gripper origins (G, 3) [m] and orientations (G, 4) wxyz, from the grasp sites."""
        site_pos = data.site_xpos[self._site]
        site_rot = data.site_xmat[self._site].reshape(-1, 3, 3)
        pos = site_pos + self.standoff[:, None] * site_rot[:, :, 2]
        quat = np.stack([rot_to_quat(r @ o.T) for r, o in zip(site_rot, self.hand_offset, strict=True)])
        return pos.copy(), quat

    def site_rotations(self, data: mujoco.MjData) -> np.ndarray:
        """(G, 3, 3) measured rotations of the hands' grasp sites (world frame)."""
        return data.site_xmat[self._site].reshape(-1, 3, 3).copy()

    def joint_positions(self, data: mujoco.MjData) -> np.ndarray:
        """(G, 7) measured arm joint positions [rad]."""
        return data.qpos[self._qadr].copy()

    def joint_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """(G, 7) lower and upper joint limits [rad]."""
        r = self._model.jnt_range[self._joints]
        return r[..., 0].copy(), r[..., 1].copy()

    def tracking_error(self, data: mujoco.MjData) -> np.ndarray:
        """(G,) distance of each measured grasp site from its commanded target [m]."""
        return np.linalg.norm(data.site_xpos[self._site] - self.targets()[0], axis=1)

    def link_distances(self, data: mujoco.MjData) -> np.ndarray:
        """(G, L) per moving link (link1 .. link7, hand), the signed distance to the nearest obstacle [m]."""
        return self.link_obstacles(data, jacobian=False).distance

    def link_obstacles(self, data: mujoco.MjData, jacobian: bool = True) -> LinkObstacles:
        """Per arm and moving link: nearest obstacle, witness point, normal and command Jacobian.

        Uses the geom poses and joint axes as last computed in ``data`` (``mj_kinematics`` suffices).
        """
        near = self.tracker.link_distances(data, distmax=_FAR)
        dist = near.distance[:, 1:]
        point = near.link_point[:, 1:].copy()
        found = np.isfinite(dist)
        v = point - near.obstacle_point[:, 1:]
        norm = np.linalg.norm(v, axis=-1, keepdims=True)
        normal = np.where(found[..., None] & (norm > 1e-12), np.sign(np.where(dist == 0, 1.0, dist))[..., None]
                          * v / np.maximum(norm, 1e-12), 0.0)
        bodies = self.tracker._link_bodies[:, 1:]
        point = np.where(found[..., None], point, data.xpos[bodies])
        dist = np.where(found, dist, _FAR)
        jac = np.zeros(dist.shape + (3, 6))
        if jacobian:
            for g in range(len(self.units)):
                jac[g] = self._command_jacobian(data, g, point[g])
        return LinkObstacles(dist, normal, point, jac)

    def _command_jacobian(self, data: mujoco.MjData, g: int, points: np.ndarray) -> np.ndarray:
        """(L, 3, 6): displacement of ``points`` (on links 1..7, hand) per gripper command, under the
        tracker's damped least-squares map from site motion to joint motion."""
        anchor = data.xanchor[self._joints[g]]  # (7, 3) the arm's hinge joints
        axis = data.xaxis[self._joints[g]]
        site = data.site_xpos[self._site[g]]
        jac_site = np.vstack([np.cross(axis, site - anchor).T, axis.T])  # (6, 7)
        w = self.tracker._weights[:, None]
        jw = w * jac_site
        lam2 = self.tracker.config.damping ** 2
        pinv = jw.T @ np.linalg.solve(jw @ jw.T + lam2 * np.eye(6), np.diag(w[:, 0]))  # (7, 6)
        # Command of the gripper origin -> twist of the site: v_site = dx + dth x (site - origin).
        origin = site + self.standoff[g] * data.site_xmat[self._site[g]].reshape(3, 3)[:, 2]
        s = site - origin
        to_site = np.eye(6)
        to_site[:3, 3:] = -np.array([[0, -s[2], s[1]], [s[2], 0, -s[0]], [-s[1], s[0], 0]])
        qmap = pinv @ to_site  # (7, 6)
        out = np.zeros((len(points), 3, 6))
        for k, p in enumerate(points):
            # Link k (0-based: link1 ..) moves with joints 1..k+1; the hand (last) with all seven.
            n_joints = min(k + 1, 7)
            jp = np.cross(axis[:n_joints], p - anchor[:n_joints]).T  # (3, n)
            out[k] = jp @ qmap[:n_joints]
        return out
