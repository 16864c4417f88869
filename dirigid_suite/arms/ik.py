"""Differential inverse kinematics that makes arms track gripper pose commands.

Each control step the task gives, per arm, the pose the grasp site should have at the end of the
step. :class:`ArmTracker` turns it into position-servo targets:

1. It keeps its own joint reference ``q_ref`` (7,) per arm, integrated on a scratch copy of the
   model (never the simulation's ``MjData``), so servo lag does not feed back into the IK and the
   reference moves exactly as far as the command. If the real arm falls behind by more than
   ``resync_tolerance`` (blocked by an obstacle, say) the reference restarts from the measurement.
2. It solves the 6-D task (position and orientation error of the site, world frame) by damped
   least squares on ``mujoco.mj_jacSite``, with a posture term toward a nominal configuration
   (and, optionally, away from obstacles) in the task's null space, joints at their position
   limits clamped and removed from the solve, and the whole step scaled down uniformly where it
   would exceed the published joint speeds -- so a too-fast command is followed along the same
   path, late, instead of being bent.
3. The servo target is ``q_ref + lead * qdot_ref``: for a position servo
   ``kp (u - q) - kv qdot``, the lead ``(kv + damping) / kp`` turns it into PD control with velocity
   feed-forward, which follows a ramp without steady lag. The target is held over the whole step at
   its end-of-step value, i.e. half a period early on average, so the lead is shortened by half a
   control period (``hold_lead``).

Why plain damped least squares rather than ``mink``: the task is a single 6-D frame task on a
7-DoF arm with box limits. DLS with limit clamping solves it in about 0.25 ms per arm and control
step (two iterations, kinematics included), deterministically, with no extra dependencies;
``mink`` would pose the same problem as a QP (pulling in ``qpsolvers`` and ``daqp``) and only pays
off with many tasks or with inequality constraints that must hold exactly, e.g. hard collision
constraints between links. Here obstacle avoidance is a null-space preference, and hard per-link
collision rows belong to the gripper-command controller, which gets the distances from
:meth:`ArmTracker.link_distances`.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Sequence
from typing import NamedTuple

import mujoco
import numpy as np

from .model import NOMINAL_QPOS, ArmUnit


@dataclasses.dataclass(frozen=True)
class TrackerConfig:
    """Settings of :class:`ArmTracker`. Units: m, rad, s."""

    dt: float = 0.01  # control period: the time over which one command is to be reached
    damping: float = 1e-3  # DLS damping lambda (m); lambda**2 is added to J J^T
    orientation_weight: float = 0.3  # m per rad: weight of the rotation rows against the position rows
    iterations: int = 2  # Gauss-Newton iterations per step on the reference (2 removes curvature error)
    posture_gain: float = 0.05  # fraction of the posture error removed per step, in the null space
    speed_fraction: float = 1.0  # fraction of the published joint speeds the reference may use
    limit_margin: float = 0.03  # rad kept clear of every joint limit
    velocity_lead: bool = True  # add the servo's velocity feed-forward lead to the targets
    hold_lead: float = -0.5  # lead in control periods for the zero-order hold (see the module docstring)
    resync_tolerance: float = 0.15  # rad: restart the reference from the measurement beyond this lag
    avoid_distance: float = 0.0  # m: links closer than this to an obstacle are pushed away (0: off)
    avoid_gain: float = 0.5  # fraction of the distance deficit removed per step

    def __post_init__(self) -> None:
        if self.dt <= 0 or self.iterations < 1 or not 0 < self.speed_fraction <= 1:
            raise ValueError(f"invalid tracker config {self}")


class TrackerResult(NamedTuple):
    """What one :meth:`ArmTracker.step` did, per arm (n arms)."""

    ctrl: np.ndarray  # (n, 7) servo targets written to data.ctrl, rad
    q_ref: np.ndarray  # (n, 7) joint reference reached by the IK, rad
    residual: np.ndarray  # (n, 6) remaining pose error of the reference: [m, rad] (world frame)
    speed_scale: np.ndarray  # (n,) factor applied to the step for the joint speed limits (1: none)
    clamped: np.ndarray  # (n, 7) bool: joints held at a position limit
    solve_time_s: float  # wall time of the step


class LinkDistances(NamedTuple):
    """Nearest obstacle per arm link (n arms, L = 9 links); ``inf`` where none is within ``distmax``."""

    distance: np.ndarray  # (n, L) signed distance, m (negative: penetration)
    link_point: np.ndarray  # (n, L, 3) nearest point on the link, world frame
    obstacle_point: np.ndarray  # (n, L, 3) nearest point on the obstacle, world frame
    obstacle_geom: np.ndarray  # (n, L) int: geom id of that obstacle (-1: none)


def rotation_error(target: np.ndarray, current: np.ndarray) -> np.ndarray:
    """World-frame rotation vector (3,) taking ``current`` (3, 3) to ``target`` (3, 3)."""
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, (target @ current.T).ravel())
    vel = np.empty(3)
    mujoco.mju_quat2Vel(vel, quat, 1.0)
    return vel


def site_pose(data: mujoco.MjData, site_id: int) -> tuple[np.ndarray, np.ndarray]:
    """Copies of a site's world position (3,) and rotation matrix (3, 3)."""
    return data.site_xpos[site_id].copy(), data.site_xmat[site_id].reshape(3, 3).copy()


def _bounded_dls(
    jac: np.ndarray, err: np.ndarray, z: np.ndarray, lower: np.ndarray, upper: np.ndarray, lam2: float
) -> tuple[np.ndarray, np.ndarray]:
    """min |J dq - e|^2 + lam2 |dq|^2 plus null-space motion ``z``, with ``lower <= dq <= upper``.

    Joints that leave their box are fixed at the bound and the rest re-solved for what remains of
    the error (as in saturation-in-the-null-space schemes). Returns dq (7,) and the clamped mask.
    """
    n = jac.shape[1]
    free = np.ones(n, dtype=bool)
    dq = np.zeros(n)
    eye = np.eye(jac.shape[0])
    for _ in range(n):
        jf = jac[:, free]
        rest = err - jac[:, ~free] @ dq[~free]
        gram = jf @ jf.T + lam2 * eye
        x = jf.T @ np.linalg.solve(gram, rest)
        # Exact projector onto the null space of the free columns (the damped inverse would let the
        # secondary motion leak into the task); rcond drops directions that are singular anyway.
        null = np.eye(jf.shape[1]) - np.linalg.pinv(jf, rcond=1e-6) @ jf
        dq[free] = x + null @ z[free]
        out = free & ((dq < lower) | (dq > upper))
        if not out.any():
            break
        dq[out] = np.clip(dq[out], lower[out], upper[out])
        free &= ~out
    return np.clip(dq, lower, upper), ~free


class ArmTracker:
    """Damped-least-squares tracker for ``n`` arms of one model (see the module docstring).

    Args:
      model: the compiled scene holding the arms.
      units: (n,) names of the arms, from :func:`dirigid_suite.arms.add_arms`.
      config: tracker settings.
      nominal: (n, 7) or (7,) posture the null space is pulled toward, rad; default NOMINAL_QPOS.
      obstacle_geoms: geom ids the links keep away from when ``config.avoid_distance > 0``.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        units: Sequence[ArmUnit],
        config: TrackerConfig = TrackerConfig(),
        nominal: np.ndarray | Sequence[float] | None = None,
        obstacle_geoms: Sequence[int] = (),
    ) -> None:
        self.model = model
        self.units = tuple(units)
        self.config = config
        n = len(self.units)
        self._scratch = mujoco.MjData(model)  # the IK's own kinematics; the simulation is never touched
        self._qadr = np.stack([u.qpos_adr(model) for u in self.units])
        self._dadr = np.stack([u.dof_adr(model) for u in self.units])
        self._act = np.stack([u.actuator_ids(model) for u in self.units])
        self._site = np.array([model.site(u.grasp_site).id for u in self.units])
        jids = np.stack([u.joint_ids(model) for u in self.units])
        self._lo = model.jnt_range[jids, 0] + config.limit_margin
        self._hi = model.jnt_range[jids, 1] - config.limit_margin
        self._step_max = np.stack([u.max_joint_speed(model) for u in self.units]) * config.dt
        self._step_max *= config.speed_fraction
        kp = model.actuator_gainprm[self._act, 0]
        kv = -model.actuator_biasprm[self._act, 2]
        self._lead = (kv + model.dof_damping[self._dadr]) / kp if config.velocity_lead else 0.0 * kp
        self._lead = self._lead + (config.hold_lead * config.dt if config.velocity_lead else 0.0)
        self._ctrl_lo = model.actuator_ctrlrange[self._act, 0]
        self._ctrl_hi = model.actuator_ctrlrange[self._act, 1]
        self.nominal = np.broadcast_to(
            np.asarray(NOMINAL_QPOS if nominal is None else nominal, dtype=float), (n, 7)
        ).copy()
        self.obstacle_geoms = np.asarray(obstacle_geoms, dtype=int)
        # Distance "links": the arm's bodies base .. link7, then the whole hand as one more entry
        # (its geoms are rigid with the palm up to the finger closure, so the palm's Jacobian serves).
        self.link_names = tuple(u.links + (u.prefix + "hand",) for u in self.units)
        self._link_bodies = np.stack(
            [[model.body(b).id for b in u.links] + [model.body(u.palm_body).id] for u in self.units]
        )
        self._link_geoms = [
            [self._collision_geoms(model, [model.body(b).id]) for b in u.links]
            + [self._collision_geoms(model, [model.body(b).id for b in u.hand_bodies])]
            for u in self.units
        ]
        self._weights = np.array([1.0, 1.0, 1.0] + [config.orientation_weight] * 3)
        self._jacp = np.zeros((3, model.nv))
        self._jacr = np.zeros((3, model.nv))
        self.q_ref = np.zeros((n, 7))
        self._q_prev = np.zeros((n, 7))

    @staticmethod
    def _collision_geoms(model: mujoco.MjModel, bodies: Sequence[int]) -> np.ndarray:
        mask = np.isin(model.geom_bodyid, bodies) & ((model.geom_contype | model.geom_conaffinity) != 0)
        return np.flatnonzero(mask)

    # -- state -----------------------------------------------------------------------------------

    def reset(self, data: mujoco.MjData) -> None:
        """Start the reference from the arms' measured joint positions."""
        self.q_ref = data.qpos[self._qadr].copy()
        self._q_prev = self.q_ref.copy()

    def site_poses(self, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
        """Grasp-site positions (n, 3) and rotations (n, 3, 3) in ``data`` (as last computed)."""
        return data.site_xpos[self._site].copy(), data.site_xmat[self._site].reshape(-1, 3, 3).copy()

    # -- the IK ----------------------------------------------------------------------------------

    def _sync_scratch(self, data: mujoco.MjData) -> None:
        s = self._scratch
        s.qpos[:] = data.qpos
        s.mocap_pos[:] = data.mocap_pos
        s.mocap_quat[:] = data.mocap_quat

    def _kinematics(self) -> None:
        self._scratch.qpos[self._qadr] = self.q_ref
        mujoco.mj_kinematics(self.model, self._scratch)
        mujoco.mj_comPos(self.model, self._scratch)  # mj_jac* read cdof and subtree_com

    def _arm_jacobian(self, i: int) -> np.ndarray:
        mujoco.mj_jacSite(self.model, self._scratch, self._jacp, self._jacr, self._site[i])
        return np.vstack([self._jacp[:, self._dadr[i]], self._jacr[:, self._dadr[i]]])

    def _pose_error(self, i: int, pos: np.ndarray, rot: np.ndarray) -> np.ndarray:
        p, r = site_pose(self._scratch, self._site[i])
        return np.concatenate([pos - p, rotation_error(rot, r)])

    def _null_motion(self, i: int) -> np.ndarray:
        """(7,) preferred joint motion: toward the nominal posture, away from close obstacles."""
        cfg = self.config
        z = cfg.posture_gain * (self.nominal[i] - self.q_ref[i])
        if cfg.avoid_distance > 0 and self.obstacle_geoms.size:
            d = self._link_distances_in(self._scratch, i, self.obstacle_geoms, cfg.avoid_distance)
            for k in np.flatnonzero(d.distance < cfg.avoid_distance):
                normal = d.link_point[k] - d.obstacle_point[k]
                norm = np.linalg.norm(normal)
                if norm < 1e-9:
                    continue
                mujoco.mj_jac(self.model, self._scratch, self._jacp, None, d.link_point[k],
                              self._link_bodies[i, k])
                g = (normal / norm) @ self._jacp[:, self._dadr[i]]  # d(distance)/dq, (7,)
                gg = g @ g
                if gg > 1e-12:
                    z += g * cfg.avoid_gain * (cfg.avoid_distance - d.distance[k]) / gg
        # The preference never asks for more than one step's worth of joint motion; scale it as a
        # whole (clipping joint by joint would turn it, even against the obstacle gradient).
        return z / max(1.0, float(np.max(np.abs(z) / self._step_max[i])))

    def _solve_step(self, targets_pos: np.ndarray, targets_rot: np.ndarray, speed_limit: bool
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Run ``config.iterations`` DLS iterations on ``q_ref``; returns residual, scale, clamped."""
        cfg = self.config
        n = len(self.units)
        start = self.q_ref.copy()
        clamped = np.zeros((n, 7), dtype=bool)
        lam2 = cfg.damping**2
        for _ in range(cfg.iterations):
            self._kinematics()
            for i in range(n):
                jac = self._arm_jacobian(i) * self._weights[:, None]
                err = self._pose_error(i, targets_pos[i], targets_rot[i]) * self._weights
                q = self.q_ref[i]
                # Position limits: never push further into the margin; 0 always stays feasible.
                lower = np.minimum(self._lo[i] - q, 0.0)
                upper = np.maximum(self._hi[i] - q, 0.0)
                dq, clamped[i] = _bounded_dls(jac, err, self._null_motion(i), lower, upper, lam2)
                self.q_ref[i] = q + dq
        scale = np.ones(n)
        if speed_limit:
            # Speed limits bound the whole step: scale it uniformly so that the site keeps moving
            # along the commanded direction, only less far. Scaling toward the start keeps the
            # position limits, which both ends satisfy.
            moved = self.q_ref - start
            ratio = (np.abs(moved) / self._step_max).max(axis=1)
            scale = 1.0 / np.maximum(1.0, ratio)
            self.q_ref = start + scale[:, None] * moved
        self._kinematics()
        residual = np.stack([self._pose_error(i, targets_pos[i], targets_rot[i]) for i in range(n)])
        return residual, scale, clamped

    def step(self, data: mujoco.MjData, targets_pos: np.ndarray, targets_rot: np.ndarray) -> TrackerResult:
        """Move the reference toward the next poses and write servo targets into ``data.ctrl``.

        Args:
          data: the simulation's data (read: qpos, mocap; written: ctrl of the arm servos).
          targets_pos: (n, 3) grasp-site positions to reach by the end of this control step, m.
          targets_rot: (n, 3, 3) grasp-site rotations to reach, world frame.
        """
        t0 = time.perf_counter()
        targets_pos = np.asarray(targets_pos, dtype=float).reshape(-1, 3)
        targets_rot = np.asarray(targets_rot, dtype=float).reshape(-1, 3, 3)
        measured = data.qpos[self._qadr]
        lagging = np.abs(self.q_ref - measured).max(axis=1) > self.config.resync_tolerance
        self.q_ref[lagging] = measured[lagging]
        self._q_prev[lagging] = measured[lagging]
        self._sync_scratch(data)
        residual, scale, clamped = self._solve_step(targets_pos, targets_rot, speed_limit=True)
        qdot_ref = (self.q_ref - self._q_prev) / self.config.dt
        ctrl = np.clip(self.q_ref + self._lead * qdot_ref, self._ctrl_lo, self._ctrl_hi)
        data.ctrl[self._act] = ctrl
        self._q_prev = self.q_ref.copy()
        return TrackerResult(ctrl, self.q_ref.copy(), residual, scale, clamped, time.perf_counter() - t0)

    def solve(self, data: mujoco.MjData, targets_pos: np.ndarray, targets_rot: np.ndarray,
              max_iterations: int = 300, tolerance: float = 1e-6) -> tuple[np.ndarray, float]:
        """Solve for the configuration that puts the sites at the poses, ignoring joint speeds.

        For placing the arms at the start of an episode: starts from ``q_ref`` (call :meth:`reset`
        or set it first; the nominal posture is a good start), iterates until the largest weighted
        pose error is below ``tolerance``. Does not write ``data``; apply the result with
        :func:`dirigid_suite.arms.set_arm_qpos` and then :meth:`reset`.

        Returns:
          (n, 7) joint positions, rad, and the largest remaining pose error ([m] or [rad] x weight).
        """
        targets_pos = np.asarray(targets_pos, dtype=float).reshape(-1, 3)
        targets_rot = np.asarray(targets_rot, dtype=float).reshape(-1, 3, 3)
        self._sync_scratch(data)
        worst = np.inf
        for _ in range(max_iterations):
            residual, _, _ = self._solve_step(targets_pos, targets_rot, speed_limit=False)
            worst = float(np.abs(residual * self._weights).max())
            if worst < tolerance:
                break
        self._q_prev = self.q_ref.copy()
        return self.q_ref.copy(), worst

    # -- distances -------------------------------------------------------------------------------

    def _link_distances_in(self, data: mujoco.MjData, i: int, obstacles: np.ndarray, distmax: float
                           ) -> LinkDistances:
        nl = self._link_bodies.shape[1]
        dist = np.full(nl, np.inf)
        lp = np.zeros((nl, 3))
        op = np.zeros((nl, 3))
        og = np.full(nl, -1)
        fromto = np.zeros(6)
        for k, geoms in enumerate(self._link_geoms[i]):
            for g in geoms:
                for o in obstacles:
                    d = mujoco.mj_geomDistance(self.model, data, int(g), int(o), distmax, fromto)
                    if d < dist[k] and d < distmax:
                        dist[k], lp[k], op[k], og[k] = d, fromto[:3], fromto[3:], o
        return LinkDistances(dist, lp, op, og)

    def link_distances(self, data: mujoco.MjData, obstacle_geoms: Sequence[int] | None = None,
                       distmax: float = 1.0) -> LinkDistances:
        """Per arm and link, the nearest of ``obstacle_geoms`` (default: the tracker's) in ``data``.

        Links are ``self.link_names[i]``: base, link1 .. link7 and the hand (palm and fingers
        together); only collision geoms count. Uses the geom poses as last computed in ``data``
        (by ``mj_forward``, ``mj_kinematics`` or ``mj_step``) and ``mujoco.mj_geomDistance``
        (signed, m; about 3 us per geom pair). Obstacles farther than ``distmax`` are not reported.
        """
        obstacles = self.obstacle_geoms if obstacle_geoms is None else np.asarray(obstacle_geoms, dtype=int)
        parts = [self._link_distances_in(data, i, obstacles, distmax) for i in range(len(self.units))]
        return LinkDistances(*(np.stack(x) for x in zip(*parts, strict=True)))
