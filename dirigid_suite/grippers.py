"""Gripper drivers: turn a per-step gripper command into motion, substep by substep.

A command is, per gripper, ``dq_g = [dx_g, dth_g]``: world-frame displacement of the gripper origin
and world-frame rotation vector over one control step, applied as ``x <- x + dx``,
``R <- exp([dth]x) R``. The floating driver moves each gripper along the straight interpolation
of the command over the physics substeps, prescribing its joints' position and velocity, so the
grasp constraints see a smooth rigid motion rather than one jump per control step.
"""

from __future__ import annotations

import mujoco
import numpy as np

from dirigid_suite.transforms import quat_to_rot

__all__ = ["FloatingGrippers", "apply_rotation", "quat_to_rot", "rotvec_quat"]


def rotvec_quat(rotvec: np.ndarray) -> np.ndarray:
    """(3,) world rotation vector [rad] -> (4,) wxyz quaternion."""
    q = np.empty(4)
    mujoco.mju_axisAngle2Quat(q, np.asarray(rotvec, float) / max(np.linalg.norm(rotvec), 1e-300),
                              float(np.linalg.norm(rotvec)))
    return q


def apply_rotation(quat: np.ndarray, rotvec: np.ndarray) -> np.ndarray:
    """wxyz quaternion of ``exp([rotvec]x) R(quat)``: a world-frame rotation applied to ``quat``."""
    if not np.any(rotvec):
        return np.asarray(quat, float).copy()
    out = np.empty(4)
    mujoco.mju_mulQuat(out, rotvec_quat(rotvec), np.asarray(quat, float))
    mujoco.mju_normalize4(out)
    return out


def _conj(q: np.ndarray) -> np.ndarray:
    return np.array([q[0], -q[1], -q[2], -q[3]])


class FloatingGrippers:
    """Free-floating grippers (the paper's setting), driven kinematically.

    Gripper ``g`` is the body ``gripper<g>`` on slide joints ``x, y, z`` and a ball joint. Each
    substep the driver writes the joints' position (the straight interpolation of the command) and
    velocity (the command rate), so the grasp constraints see a rigidly moving body with the right
    velocity. The commanded pose is the gripper's pose: :meth:`pose` returns it exactly.

    Args:
        model: the compiled scene.
        num_grippers: G.
        control_dt: control period [s] over which a command is executed.
    """

    def __init__(self, model: mujoco.MjModel, num_grippers: int, control_dt: float):
        def joint(name: str) -> int:
            jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
            if jid < 0:
                raise ValueError(f"the scene has no gripper joint {name!r}")
            return jid

        self.body_ids = np.array(
            [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f"gripper{g}") for g in range(num_grippers)]
        )
        slides = [[joint(f"gripper{g}/slide_{a}") for a in "xyz"] for g in range(num_grippers)]
        balls = [joint(f"gripper{g}/rot") for g in range(num_grippers)]
        self._slide_qpos = np.array([[model.jnt_qposadr[j] for j in js] for js in slides])
        self._slide_dof = np.array([[model.jnt_dofadr[j] for j in js] for js in slides])
        self._ball_qpos = np.array([model.jnt_qposadr[j] + np.arange(4) for j in balls])
        self._ball_dof = np.array([model.jnt_dofadr[j] + np.arange(3) for j in balls])
        self._pos0 = model.body_pos[self.body_ids].copy()
        self._quat0 = model.body_quat[self.body_ids].copy()
        # The slide joints come before the ball joint, so they slide along the body's initial
        # axes: world displacement = R0 @ joint displacement.
        self._rot0 = quat_to_rot(self._quat0)
        self._dt = control_dt
        self.reset()

    def reset(self) -> None:
        """Back to the model's initial poses (call after ``mj_resetData``)."""
        self._pos = self._pos0.copy()
        self._quat = self._quat0.copy()
        self._start_pos, self._start_quat = self._pos.copy(), self._quat.copy()
        self._dq = np.zeros((len(self._pos), 6))
        self._rate = np.zeros_like(self._dq)

    def pose(self, data: mujoco.MjData | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Gripper origins (G, 3) [m] and orientations (G, 4) wxyz (copies)."""
        return self._pos.copy(), self._quat.copy()

    def begin_step(self, data: mujoco.MjData, dq: np.ndarray) -> None:
        """Start executing the (6G,) command ``dq`` from the current pose."""
        self._start_pos, self._start_quat = self._pos.copy(), self._quat.copy()
        self._dq = np.asarray(dq, float).reshape(-1, 6)
        self._rate = self._dq / self._dt

    def _write(self, data: mujoco.MjData, g: int, pos, quat, rate: np.ndarray) -> None:
        data.qpos[self._slide_qpos[g]] = self._rot0[g].T @ (pos - self._pos0[g])
        q_joint = np.empty(4)
        mujoco.mju_mulQuat(q_joint, _conj(self._quat0[g]), quat)  # world = body0 * joint
        data.qpos[self._ball_qpos[g]] = q_joint
        data.qvel[self._slide_dof[g]] = self._rot0[g].T @ rate[:3]
        # A ball joint's velocity is the angular velocity in the body frame: R^T w.
        if rate[3:].any():
            rot = np.empty(9)
            mujoco.mju_quat2Mat(rot, quat)
            data.qvel[self._ball_dof[g]] = rot.reshape(3, 3).T @ rate[3:]
        else:
            data.qvel[self._ball_dof[g]] = 0.0

    def hold(self, data: mujoco.MjData) -> None:
        """Keep every gripper still at its commanded pose (before each physics step while settling)."""
        for g in range(len(self._pos)):
            self._write(data, g, self._pos[g], self._quat[g], np.zeros(6))

    def substep(self, data: mujoco.MjData, k: int, n: int) -> None:
        """Set the state at the start of substep ``k`` (0-based) of ``n``; ``mj_step`` then moves the
        grippers to where substep ``k + 1`` starts."""
        rate = self._rate
        f = k / n
        for g in range(len(self._pos)):
            pos = self._start_pos[g] + f * self._dq[g, :3]
            quat = apply_rotation(self._start_quat[g], f * self._dq[g, 3:])
            self._write(data, g, pos, quat, rate[g])

    def end_step(self, data: mujoco.MjData) -> None:
        """Snap the joints to the exact commanded end pose (removing integration round-off)."""
        rate = self._rate
        for g in range(len(self._pos)):
            self._pos[g] = self._start_pos[g] + self._dq[g, :3]
            self._quat[g] = apply_rotation(self._start_quat[g], self._dq[g, 3:])
            self._write(data, g, self._pos[g], self._quat[g], rate[g])
