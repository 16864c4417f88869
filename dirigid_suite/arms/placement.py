"""Base placement of the arm mode: where each arm of a scene stands.

:data:`LAYOUTS` holds one row per registered task: base poses chosen so that the task's workspace
(the scripted path of the pull-turn tasks, a box of grasp positions per gripper for the control
tasks) is reachable with the start orientation, joints clear of their limits and links clear of
obstacles (``tests/test_arm_tasks.py`` checks every row by IK against :func:`workspace_targets`).
Other scenes get :func:`default_layout`.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from dirigid_suite.arms.frames import R_OFF, _quat_of, _start_frames
from dirigid_suite.arms.model import ArmBase
from dirigid_suite.grippers import apply_rotation, quat_to_rot
from dirigid_suite.spec import SceneSpec

Vec3 = tuple[float, float, float]


def _yaw(deg: float) -> tuple[float, float, float, float]:
    """wxyz quaternion of a base turned ``deg`` degrees about z (its x axis then points that way)."""
    a = np.deg2rad(deg) / 2
    return (float(np.cos(a)), 0.0, 0.0, float(np.sin(a)))


@dataclasses.dataclass(frozen=True)
class ArmLayout:
    """Where the arms of one scene stand.

    Attributes:
        bases: per gripper, the pose of its arm's base (world frame; x axis: where the arm reaches).
        hand_yaw: per gripper, the hand's turn about its approach axis relative to the gripper frame
            [deg] (0: the fingers close along the gripper's y axis). Chosen so that joint 7 starts
            near the middle of its range.
        workspace: per gripper, ``(low, high)`` corners of the box of gripper origins the bases were
            chosen to reach with the start orientation; ``None`` for scripted scenes, whose path is
            the workspace.
        reachable_steps: for a scripted scene, how many steps of the script the arms can follow
            without the hand entering an obstacle (``None``: all of it).
    """

    bases: tuple[ArmBase, ...]
    hand_yaw: tuple[float, ...] | None = None
    workspace: tuple[tuple[Vec3, Vec3], ...] | None = None
    reachable_steps: int | None = None

    def hand_offsets(self) -> np.ndarray:
        """(G, 3, 3) grasp-site frame in each gripper frame: ``R_OFF R_z(hand_yaw)``."""
        yaws = self.hand_yaw if self.hand_yaw is not None else (0.0,) * len(self.bases)
        return np.stack([R_OFF @ quat_to_rot(np.array(_yaw(a))) for a in yaws])


# One row per registered task. Bases stand at table-top height (rope tasks, pull-turn tasks) or
# 0.25 m below the object (cloth tasks on the floor), 0.4-0.6 m from the gripper's start, so that the
# grasp points stay 0.4-0.7 m from the base horizontally over the whole workspace: the hand-down
# reach of the arm without folding the elbow past its limit or stretching it straight. Where the
# table is too small for that, the base stands beside it on a pedestal.
LAYOUTS: dict[str, ArmLayout] = {
    # Grippers start at the rope ends (-0.23, 0, 1.0) and (0.35, 0, 1.0) and carry them around the
    # cylinder (axis (0, 0.1575), r 0.15) to its sides; bases on pedestals beyond the table's -x and
    # +x edges.
    "rope.wrapping_cylinder": ArmLayout(
        bases=(ArmBase((-0.8, 0.12, 0.7), _yaw(0.0)), ArmBase((0.82, 0.12, 0.7), _yaw(180.0))),
        hand_yaw=(180.0, 0.0),
        workspace=(((-0.4, -0.08, 0.9), (-0.15, 0.32, 1.1)), ((0.15, -0.08, 0.9), (0.42, 0.32, 1.1))),
    ),
    # The rope ends start at (0.7, 0.11, 0.8) and (0.7, 0.89, 0.8) and are laid on the Z path's tails
    # beside the boxes; bases on pedestals beyond the table's -y and +y edges.
    "rope.matching_zig_path": ArmLayout(
        bases=(ArmBase((0.6, -0.35, 0.7), _yaw(90.0)), ArmBase((0.8, 1.35, 0.7), _yaw(-90.0))),
        hand_yaw=(90.0, -90.0),
        # The path's tails run 1 cm from the boxes, inside the wrist's 6 cm radius: with the hand
        # pointing down the wrist stays 7 cm off the boxes' faces (a tilted hand gets closer).
        workspace=(((0.45, 0.05, 0.72), (0.75, 0.17, 0.86)), ((0.65, 0.83, 0.72), (0.95, 0.95, 0.86))),
    ),
    # One gripper pulls the rope end 0.86 m along +x, turns 3 rad about z and pulls back 1.02 m. Joint 7
    # turns with the hand; the base faces -y so that it runs +0.7 -> +2.2 (pull) -> -0.8 (turn) ->
    # -2.1 rad (pull back), inside its +-3.05 rad range. (The script turns at 5 rad/s, above joint 7's
    # published 3.1 rad/s: the arm follows the turn late, see tools/arm_tracking.py.)
    "rope.pull_turn": ArmLayout(bases=(ArmBase((0.74, 0.5, 0.7), _yaw(-90.0)),)),
    # Grippers start at the corners (0.075, -+0.235, 0.3) and carry the cloth past the pole onto the
    # low table (x -0.385..-0.175); bases on pedestals beside the path.
    "cloth.passing_single_pole": ArmLayout(
        bases=(ArmBase((-0.14, -0.72, 0.05), _yaw(90.0)), ArmBase((-0.14, 0.72, 0.05), _yaw(-90.0))),
        hand_yaw=(90.0, -90.0),
        workspace=(((-0.4, -0.35, 0.22), (0.12, -0.06, 0.45)), ((-0.4, 0.06, 0.22), (0.12, 0.35, 0.45))),
    ),
    # Grippers start at the corners (0.005, -+0.185, 0.51) and draw the cloth over the standing
    # cylinder and down the far side of the lying one (x -0.54, top z 0.61).
    "cloth.covering_two_cylinders": ArmLayout(
        bases=(ArmBase((-0.33, -0.7, 0.26), _yaw(90.0)), ArmBase((-0.33, 0.7, 0.26), _yaw(-90.0))),
        hand_yaw=(90.0, -90.0),
        workspace=(((-0.7, -0.26, 0.48), (0.02, -0.12, 0.72)), ((-0.7, 0.12, 0.48), (0.02, 0.26, 0.72))),
    ),
    # The grippers pull the edge 0.46 m along +x, turn half a turn about y and pull back 0.51 m; bases
    # beside the table on pedestals. A half turn about a horizontal axis through a point 2.5-66 mm
    # above the table swings any hand of this size under the table top: the arm follows the pull
    # and the first 22 steps (1.1 rad) of the turn, then its hand meets the table.
    "cloth.pull_turn": ArmLayout(
        bases=(ArmBase((0.34, -0.72, 0.7), _yaw(90.0)), ArmBase((0.34, 0.72, 0.7), _yaw(-90.0))),
        reachable_steps=252,
    ),
}


def default_layout(spec: SceneSpec) -> ArmLayout:
    """Bases for a scene without a row in :data:`LAYOUTS`: each 0.55 m from its gripper's start,
    horizontally away from the object's centre, 0.25 m below the gripper, facing it."""
    center = np.asarray(spec.object.center, dtype=float)
    bases, yaws = [], []
    for g, grip in enumerate(spec.grippers):
        p = np.asarray(grip.pos, dtype=float)
        away = (p - center)[:2]
        if np.linalg.norm(away) < 1e-6:
            away = np.array([0.0, -1.0 if g == 0 else 1.0])
        away = away / np.linalg.norm(away)
        xy = p[:2] + 0.55 * away
        heading = float(np.degrees(np.arctan2(-away[1], -away[0])))
        bases.append(ArmBase((float(xy[0]), float(xy[1]), float(p[2] - 0.25)), _yaw(heading)))
        # Joint 7 sits near the middle of its range when the hand's yaw offsets the arm's heading.
        yaws.append(float((180.0 - heading + 180.0) % 360.0 - 180.0))
    return ArmLayout(tuple(bases), hand_yaw=tuple(yaws))


def arm_layout(spec: SceneSpec) -> ArmLayout:
    """The layout of ``spec``: its row of :data:`LAYOUTS` when ``spec`` is that registered scene
    (same name and gripper start poses), otherwise :func:`default_layout`.

    A user's variant of a registered scene (``spec.replace(grippers=...)``) keeps the name but may
    start its grippers elsewhere: the registered bases would not fit it.
    """
    layout = LAYOUTS.get(spec.name) if _is_registered(spec) else None
    layout = layout or default_layout(spec)
    if len(layout.bases) != len(spec.grippers):
        raise ValueError(f"{spec.name}: {len(layout.bases)} arm bases for {len(spec.grippers)} grippers")
    return layout



def _is_registered(spec: SceneSpec) -> bool:
    from dirigid_suite import cloth, rope  # the registered scenes (loaded on demand: no cycle)

    domain, _, task = spec.name.partition(".")
    scenes = {"rope": rope.SCENES, "cloth": cloth.SCENES}.get(domain, {})
    if task not in scenes:
        return False
    registered = scenes[task]()
    return [(g.pos, g.quat) for g in registered.grippers] == [(g.pos, g.quat) for g in spec.grippers]


def workspace_targets(spec: SceneSpec, every: int = 10) -> list[tuple[np.ndarray, np.ndarray]]:
    """Per gripper, gripper-origin poses the layout must reach: positions (N, 3), rotations (N, 3, 3).

    For a scripted scene, every ``every``-th pose along the reachable part of the script; otherwise the
    corners and centre of the layout's workspace box, with the start orientation (start pose first).
    """
    pos0, rot0 = _start_frames(spec)
    layout = arm_layout(spec)
    out = []
    for g in range(len(spec.grippers)):
        if spec.script:
            pos, rot = [pos0[g]], [rot0[g]]
            p, q = pos0[g].copy(), _quat_of(rot0[g])
            dqs = np.concatenate([np.tile(np.asarray(seg.dq, float)[6 * g: 6 * g + 6], (seg.steps, 1))
                                  for seg in spec.script])
            for k, dq in enumerate(dqs[: layout.reachable_steps], start=1):
                p, q = p + dq[:3], apply_rotation(q, dq[3:])
                if k % every == 0:
                    pos.append(p.copy())
                    rot.append(quat_to_rot(q))
            out.append((np.array(pos), np.array(rot)))
        elif layout.workspace is not None:
            lo, hi = (np.asarray(c, float) for c in layout.workspace[g])
            corners = np.array([[(lo, hi)[b >> i & 1][i] for i in range(3)] for b in range(8)])
            pos = np.vstack([pos0[g], (lo + hi) / 2, corners])
            out.append((pos, np.repeat(rot0[g][None], len(pos), axis=0)))
        else:
            out.append((pos0[g][None], rot0[g][None]))
    return out
