"""Base placement of the arm mode: where each arm of a scene stands.

A scene carries its own arm layout (:attr:`dirigid_suite.spec.SceneSpec.arm_layout`, bound to its
grippers' start poses); every registered scene has one, next to its data in
:mod:`dirigid_suite.rope` / :mod:`dirigid_suite.cloth`. Those bases were chosen so that the task's
workspace (the scripted path of the pull-turn tasks, a box of grasp positions per gripper for the
control tasks) is reachable with the start orientation, joints clear of their limits and links clear
of obstacles (``tests/test_arm_tasks.py`` checks every registered layout by IK against
:func:`workspace_targets`). They stand at table-top height (rope tasks, pull-turn tasks) or 0.25 m
below the object (cloth tasks on the floor), 0.4-0.6 m from the gripper's start, so that the grasp
points stay 0.4-0.7 m from the base horizontally over the whole workspace: the hand-down reach of
the arm without folding the elbow past its limit or stretching it straight. Where the table is too
small for that, the base stands beside it on a pedestal.

A scene without a layout, or one whose grippers no longer start where its layout was made for (a
user's ``spec.replace(grippers=...)``), gets :func:`default_layout`.
"""

from __future__ import annotations

import numpy as np

from dirigid_suite.arms.frames import rot_to_quat, start_frames
from dirigid_suite.grippers import apply_rotation, quat_to_rot
from dirigid_suite.parts import arm_base
from dirigid_suite.spec import ArmLayout, SceneSpec


def default_layout(spec: SceneSpec) -> ArmLayout:
    """Bases for a scene without a fitting layout: each 0.55 m from its gripper's start,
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
        bases.append(arm_base((float(xy[0]), float(xy[1]), float(p[2] - 0.25)), heading))
        # Joint 7 sits near the middle of its range when the hand's yaw offsets the arm's heading.
        yaws.append(float((180.0 - heading + 180.0) % 360.0 - 180.0))
    return ArmLayout(tuple(bases), hand_yaw=tuple(yaws))


def arm_layout(spec: SceneSpec) -> ArmLayout:
    """The layout of ``spec``: its own :attr:`~dirigid_suite.spec.SceneSpec.arm_layout` when that
    fits its grippers' start poses, otherwise :func:`default_layout`.

    A user's variant of a registered scene (``spec.replace(grippers=...)``) keeps the registered
    layout but may start its grippers elsewhere: the registered bases would not fit it.
    """
    layout = spec.arm_layout
    if layout is not None and layout.fits(spec.grippers):
        return layout
    return default_layout(spec)


def workspace_targets(spec: SceneSpec, every: int = 10) -> list[tuple[np.ndarray, np.ndarray]]:
    """Per gripper, gripper-origin poses the layout must reach: positions (N, 3), rotations (N, 3, 3).

    For a scripted scene, every ``every``-th pose along the reachable part of the script; otherwise the
    corners and centre of the layout's workspace box, with the start orientation (start pose first).
    """
    pos0, rot0 = start_frames(spec)
    layout = arm_layout(spec)
    out = []
    for g in range(len(spec.grippers)):
        if spec.script:
            pos, rot = [pos0[g]], [rot0[g]]
            p, q = pos0[g].copy(), rot_to_quat(rot0[g])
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
