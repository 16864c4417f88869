"""Compose iiwa-like arms with three-finger hands into a scene's :class:`mujoco.MjSpec`.

One *unit* is the 7-DoF arm of ``assets/mjcf/robots/iiwa/iiwa7.xml`` with the hand of
``assets/mjcf/robots/hand/three_finger_hand.xml`` mounted on its flange site. Units are attached to
the scene's worldbody through frames at the given base poses, each with its own name prefix
(``arm0_``, ``arm1_``, ...), so a scene can hold any number of them. Every name a task needs (grasp
site, joints, actuators, link bodies, hand geoms) is returned in an :class:`ArmUnit`.

Frames: the base frame has z up along the first joint axis; at zero configuration the arm stands
straight up, the flange is 1.266 m above the base and the grasp site 0.1306 m beyond the flange
along the flange's z axis (the approach direction of the hand).
"""

from __future__ import annotations

import dataclasses
import importlib.util
import pathlib
from collections.abc import Sequence

import mujoco
import numpy as np

from dirigid_suite.spec import ArmBase  # scene data: where the arms of a scene stand

#: Robot files, relative to the ``assets/mjcf/robots`` folder.
IIWA_XML = ("iiwa", "iiwa7.xml")
HAND_XML = ("hand", "three_finger_hand.xml")

#: Names inside one unit, before the unit prefix is applied.
ARM_JOINTS = tuple(f"joint{i}" for i in range(1, 8))
ARM_ACTUATORS = tuple(f"act{i}" for i in range(1, 8))
ARM_LINKS = ("base",) + tuple(f"link{i}" for i in range(1, 8))
HAND_PREFIX = "hand_"
HAND_BODIES = ("palm",) + tuple(f"{f}_{p}" for f in "abc" for p in ("proximal", "distal"))
HAND_JOINTS = tuple(f"{f}_{p}" for f in "abc" for p in ("proximal", "distal"))

#: A comfortable elbow-up posture with the hand pointing straight down, reaching along +x of the
#: base (rad). The pitch joints 2, 4, 6 sum to pi; the grasp site is then 0.537 m in front of and
#: 0.232 m above the base. The IK's null-space target unless a task gives its own.
NOMINAL_QPOS = (0.0, 0.5, 0.0, 1.6, 0.0, np.pi - 2.1, 0.0)


#: Joint-space inertia seen by each servo at NOMINAL_QPOS with the hand mounted (diagonal of the mass
#: matrix plus armature), kg m^2. Sets the servo gains for a wanted bandwidth.
SERVO_INERTIA = (2.55, 3.23, 1.53, 1.60, 0.18, 0.20, 0.106)


def servo_gains(timestep: float, bandwidth: float = 180.0, damping_ratio: float = 1.0
                ) -> tuple[np.ndarray, np.ndarray]:
    """Position-servo gains ``kp`` (7,) N m/rad and ``kv`` (7,) N m s/rad for a physics ``timestep``.

    ``kp = I w^2`` and ``kv = 2 zeta I w`` give every joint the same bandwidth ``w`` (rad/s) and
    damping ratio. The bandwidth is capped at ``0.45 / (zeta h)``: when a servo saturates at its
    torque limit MuJoCo drops its implicit damping, and explicit damping with ``kv h / I`` near or
    above 1 makes the joint chatter between the limits on every step. At h = 0.002 s the cap is
    225 rad/s (the 180 rad/s default holds), at 0.005 s it is 90 rad/s.
    """
    inertia = np.asarray(SERVO_INERTIA)
    w = min(bandwidth, 0.45 / (damping_ratio * timestep))
    return inertia * w**2, 2.0 * damping_ratio * inertia * w


@dataclasses.dataclass(frozen=True)
class ArmUnit:
    """Full (prefixed) names of one arm+hand unit in the composed model."""

    prefix: str
    base_body: str
    grasp_site: str
    flange_site: str
    palm_body: str
    joints: tuple[str, ...]  # the 7 arm joints, base to flange
    actuators: tuple[str, ...]  # the 7 arm position servos, same order
    hand_actuator: str  # one control, 0 open .. 1 closed
    hand_joints: tuple[str, ...]
    links: tuple[str, ...]  # arm link bodies, base to link7 (for per-link distances)
    hand_bodies: tuple[str, ...]
    speed_numeric: str  # custom numeric holding the published joint speeds (7,), rad/s

    def joint_ids(self, model: mujoco.MjModel) -> np.ndarray:
        """(7,) joint ids of the arm joints."""
        return np.array([model.joint(n).id for n in self.joints])

    def qpos_adr(self, model: mujoco.MjModel) -> np.ndarray:
        """(7,) indices of the arm joints in ``qpos``."""
        return model.jnt_qposadr[self.joint_ids(model)]

    def dof_adr(self, model: mujoco.MjModel) -> np.ndarray:
        """(7,) indices of the arm joints in ``qvel`` / Jacobian columns."""
        return model.jnt_dofadr[self.joint_ids(model)]

    def actuator_ids(self, model: mujoco.MjModel) -> np.ndarray:
        """(7,) actuator ids of the arm servos."""
        return np.array([model.actuator(n).id for n in self.actuators])

    def max_joint_speed(self, model: mujoco.MjModel) -> np.ndarray:
        """(7,) published maximum joint speeds, rad/s, read from the model."""
        return np.array(model.numeric(self.speed_numeric).data, dtype=float)


def unit_names(prefix: str) -> ArmUnit:
    """The names of a unit attached with ``prefix`` (no model needed)."""
    hp = prefix + HAND_PREFIX
    return ArmUnit(
        prefix=prefix,
        base_body=prefix + "base",
        grasp_site=hp + "grasp",
        flange_site=prefix + "flange",
        palm_body=hp + "palm",
        joints=tuple(prefix + n for n in ARM_JOINTS),
        actuators=tuple(prefix + n for n in ARM_ACTUATORS),
        hand_actuator=hp + "close",
        hand_joints=tuple(hp + n for n in HAND_JOINTS),
        links=tuple(prefix + n for n in ARM_LINKS),
        hand_bodies=tuple(hp + n for n in HAND_BODIES),
        speed_numeric=prefix + "max_joint_speed",
    )


def robot_asset(*parts: str) -> pathlib.Path:
    """Path of a file under ``assets/mjcf/robots``: installed package data, or the checkout's folder."""
    candidates = []
    spec = importlib.util.find_spec("dirigid_suite._assets")
    if spec is not None and spec.submodule_search_locations:
        candidates += [pathlib.Path(p) / "mjcf" / "robots" for p in spec.submodule_search_locations]
    candidates.append(pathlib.Path(__file__).resolve().parents[2] / "assets" / "mjcf" / "robots")
    for folder in candidates:
        if folder.joinpath(*parts).is_file():
            return folder.joinpath(*parts)
    raise FileNotFoundError(f"robot asset {'/'.join(parts)} not found in {[str(c) for c in candidates]}")


def unit_spec(iiwa_xml: pathlib.Path | str | None = None, hand_xml: pathlib.Path | str | None = None
              ) -> mujoco.MjSpec:
    """A fresh spec of one arm with the hand on its flange (unprefixed arm names, hand names ``hand_*``).

    A new spec is read from file on every call: attaching moves elements into the parent, so a
    spec must not be attached twice.
    """
    arm = mujoco.MjSpec.from_file(str(iiwa_xml or robot_asset(*IIWA_XML)))
    hand = mujoco.MjSpec.from_file(str(hand_xml or robot_asset(*HAND_XML)))
    arm.attach(hand, prefix=HAND_PREFIX, site=arm.site("flange"))
    # The palm sits on the flange face and the wrist links come close to it when joint 6 folds:
    # these touch by construction, not by accident.
    for link in ("link6", "link7"):
        arm.add_exclude(bodyname1=link, bodyname2=HAND_PREFIX + "palm")
    return arm


def add_arms(
    spec: mujoco.MjSpec,
    bases: Sequence[ArmBase],
    *,
    prefixes: Sequence[str] | None = None,
    obstacle_geoms: Sequence[str] = (),
    hand_obstacle_margin: float = 0.0,
    servo_bandwidth: float | None = 180.0,
) -> tuple[ArmUnit, ...]:
    """Attach one arm+hand unit per base pose to ``spec``'s worldbody; returns their names.

    Args:
      spec: the scene (edited in place; compile it afterwards). Set ``spec.option.timestep`` first:
        the servo gains depend on it.
      bases: (n,) base poses in the world frame.
      prefixes: (n,) name prefixes; default ``arm0_``, ``arm1_``, ...
      obstacle_geoms: names of scene geoms the hands must collide with. Hand geoms carry their own
        contact bit (contype 2, conaffinity 0) so that they never touch the grasped object; contact
        with obstacles is therefore declared explicitly, one ``<pair>`` per hand geom and obstacle.
        Arm links collide with default (contype/conaffinity 1) geoms without pairs.
      hand_obstacle_margin: contact margin of those pairs, m.
      servo_bandwidth: joint servo bandwidth, rad/s; the gains are set by :func:`servo_gains` for
        ``spec.option.timestep``. ``None`` keeps the gains written in the arm's MJCF.

    Returns:
      (n,) :class:`ArmUnit`, in the order of ``bases``.
    """
    if prefixes is None:
        prefixes = [f"arm{i}_" for i in range(len(bases))]
    if len(prefixes) != len(bases):
        raise ValueError(f"{len(bases)} bases but {len(prefixes)} prefixes")
    if len(set(prefixes)) != len(prefixes):
        raise ValueError(f"prefixes must be distinct, got {list(prefixes)}")
    units = []
    for base, prefix in zip(bases, prefixes, strict=True):
        frame = spec.worldbody.add_frame(pos=list(base.pos), quat=list(base.quat))
        spec.attach(unit_spec(), prefix=prefix, frame=frame)
        unit = unit_names(prefix)
        if servo_bandwidth is not None:
            kp, kv = servo_gains(spec.option.timestep, servo_bandwidth)
            for name, p, v in zip(unit.actuators, kp, kv, strict=True):
                act = spec.actuator(name)
                act.gainprm[0] = p
                act.biasprm[1] = -p
                act.biasprm[2] = -v
        for body in unit.hand_bodies:
            for geom in spec.body(body).geoms:
                for obstacle in obstacle_geoms:
                    spec.add_pair(geomname1=geom.name, geomname2=obstacle, margin=hand_obstacle_margin)
        units.append(unit)
    return tuple(units)


def set_arm_qpos(model: mujoco.MjModel, data: mujoco.MjData, unit: ArmUnit, q: Sequence[float]) -> None:
    """Put one arm at joint positions ``q`` (7,) rad, servo targets included, velocities zeroed."""
    q = np.asarray(q, dtype=float)
    data.qpos[unit.qpos_adr(model)] = q
    data.qvel[unit.dof_adr(model)] = 0.0
    data.ctrl[unit.actuator_ids(model)] = q


def set_hand(model: mujoco.MjModel, data: mujoco.MjData, unit: ArmUnit, closure: float) -> None:
    """Put the hand at ``closure`` in [0, 1] (0 open, 1 closed) at once, joints and control."""
    closure = float(np.clip(closure, 0.0, 1.0))
    for name in unit.hand_joints:
        j = model.joint(name)
        lo, hi = j.range
        # Every hand joint's range spans open..closed, and the couplings are linear through zero.
        data.qpos[j.qposadr[0]] = lo + closure * (hi - lo)
        data.qvel[j.dofadr[0]] = 0.0
    data.ctrl[model.actuator(unit.hand_actuator).id] = closure
