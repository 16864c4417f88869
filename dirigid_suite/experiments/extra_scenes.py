"""Scenes nobody tuned for: built with :class:`~dirigid_suite.spec.SceneSpec` as a user would.

They test that stretching avoidance holds beyond the paper's registered scenes (run by
``tools/stretching.py --scenes extra``). Each is a few lines of scene data on the public scene
parts; none was adjusted after seeing a controller's result.

- ``rope_box_edge``: a rope held above a box, to be draped over it (cover points down both
  sides): it is caught on the box's edges.
- ``rope_diagonal_drag``: a rope on a table dragged diagonally past a short cylinder that catches
  its middle.
- ``cloth_two_poles``: a cloth carried past two poles onto a low table.
- ``rope_one_gripper_pole``: one gripper drags a rope on a table round a pole (no gripper pair:
  only the obstacle contact can anchor the stretch).
- ``cloth_drape_box``: a cloth held flat above a box, half over it, to be draped onto it.
"""

from __future__ import annotations

import numpy as np

from dirigid_suite import parts
from dirigid_suite.spec import Bounds, GoalSpec, ObjectSpec, Obstacle, SceneSpec

ROPE_GAMMA_S = 1.1
CLOTH_GAMMA_S = 1.1667


def _line(start, end, count: int) -> np.ndarray:
    return np.linspace(np.asarray(start, float), np.asarray(end, float), count)


def rope_box_edge() -> SceneSpec:
    obj = ObjectSpec("rope", size=(0.6,), count=(31,), center=(0.0, 0.0, 1.03), axis=(1.0, 0.0, 0.0))
    box = Obstacle("box", "box", (0.0, 0.0, 0.85), (0.1, 0.15, 0.15))
    # Down both side faces of the box (x = +-0.1) and along its top: the rope over the box.
    targets = np.concatenate([
        _line((-0.108, 0.0, 0.98), (-0.108, 0.0, 0.86), 5),
        _line((-0.08, 0.0, 1.008), (0.08, 0.0, 1.008), 5),
        _line((0.108, 0.0, 0.98), (0.108, 0.0, 0.86), 5),
    ])
    return SceneSpec(
        name="extra.rope_box_edge", object=obj,
        grippers=(parts.rope_end_gripper("left", obj, 0), parts.rope_end_gripper("right", obj, 1)),
        obstacles=(parts.table(0.7, (0.0, 0.0), (0.5, 0.5)), box),
        goal=GoalSpec("cover", targets=targets, cover_distance=0.02, success_threshold=0.02),
        bounds=Bounds((-0.45, -0.35, 0.7), (0.45, 0.35, 1.3), 0.025), time_limit_steps=400,
        gamma_s=ROPE_GAMMA_S,
    )


def rope_diagonal_drag() -> SceneSpec:
    obj = ObjectSpec("rope", size=(0.5,), count=(26,), center=(0.0, 0.0, 0.73), axis=(0.0, 1.0, 0.0))
    post = parts.vertical_cylinder("post", (0.12, 0.1, 0.725), 0.03, 0.05)
    # A line on the table beyond the post, diagonal from the rope's start.
    targets = _line((0.3, 0.0, 0.705), (0.3, 0.4, 0.705), 9)
    return SceneSpec(
        name="extra.rope_diagonal_drag", object=obj,
        grippers=(parts.rope_end_gripper("low", obj, 0), parts.rope_end_gripper("high", obj, 1)),
        obstacles=(parts.table(0.7, (0.15, 0.15), (0.6, 0.6)), post),
        goal=GoalSpec("cover", targets=targets, cover_distance=0.02, success_threshold=0.02),
        bounds=Bounds((-0.35, -0.4, 0.7), (0.6, 0.7, 1.0), 0.025), time_limit_steps=400,
        gamma_s=ROPE_GAMMA_S,
    )


def cloth_two_poles() -> SceneSpec:
    obj = ObjectSpec("cloth", size=(0.3, 0.4), count=(13, 17), center=(0.21, 0.0, 0.3005))
    xs = -0.375 + 0.025 * np.arange(8)
    ys = -0.1875 + 0.025 * np.arange(16)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    targets = np.stack([gx.ravel(), gy.ravel(), np.full(gx.size, 0.2055)], axis=1)
    return SceneSpec(
        name="extra.cloth_two_poles", object=obj,
        grippers=(parts.cloth_corner_gripper("left", obj, (0.06, -0.2)),
                  parts.cloth_corner_gripper("right", obj, (0.06, 0.2))),
        obstacles=(
            parts.floor(0.0),
            parts.vertical_cylinder("pole_a", (0.0, -0.1, 0.32), 0.03, 0.7, style="pole"),
            parts.vertical_cylinder("pole_b", (0.0, 0.1, 0.32), 0.03, 0.7, style="pole"),
            parts.table(0.2005, (-0.28, 0.0), (0.105, 0.22), thickness=0.2005),
        ),
        goal=GoalSpec("cover", targets=targets, cover_distance=0.025, success_threshold=0.5),
        bounds=Bounds((-0.5, -0.35, 0.0), (0.45, 0.35, 0.6), 0.025), time_limit_steps=250,
        gamma_s=CLOTH_GAMMA_S,
    )


def rope_one_gripper_pole() -> SceneSpec:
    obj = ObjectSpec("rope", size=(0.5,), count=(26,), center=(0.0, 0.0, 0.73), axis=(1.0, 0.0, 0.0))
    pole = parts.vertical_cylinder("pole", (0.1, 0.06, 0.85), 0.025, 0.3)
    # Round the far side of the pole and on past it: the rope must bend round it.
    ang = np.linspace(-0.5 * np.pi, 0.5 * np.pi, 7)
    ring = np.stack([0.1 + 0.035 * np.cos(ang), 0.06 + 0.035 * np.sin(ang), np.full(7, 0.705)], axis=1)
    tail = _line((0.1, 0.13, 0.705), (-0.1, 0.2, 0.705), 5)
    return SceneSpec(
        name="extra.rope_one_gripper_pole", object=obj,
        grippers=(parts.rope_end_gripper("puller", obj, 1),),
        obstacles=(parts.table(0.7, (0.0, 0.1), (0.6, 0.6)), pole),
        goal=GoalSpec("cover", targets=np.concatenate([ring, tail]), cover_distance=0.02, success_threshold=0.02),
        bounds=Bounds((-0.5, -0.4, 0.7), (0.5, 0.6, 1.0), 0.025), time_limit_steps=400,
        gamma_s=ROPE_GAMMA_S,
    )


def cloth_drape_box() -> SceneSpec:
    obj = ObjectSpec("cloth", size=(0.3, 0.3), count=(13, 13), center=(0.0, 0.0, 0.95))
    box = Obstacle("box", "box", (0.0, -0.15, 0.8), (0.15, 0.15, 0.1))  # top at 0.9, under half the cloth
    xs = np.linspace(-0.125, 0.125, 6)
    top = np.stack([np.repeat(xs, 4), np.tile(np.linspace(-0.28, -0.04, 4), 6), np.full(24, 0.905)], axis=1)
    side = np.stack([xs, np.full(6, 0.005), np.full(6, 0.85)], axis=1)  # down the box's +y face
    return SceneSpec(
        name="extra.cloth_drape_box", object=obj,
        grippers=(parts.cloth_corner_gripper("left", obj, (-0.15, 0.15)),
                  parts.cloth_corner_gripper("right", obj, (0.15, 0.15))),
        obstacles=(parts.table(0.7, (0.0, 0.0), (0.5, 0.5)), box),
        goal=GoalSpec("cover", targets=np.concatenate([top, side]), cover_distance=0.025, success_threshold=0.5),
        bounds=Bounds((-0.4, -0.45, 0.7), (0.4, 0.4, 1.2), 0.025), time_limit_steps=250,
        gamma_s=CLOTH_GAMMA_S,
    )


EXTRA_SCENES = {
    "rope_box_edge": rope_box_edge,
    "rope_diagonal_drag": rope_diagonal_drag,
    "cloth_two_poles": cloth_two_poles,
    "rope_one_gripper_pole": rope_one_gripper_pole,
    "cloth_drape_box": cloth_drape_box,
}
