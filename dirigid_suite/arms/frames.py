"""Frames of the arm mode: where the hand's grasp site sits relative to the task's gripper frame.

The task's gripper frame ``(x_g, R_g)`` is the floating gripper's (origin at the held point, z axis
from the held point toward the palm). The hand's ``grasp`` site has its z axis along the approach
direction, out of the palm, so the site frame is ``R_site = R_g R_OFF R_z(hand_yaw)``: ``R_OFF`` is
half a turn about x (with ``hand_yaw`` 0 the fingers close along the gripper's y axis, like the
floating jaws), ``hand_yaw`` a per-arm turn about the approach axis that starts joint 7 near the
middle of its range (:class:`dirigid_suite.spec.ArmLayout`, :func:`hand_offsets`). The gripper origin lies
``standoff`` beyond the grasp site along the approach: zero where the object hangs free; where it
lies on a support closer than the closed fingertips reach past the grasp site (5.4 mm), the hand
holds it from just above so that the fingertips clear the support by ``_FINGER_CLEARANCE``.
Commands move the origin target, ``x <- x + dx``, ``R <- exp([dth]x) R``; the site target follows
rigidly; the measured site gives ``gripper_pos`` / ``gripper_quat``.
"""

from __future__ import annotations

import functools

import mujoco
import numpy as np

from dirigid_suite.arms.model import HAND_XML, robot_asset
from dirigid_suite.grippers import quat_to_rot
from dirigid_suite.parts import yaw_quat
from dirigid_suite.spec import ArmLayout, SceneSpec

#: Grasp-site frame in the gripper frame: half a turn about x (site z = approach = -gripper z).
R_OFF = np.diag([1.0, -1.0, -1.0])
HAND_CLOSURE = 1.0  # the hands hold fully closed: the most compact finger pose
_FINGER_CLEARANCE = 0.002  # [m] kept between the closed fingertips and a support under the object


@functools.cache
def closed_hand_reach() -> float:
    """How far the closed hand's geoms reach past its grasp site along the approach axis [m]."""
    model = mujoco.MjModel.from_xml_path(str(robot_asset(*HAND_XML)))
    data = mujoco.MjData(model)
    for j in range(model.njnt):
        lo, hi = model.jnt_range[j]
        data.qpos[model.jnt_qposadr[j]] = lo + HAND_CLOSURE * (hi - lo)
    mujoco.mj_kinematics(model, data)
    site = model.site("grasp").id
    axis, origin = data.site_xmat[site].reshape(3, 3)[:, 2], data.site_xpos[site]
    reach = -np.inf
    for g in range(model.ngeom):
        # The fingers are capsules; the palm and mount lie far behind the grasp site.
        if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_CAPSULE:
            r, h = model.geom_size[g, :2]
            z = data.geom_xmat[g].reshape(3, 3)[:, 2]
            for end in (-h, h):
                reach = max(reach, float(axis @ (data.geom_xpos[g] + end * z - origin)) + r)
    return reach


def standoffs(spec: SceneSpec) -> np.ndarray:
    """(G,) distance from the grasp site to the gripper origin along the approach [m]: how far the
    hand must hold the object from above for its closed fingertips to clear an obstacle ahead of
    them (a table under an object lying on it)."""
    from dirigid_suite.geometry import ObstacleSet

    out = np.zeros(len(spec.grippers))
    if not spec.obstacles:
        return out
    need = closed_hand_reach() + _FINGER_CLEARANCE
    obstacles = ObstacleSet(spec.obstacles, inflate=0.0)
    pos, rot = start_frames(spec)
    approach = -rot[:, :, 2]  # the site's z axis: R_g R_OFF e_z
    lam = obstacles.segment_entry(pos, pos + need * approach)[0]
    return np.where(np.isfinite(lam), need * (1.0 - np.minimum(lam, 1.0)), 0.0)


def start_frames(spec: SceneSpec) -> tuple[np.ndarray, np.ndarray]:
    """The grippers' start frames: origins (G, 3) [m] and rotations (G, 3, 3)."""
    pos = np.array([g.pos for g in spec.grippers], dtype=float)
    rot = quat_to_rot(np.array([g.quat for g in spec.grippers], dtype=float))
    return pos, rot


def site_targets(pos: np.ndarray, rot: np.ndarray, standoff: np.ndarray, offset: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Grasp-site poses for gripper origins ``pos`` (G, 3), rotations ``rot`` (G, 3, 3)."""
    return pos + standoff[:, None] * rot[:, :, 2], rot @ offset


def rot_to_quat(rot: np.ndarray) -> np.ndarray:
    """wxyz quaternion of the rotation matrix ``rot`` (3, 3)."""
    q = np.empty(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(rot).ravel())
    return q


def hand_offsets(layout: ArmLayout) -> np.ndarray:
    """(G, 3, 3) grasp-site frame in each gripper frame: ``R_OFF R_z(hand_yaw)``."""
    yaws = layout.hand_yaw if layout.hand_yaw is not None else (0.0,) * len(layout.bases)
    return np.stack([R_OFF @ quat_to_rot(np.array(yaw_quat(a))) for a in yaws])
