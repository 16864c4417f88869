"""Arm mode of the task suite: a task's scene with arm+hand units in place of the floating grippers.

:func:`build_arm_physics` builds the same scene as :func:`dirigid_suite.mjcf_builder.build_mjcf`
(obstacles, flex object, materials, options), removes the floating grippers and their grasp
constraints, and attaches one iiwa-like arm with a three-finger hand per gripper of the spec
(:func:`dirigid_suite.arms.add_arms`). :class:`~dirigid_suite.arms.driver.ArmGrippers` is the gripper
driver of that scene: it has the interface of :class:`dirigid_suite.grippers.FloatingGrippers` and
drives the arms through :class:`dirigid_suite.arms.ArmTracker`. The grasp-site and gripper frames are
those of :mod:`dirigid_suite.arms.frames`, the arms' base poses those of
:mod:`dirigid_suite.arms.placement` (the scene's own ``SceneSpec.arm_layout`` when it fits); this
module re-exports the names of both and of the driver. The compiled scene is a
:class:`~dirigid_suite.physics.SubstepPhysics`, like the floating one.

Grasp. Each grasped vertex is tied by a ``connect`` equality between a site on its body and a site on
the palm at the vertex's rest position in the hand frame (site-to-site constraints need no reference
configuration), with the material's ``grasp_solref`` / ``grasp_solimp``. Hand geoms do not collide
with the object, so the closed fingers surround the rope end or cloth corner without squeezing it;
they collide with the task's obstacles through explicit pairs, the arm links with everything.

Pedestals. A base that does not stand on an obstacle top gets a visual pedestal.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import mujoco
import numpy as np
from dm_control.mujoco import wrapper

from dirigid_suite.arms.driver import ArmGrippers, LinkObstacles
from dirigid_suite.arms.frames import (
    HAND_CLOSURE,
    R_OFF,
    closed_hand_reach,
    hand_offsets,
    site_targets,
    standoffs,
    start_frames,
)
from dirigid_suite.arms.model import ArmUnit, add_arms, set_hand
from dirigid_suite.arms.placement import arm_layout, default_layout, workspace_targets
from dirigid_suite.grippers import apply_rotation, quat_to_rot
from dirigid_suite.materials import material_for
from dirigid_suite.mjcf_builder import OBJECT_NAME, build_mjcf
from dirigid_suite.physics import SubstepPhysics
from dirigid_suite.spec import SceneSpec, vertex_rest_positions

__all__ = [
    "HAND_CLOSURE",
    "R_OFF",
    "ArmGrippers",
    "LinkObstacles",
    "apply_rotation",
    "arm_layout",
    "build_arm_physics",
    "build_arm_spec",
    "closed_hand_reach",
    "default_layout",
    "hand_offsets",
    "quat_to_rot",
    "set_hand",
    "site_targets",
    "standoffs",
    "start_frames",
    "workspace_targets",
]


def _scene_without_grippers(spec: SceneSpec) -> mujoco.MjSpec:
    root = ET.fromstring(build_mjcf(spec))
    world = root.find("worldbody")
    for g in range(len(spec.grippers)):
        world.remove(world.find(f"./body[@name='gripper{g}']"))
    for equality in root.findall("equality"):  # the floating grasps only; flex edges are the flexcomp's
        root.remove(equality)
    return mujoco.MjSpec.from_string(ET.tostring(root, encoding="unicode"))


def _support_top(spec: SceneSpec, xy: np.ndarray) -> float:
    """Height of the highest obstacle top under ``xy`` (0 without one): where a pedestal starts."""
    from dirigid_suite.geometry import ObstacleSet

    if not spec.obstacles:
        return 0.0
    obstacles = ObstacleSet(spec.obstacles, inflate=0.0)
    zs = np.linspace(3.0, -1.0, 4001)  # top down, 1 mm apart
    dist = obstacles.signed_distance(np.column_stack([np.tile(xy, (zs.size, 1)), zs]))[0]
    hit = np.flatnonzero(dist <= 1e-9)
    return float(zs[hit[0]]) if hit.size else 0.0


def build_arm_spec(spec: SceneSpec) -> tuple[mujoco.MjSpec, tuple[ArmUnit, ...]]:
    """The uncompiled arm scene of ``spec`` and the names of its arm+hand units (unit g: gripper g)."""
    mat = material_for(spec.object.kind, spec.object.material)
    layout = arm_layout(spec)
    mspec = _scene_without_grippers(spec)
    obstacle_names = [f"obstacle/{o.name}" for o in spec.obstacles]
    for g, base in enumerate(layout.bases):
        bottom = _support_top(spec, np.asarray(base.pos[:2], float))
        height = base.pos[2] - bottom
        if height > 1e-3:  # a pedestal under a base that does not stand on an obstacle: visual only
            mspec.worldbody.add_geom(
                name=f"arm{g}_pedestal", type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[0.1, height / 2, 0],
                pos=[base.pos[0], base.pos[1], bottom + height / 2], contype=0, conaffinity=0, group=1,
                rgba=[0.35, 0.35, 0.38, 1.0],
            )
    units = add_arms(mspec, layout.bases, prefixes=[f"arm{g}_" for g in range(len(layout.bases))],
                     obstacle_geoms=obstacle_names)
    for unit in units:
        # The hand's geoms are its collision and its visual geometry at once: show them by default.
        for body in unit.hand_bodies:
            for geom in mspec.body(body).geoms:
                geom.group = 2
    rest = vertex_rest_positions(spec.object)
    pos0, rot0 = start_frames(spec)
    site_pos0, site_rot0 = site_targets(pos0, rot0, standoffs(spec), hand_offsets(layout))
    for g, (grip, unit) in enumerate(zip(spec.grippers, units, strict=True)):
        palm = mspec.body(unit.palm_body)
        grasp = mspec.site(unit.grasp_site)
        local_rot = quat_to_rot(np.asarray(grasp.quat, dtype=float))
        for i in grip.grasped:
            in_site = site_rot0[g].T @ (rest[i] - site_pos0[g])
            palm.add_site(name=f"grasp{g}_{i}/hand", pos=list(np.asarray(grasp.pos) + local_rot @ in_site),
                          size=[0.002, 0, 0], group=4)
            mspec.body(f"{OBJECT_NAME}_{i}").add_site(name=f"grasp{g}_{i}/object", size=[0.002, 0, 0], group=4)
            mspec.add_equality(
                name=f"grasp{g}_{i}", type=mujoco.mjtEq.mjEQ_CONNECT, objtype=mujoco.mjtObj.mjOBJ_SITE,
                name1=f"grasp{g}_{i}/object", name2=f"grasp{g}_{i}/hand",
                solref=list(mat.grasp_solref), solimp=list(mat.grasp_solimp) + [0.5, 2.0],
            )
    return mspec, units


def build_arm_physics(spec: SceneSpec) -> SubstepPhysics:
    """The compiled scene of ``spec`` with one arm+hand unit per gripper."""
    mspec, _ = build_arm_spec(spec)
    return SubstepPhysics.from_model(wrapper.MjModel(mspec.compile()))
