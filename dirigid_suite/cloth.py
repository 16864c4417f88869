"""Cloth domain: passing a single pole, covering two cylinders, and the pull-turn model-accuracy task.

Geometry follows the paper's scenarios (the authors' scene files, adapted to MuJoCo with z up). The
cloth is simulated at 2.5 cm vertex spacing (13 x 21 for 0.3 x 0.5 m, 17 x 17 for 0.4 x 0.4 m):
finer grids cost 2-5x more simulation time for the same behaviour. Each task is one scene function,
registered under its own name by :func:`~dirigid_suite.loading.scene` (see :mod:`dirigid_suite.rope`).
"""

from __future__ import annotations

import numpy as np
from dm_control.utils import containers

from dirigid_suite import parts
from dirigid_suite.loading import scene
from dirigid_suite.spec import ArmLayout, Bounds, GoalSpec, ObjectSpec, SceneSpec, ScriptSegment

SUITE = containers.TaggedTasks()
SCENES: dict = {}  # task name -> scene function, filled by @scene

# The paper prints 1.667; the authors' parameter files use 1.1667, which is what its figures show.
GAMMA_S = 1.1667


@scene(SUITE, SCENES, "control", "stretching")
def passing_single_pole() -> SceneSpec:
    """A 0.3 x 0.5 m cloth held at two corners is carried past a pole onto a low table (Fig. 7b)."""
    obj = ObjectSpec("cloth", size=(0.3, 0.5), count=(13, 21), center=(0.21, 0.0, 0.3005))
    xs = -0.375 + 0.025 * np.arange(8)
    ys = -0.2375 + 0.025 * np.arange(20)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    targets = np.stack([gx.ravel(), gy.ravel(), np.full(gx.size, 0.2005 + 0.005)], axis=1)
    return SceneSpec(
        object=obj,
        grippers=(
            parts.cloth_corner_gripper("left", obj, (0.06, -0.25)),
            parts.cloth_corner_gripper("right", obj, (0.06, 0.25)),
        ),
        obstacles=(
            parts.floor(0.0),
            parts.vertical_cylinder("pole", (0.0, 0.0, 0.32), 0.04, 0.7, style="pole"),
            parts.table(0.2005, (-0.28, 0.0), (0.105, 0.26), thickness=0.2005),
        ),
        # Success: laid flat on the table the cloth covers every target; allowed, 5% of the targets
        # times the cover distance (8 targets missed by up to 2.5 cm).
        goal=GoalSpec("cover", targets=targets, cover_distance=0.025, success_threshold=0.2),
        bounds=Bounds((-0.5, -0.4, 0.0), (0.45, 0.4, 0.6), 0.025),
        time_limit_steps=250,
        gamma_s=GAMMA_S,
        # Grippers start at the corners (0.075, -+0.235, 0.3) and carry the cloth past the pole onto
        # the low table (x -0.385..-0.175); bases on pedestals beside the path.
        arm_layout=ArmLayout(
            bases=(parts.arm_base((-0.14, -0.72, 0.05), 90.0), parts.arm_base((-0.14, 0.72, 0.05), -90.0)),
            hand_yaw=(90.0, -90.0),
            workspace=(((-0.4, -0.35, 0.22), (0.12, -0.06, 0.45)), ((-0.4, 0.06, 0.22), (0.12, 0.35, 0.45))),
        ),
    )


@scene(SUITE, SCENES, "control", "task_performance")
def covering_two_cylinders() -> SceneSpec:
    """A 0.4 x 0.4 m cloth held at two corners covers a standing and a lying cylinder (Fig. 9)."""
    obj = ObjectSpec("cloth", size=(0.4, 0.4), count=(17, 17), center=(-0.18, 0.0, 0.5105))
    stand_c, stand_r, stand_h = (-0.4, 0.0, 0.3505), 0.1, 0.3
    lie_c, lie_r = (-0.54, -0.005, 0.5705), 0.035
    disc = parts.disc_points((stand_c[0], stand_c[1], stand_c[2] + stand_h / 2), stand_r, stand_r / 8)
    # The lying cylinder's upper and far side: angles 150-360 deg, right-handed about +y from +x,
    # over the cloth's width.
    ang = np.deg2rad(np.arange(150, 361, 15))
    ys = lie_c[1] + np.arange(-0.2, 0.2001, 0.025)
    a, y = np.meshgrid(ang, ys, indexing="ij")
    ring = np.stack(
        [lie_c[0] + 0.0425 * np.cos(a).ravel(), y.ravel(), lie_c[2] - 0.0425 * np.sin(a).ravel()], axis=1
    )
    return SceneSpec(
        object=obj,
        grippers=(
            parts.cloth_corner_gripper("left", obj, (0.02, -0.2)),
            parts.cloth_corner_gripper("right", obj, (0.02, 0.2)),
        ),
        obstacles=(
            parts.floor(0.0),
            parts.vertical_cylinder("standing_cylinder", stand_c, stand_r, stand_h),
            parts.horizontal_cylinder_y("lying_cylinder", lie_c, lie_r, 0.8),
        ),
        # Success: the cloth (0.16 m^2) can drape the disc and the ring (0.09 m^2) whole; allowed, 5% of
        # the 452 targets times the cover distance (0.57 m).
        goal=GoalSpec("cover", targets=np.concatenate([disc, ring]), cover_distance=0.025,
                      success_threshold=0.57),
        bounds=Bounds((-0.7, -0.45, 0.1), (0.2, 0.45, 0.8), 0.03),
        time_limit_steps=350,
        gamma_s=GAMMA_S,
        # Grippers start at the corners (0.005, -+0.185, 0.51) and draw the cloth over the standing
        # cylinder and down the far side of the lying one (x -0.54, top z 0.61).
        arm_layout=ArmLayout(
            bases=(parts.arm_base((-0.33, -0.7, 0.26), 90.0), parts.arm_base((-0.33, 0.7, 0.26), -90.0)),
            hand_yaw=(90.0, -90.0),
            workspace=(((-0.7, -0.26, 0.48), (0.02, -0.12, 0.72)), ((-0.7, 0.12, 0.48), (0.02, 0.26, 0.72))),
        ),
    )


@scene(SUITE, SCENES, "model_accuracy")
def pull_turn() -> SceneSpec:
    """Model accuracy (Fig. 5): a cloth on a table, pulled by one edge, turned over, pulled back."""
    obj = ObjectSpec("cloth", size=(0.3, 0.5), count=(13, 21), center=(0.0, 0.0, 0.7025))
    v = 0.002
    pull = (v, 0, 0, 0, 0, 0)
    # Turning: each gripper rotates about +y (lifting the cloth behind it) while rising 1 mm a step.
    turn = (0, 0, 0.001, 0, 0.05, 0)
    back = (-v, 0, 0, 0, 0, 0)
    return SceneSpec(
        object=obj,
        grippers=(
            parts.cloth_corner_gripper("left", obj, (0.15, -0.25)),
            parts.cloth_corner_gripper("right", obj, (0.15, 0.25)),
        ),
        obstacles=(parts.table(0.7, (0.4, 0.0), (1.0, 0.5)),),
        goal=GoalSpec("none"),
        # The turn commands 0.05 rad per step (the paper's script): the step bound and the rotation
        # bound must admit it as written.
        d_max=0.06,
        max_rotation=0.05,
        bounds=Bounds((-0.6, -0.5, 0.65), (1.4, 0.5, 1.0), 0.05),
        time_limit_steps=550,
        gamma_s=GAMMA_S,
        script=(
            ScriptSegment(230, pull + pull, "pull"),
            ScriptSegment(63, turn + turn, "turn"),
            ScriptSegment(257, back + back, "pull back"),
        ),
        # The grippers pull the edge 0.46 m along +x, turn half a turn about y and pull back 0.51 m;
        # bases beside the table on pedestals. A half turn about a horizontal axis through a point
        # 2.5-66 mm above the table swings any hand of this size under the table top: the arm follows
        # the pull and the first 22 steps (1.1 rad) of the turn, then its hand meets the table.
        arm_layout=ArmLayout(
            bases=(parts.arm_base((0.34, -0.72, 0.7), 90.0), parts.arm_base((0.34, 0.72, 0.7), -90.0)),
            reachable_steps=252,
        ),
    )
