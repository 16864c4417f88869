"""Robot arms for the task suite: iiwa-like 7-DoF arms with three-finger hands, and an IK tracker.

``add_arms`` composes arm+hand units into a scene's ``mujoco.MjSpec``; ``ArmTracker`` turns the
tasks' gripper pose commands into servo targets by damped-least-squares differential IK. ``ArmBase``
(where an arm stands) is scene data, defined in :mod:`dirigid_suite.spec` and re-exported here.
"""

from dirigid_suite.spec import ArmBase

from .ik import ArmTracker, LinkDistances, TrackerConfig, TrackerResult, rotation_error, site_pose
from .model import (
    HAND_XML,
    IIWA_XML,
    NOMINAL_QPOS,
    ArmUnit,
    add_arms,
    robot_asset,
    servo_gains,
    set_arm_qpos,
    set_hand,
    unit_names,
    unit_spec,
)

__all__ = [
    "HAND_XML",
    "IIWA_XML",
    "NOMINAL_QPOS",
    "ArmBase",
    "ArmTracker",
    "ArmUnit",
    "LinkDistances",
    "TrackerConfig",
    "TrackerResult",
    "add_arms",
    "robot_asset",
    "servo_gains",
    "rotation_error",
    "set_arm_qpos",
    "set_hand",
    "site_pose",
    "unit_names",
    "unit_spec",
]
