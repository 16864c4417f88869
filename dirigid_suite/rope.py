"""Rope domain: wrapping a cylinder, matching a zig path, and the pull-turn model-accuracy task.

Geometry follows the paper's scenarios (the authors' scene files, adapted to MuJoCo with z up). Each
task is one scene function, registered under its own name by :func:`~dirigid_suite.loading.scene`:
``wrapping_cylinder()`` returns the :class:`SceneSpec` named ``"rope.wrapping_cylinder"`` and
``SUITE["wrapping_cylinder"]`` builds its environment. Arm bases (``arm_layout``): see
:mod:`dirigid_suite.arms.placement` for how they were chosen.
"""

from __future__ import annotations

import numpy as np
from dm_control.utils import containers

from dirigid_suite import parts
from dirigid_suite.geometry import Obstacle
from dirigid_suite.loading import scene
from dirigid_suite.spec import ArmLayout, Bounds, GoalSpec, ObjectSpec, SceneSpec, ScriptSegment

SUITE = containers.TaggedTasks()
SCENES: dict = {}  # task name -> scene function, filled by @scene

GAMMA_S = 1.1  # the paper's stretching-detection ratio for rope


@scene(SUITE, SCENES, "control", "stretching")
def wrapping_cylinder() -> SceneSpec:
    """A 0.58 m rope held at both ends wraps the side of a vertical cylinder (paper Fig. 7a)."""
    obj = ObjectSpec("rope", size=(0.58,), count=(30,), center=(0.06, 0.0, 1.0), axis=(1.0, 0.0, 0.0))
    cyl_center, cyl_r, cyl_h = (0.0, 0.1575, 1.05), 0.15, 0.7
    # 21 angles x 8 heights on radius 0.155, heights within +-H/8 of the rope's height.
    targets = parts.ring_points(
        cyl_center[:2], 0.155, np.linspace(0, 2 * np.pi, 21, endpoint=False),
        np.linspace(1.0 - cyl_h / 8, 1.0 + cyl_h / 8, 8),
    )
    return SceneSpec(
        object=obj,
        grippers=(parts.rope_end_gripper("left", obj, 0), parts.rope_end_gripper("right", obj, 1)),
        obstacles=(
            parts.table(0.7, (0.06, 0.15), (0.6, 0.6)),
            parts.vertical_cylinder("cylinder", cyl_center, cyl_r, cyl_h),
        ),
        # Success: within 5% of the targets times the cover distance (0.21 m) of the best the rope can do,
        # wrapped level against the cylinder at z = 1.0 (12.41 m: it reaches 60% round, 3 of 8 heights).
        goal=GoalSpec("cover", targets=targets, cover_distance=0.025, success_threshold=12.6),
        bounds=Bounds((-0.45, -0.3, 0.7), (0.55, 0.6, 1.3), 0.025),
        time_limit_steps=600,
        gamma_s=GAMMA_S,
        # The rope passes 2.5 mm from the cylinder: seeds move it less toward it (y) than along it.
        start_offset=(0.01, 0.002, 0.01),
        # Grippers start at the rope ends (-0.23, 0, 1.0) and (0.35, 0, 1.0) and carry them around the
        # cylinder (axis (0, 0.1575), r 0.15) to its sides; bases on pedestals beyond the table's -x
        # and +x edges.
        arm_layout=ArmLayout(
            bases=(parts.arm_base((-0.8, 0.12, 0.7), 0.0), parts.arm_base((0.82, 0.12, 0.7), 180.0)),
            hand_yaw=(180.0, 0.0),
            workspace=(((-0.4, -0.08, 0.9), (-0.15, 0.32, 1.1)), ((0.15, -0.08, 0.9), (0.42, 0.32, 1.1))),
        ),
    )


def zig_path_targets(center_xy=(0.7, 0.5), z: float = 0.71, spacing: float = 0.02) -> np.ndarray:
    """(39, 3) Z-shaped target path ordered from its -y end to its +y end."""
    u = np.array([0.1, 0.26, 0.0])
    u /= np.linalg.norm(u)
    c = np.array([center_xy[0], center_xy[1], z])
    diagonal = c + spacing * np.arange(-14, 15)[:, None] * u
    x = np.array([1.0, 0.0, 0.0])
    low_tail = diagonal[0] - spacing * np.arange(5, 0, -1)[:, None] * x  # continues -x from the -y end
    high_tail = diagonal[-1] + spacing * np.arange(1, 6)[:, None] * x  # continues +x from the +y end
    return np.concatenate([low_tail, diagonal, high_tail])


@scene(SUITE, SCENES, "control", "task_performance")
def matching_zig_path() -> SceneSpec:
    """A 0.78 m rope held at both ends is laid onto a Z path on the table between two boxes (Fig. 8)."""
    obj = ObjectSpec("rope", size=(0.78,), count=(40,), center=(0.7, 0.5, 0.8), axis=(0.0, 1.0, 0.0))
    targets = zig_path_targets()
    # Fixed correspondence: targets ordered along the path, matched to rope points in order.
    corr = tuple(int(round(k * (obj.count[0] - 1) / (len(targets) - 1))) for k in range(len(targets)))
    return SceneSpec(
        object=obj,
        grippers=(parts.rope_end_gripper("low", obj, 0), parts.rope_end_gripper("high", obj, 1)),
        obstacles=(
            parts.table(0.7, (0.7, 0.5), (0.6, 0.6)),
            Obstacle("box_a", "box", (0.9, 0.65, 0.8), (0.1, 0.1, 0.2)),
            Obstacle("box_b", "box", (0.5, 0.35, 0.8), (0.1, 0.1, 0.2)),
        ),
        # Success: the uncovered targets sum to under 0.1 m (a few points just off the path).
        goal=GoalSpec("match", targets=targets, correspondence=corr, cover_distance=0.025,
                      success_threshold=0.1),
        bounds=Bounds((0.2, 0.0, 0.7), (1.2, 1.0, 1.1), 0.025),
        time_limit_steps=550,
        gamma_s=GAMMA_S,
        # The rope ends start at (0.7, 0.11, 0.8) and (0.7, 0.89, 0.8) and are laid on the Z path's
        # tails beside the boxes; bases on pedestals beyond the table's -y and +y edges.
        arm_layout=ArmLayout(
            bases=(parts.arm_base((0.6, -0.35, 0.7), 90.0), parts.arm_base((0.8, 1.35, 0.7), -90.0)),
            hand_yaw=(90.0, -90.0),
            # The path's tails run 1 cm from the boxes, inside the wrist's 6 cm radius: with the hand
            # pointing down the wrist stays 7 cm off the boxes' faces (a tilted hand gets closer).
            workspace=(((0.45, 0.05, 0.72), (0.75, 0.17, 0.86)), ((0.65, 0.83, 0.72), (0.95, 0.95, 0.86))),
        ),
    )


@scene(SUITE, SCENES, "model_accuracy")
def pull_turn() -> SceneSpec:
    """Model accuracy (Fig. 4): a rope on a table, pulled by one end, turned, and pulled back."""
    obj = ObjectSpec("rope", size=(0.78,), count=(40,), center=(0.0, 0.0, 0.7055), axis=(1.0, 0.0, 0.0))
    v = 0.002
    script = (
        ScriptSegment(430, (v, 0, 0, 0, 0, 0), "pull"),
        ScriptSegment(60, (0, 0, 0, 0, 0, 0.05), "turn"),
        ScriptSegment(510, (-v, 0, 0, 0, 0, 0), "pull back"),
    )
    return SceneSpec(
        object=obj,
        grippers=(parts.rope_end_gripper("puller", obj, 1),),
        obstacles=(parts.table(0.7, (0.6, 0.0), (1.3, 0.6)),),
        goal=GoalSpec("none"),
        # The turn commands 0.05 rad per step (the paper's script): the step bound and the rotation
        # bound must admit it as written.
        d_max=0.06,
        max_rotation=0.05,
        bounds=Bounds((-0.7, -0.6, 0.65), (1.9, 0.6, 1.0), 0.05),
        time_limit_steps=1000,
        gamma_s=GAMMA_S,
        script=script,
        # One gripper pulls the rope end 0.86 m along +x, turns 3 rad about z and pulls back 1.02 m.
        # Joint 7 turns with the hand; the base faces -y so that it runs +0.7 -> +2.2 (pull) -> -0.8
        # (turn) -> -2.1 rad (pull back), inside its +-3.05 rad range. (The script turns at 5 rad/s,
        # above joint 7's published 3.1 rad/s: the arm follows the turn late, see
        # tools/arm_tracking.py.)
        arm_layout=ArmLayout(bases=(parts.arm_base((0.74, 0.5, 0.7), -90.0),)),
    )
