"""Rope domain: wrapping a cylinder, matching a zig path, and the pull-turn model-accuracy task.

Geometry follows the paper's scenarios (the authors' scene files, adapted to MuJoCo with z up).
"""

from __future__ import annotations

import numpy as np
from dm_control.utils import containers

from dirigid_suite import scene_parts as parts
from dirigid_suite.loading import task_factory
from dirigid_suite.spec import Bounds, GoalSpec, ObjectSpec, Obstacle, SceneSpec, ScriptSegment

SUITE = containers.TaggedTasks()

GAMMA_S = 1.1  # the paper's stretching-detection ratio for rope


def wrapping_cylinder_scene() -> SceneSpec:
    """A 0.58 m rope held at both ends wraps the side of a vertical cylinder (paper Fig. 7a)."""
    obj = ObjectSpec("rope", size=(0.58,), count=(30,), center=(0.06, 0.0, 1.0), axis=(1.0, 0.0, 0.0))
    cyl_center, cyl_r, cyl_h = (0.0, 0.1575, 1.05), 0.15, 0.7
    # 21 angles x 8 heights on radius 0.155, heights within +-H/8 of the rope's height.
    targets = parts.ring_points(
        cyl_center[:2], 0.155, np.linspace(0, 2 * np.pi, 21, endpoint=False),
        np.linspace(1.0 - cyl_h / 8, 1.0 + cyl_h / 8, 8),
    )
    return SceneSpec(
        name="rope.wrapping_cylinder",
        object=obj,
        grippers=(parts.rope_end_gripper("left", obj, 0), parts.rope_end_gripper("right", obj, 1)),
        obstacles=(
            parts.table(0.7, (0.06, 0.15), (0.6, 0.6)),
            parts.vertical_cylinder("cylinder", cyl_center, cyl_r, cyl_h),
        ),
        goal=GoalSpec("cover", targets=targets, cover_distance=0.025, success_threshold=0.0),
        bounds=Bounds((-0.45, -0.3, 0.7), (0.55, 0.6, 1.3), 0.025),
        time_limit_steps=600,
        gamma_s=GAMMA_S,
        # The rope passes 2.5 mm from the cylinder: seeds move it less toward it (y) than along it.
        start_offset=(0.01, 0.002, 0.01),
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


def matching_zig_path_scene() -> SceneSpec:
    """A 0.78 m rope held at both ends is laid onto a Z path on the table between two boxes (Fig. 8)."""
    obj = ObjectSpec("rope", size=(0.78,), count=(40,), center=(0.7, 0.5, 0.8), axis=(0.0, 1.0, 0.0))
    targets = zig_path_targets()
    # Fixed correspondence: targets ordered along the path, matched to rope points in order.
    corr = tuple(int(round(k * (obj.count[0] - 1) / (len(targets) - 1))) for k in range(len(targets)))
    return SceneSpec(
        name="rope.matching_zig_path",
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
    )


def pull_turn_scene() -> SceneSpec:
    """Model accuracy (Fig. 4): a rope on a table, pulled by one end, turned, and pulled back."""
    obj = ObjectSpec("rope", size=(0.78,), count=(40,), center=(0.0, 0.0, 0.7055), axis=(1.0, 0.0, 0.0))
    v = 0.002
    script = (
        ScriptSegment(430, (v, 0, 0, 0, 0, 0), "pull"),
        ScriptSegment(60, (0, 0, 0, 0, 0, 0.05), "turn"),
        ScriptSegment(510, (-v, 0, 0, 0, 0, 0), "pull back"),
    )
    return SceneSpec(
        name="rope.pull_turn",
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
    )


SCENES = {
    "wrapping_cylinder": wrapping_cylinder_scene,
    "matching_zig_path": matching_zig_path_scene,
    "pull_turn": pull_turn_scene,
}


wrapping_cylinder = task_factory(SUITE, SCENES, "wrapping_cylinder", ("control", "stretching"))
matching_zig_path = task_factory(SUITE, SCENES, "matching_zig_path", ("control", "task_performance"))
pull_turn = task_factory(SUITE, SCENES, "pull_turn", ("model_accuracy",))
