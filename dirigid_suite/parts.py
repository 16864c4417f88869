"""Small factories for the pieces scenes are made of (tables, cylinders, grasps, cover points, arm bases)."""

from __future__ import annotations

import numpy as np

from dirigid_suite.geometry import Obstacle
from dirigid_suite.spec import ArmBase, GripperSpec, ObjectSpec, vertex_rest_positions


def quat_z_onto(axis) -> tuple[float, float, float, float]:
    """The quaternion (wxyz) of the shortest rotation turning the local z axis onto ``axis`` (any
    length): how a cylinder or capsule, whose axis is its local z, is laid along ``axis``."""
    a = np.asarray(axis, dtype=float)
    norm = np.linalg.norm(a)
    if a.shape != (3,) or not np.isfinite(norm) or norm == 0.0:
        raise ValueError(f"axis must be a nonzero 3-vector, got {axis!r}")
    a = a / norm
    if a[2] < -1.0 + 1e-12:  # antiparallel: half a turn about x
        return (0.0, 1.0, 0.0, 0.0)
    # q = (1 + z.a, z x a) normalised: half the angle between z and a, about their common normal.
    q = np.array([1.0 + a[2], -a[1], a[0], 0.0])
    return tuple(float(v) for v in q / np.linalg.norm(q))


# Quaternion (wxyz) turning a primitive's local z axis onto the world y axis.
Z_TO_Y = (np.sqrt(0.5), -np.sqrt(0.5), 0.0, 0.0)  # quat_z_onto((0, 1, 0)) to the last bit


def floor(z: float = 0.0) -> Obstacle:
    """The ground: a half-space below ``z``."""
    return Obstacle("floor", "halfspace", (0.0, 0.0, z), style="floor")


def table(top_z: float, center_xy: tuple[float, float], half_xy: tuple[float, float],
          thickness: float = 0.05, name: str = "table") -> Obstacle:
    """A table top: a box whose upper face is at ``top_z`` [m]."""
    return Obstacle(
        name, "box", (center_xy[0], center_xy[1], top_z - thickness / 2),
        (half_xy[0], half_xy[1], thickness / 2), style="table",
    )


def vertical_cylinder(name: str, center, radius: float, height: float, style: str = "obstacle") -> Obstacle:
    return Obstacle(name, "cylinder", tuple(center), (radius, height / 2), style=style)


def cylinder(name: str, center, radius: float, length: float, axis=(0.0, 0.0, 1.0),
             style: str = "obstacle") -> Obstacle:
    """A cylinder of ``length`` [m] centred at ``center``, its axis along ``axis`` (world frame)."""
    return Obstacle(name, "cylinder", tuple(center), (radius, length / 2), quat=quat_z_onto(axis), style=style)


def horizontal_cylinder_y(name: str, center, radius: float, length: float) -> Obstacle:
    """A cylinder lying along the world y axis."""
    return Obstacle(name, "cylinder", tuple(center), (radius, length / 2), quat=Z_TO_Y)


def grasp_within(obj: ObjectSpec, point, radius: float) -> tuple[int, ...]:
    """Indices of the rest vertices within ``radius`` of ``point`` (a grasped cloth patch) [m]."""
    rest = vertex_rest_positions(obj)
    idx = np.flatnonzero(np.linalg.norm(rest - np.asarray(point), axis=1) <= radius + 1e-12)
    if idx.size == 0:
        raise ValueError(f"no vertex within {radius} m of {point}")
    return tuple(int(i) for i in idx)


def rope_end_gripper(name: str, obj: ObjectSpec, end: int) -> GripperSpec:
    """A gripper holding a rope end: the end vertex (at the gripper origin) and its neighbour.

    Several vertices per end, because a grasp on a single vertex transmits no torque to the rope.
    """
    n = obj.count[0]
    grasped = (0, 1) if end == 0 else (n - 2, n - 1)
    tip = vertex_rest_positions(obj)[0 if end == 0 else n - 1]
    return GripperSpec(name, tuple(float(v) for v in tip), grasped)


def cloth_corner_gripper(name: str, obj: ObjectSpec, corner_xy, inset: float = 0.015,
                         patch_radius: float = 0.03) -> GripperSpec:
    """A gripper on a cloth corner, ``inset`` inward along both edges, holding the nearby patch."""
    cx, cy = corner_xy
    sx = 1.0 if cx < obj.center[0] else -1.0
    sy = 1.0 if cy < obj.center[1] else -1.0
    pos = (cx + sx * inset, cy + sy * inset, obj.center[2])
    return GripperSpec(name, pos, grasp_within(obj, pos, patch_radius))


def ring_points(center_xy, radius: float, angles, heights) -> np.ndarray:
    """(len(angles) * len(heights), 3) points on a vertical circle-cylinder surface."""
    a, h = np.meshgrid(np.asarray(angles, float), np.asarray(heights, float), indexing="ij")
    return np.stack(
        [center_xy[0] + radius * np.cos(a).ravel(), center_xy[1] + radius * np.sin(a).ravel(), h.ravel()], 1
    )


def disc_points(center, radius: float, spacing: float) -> np.ndarray:
    """Points of a square grid of ``spacing`` inside a horizontal disc (z = center z)."""
    r = np.arange(-radius, radius + 1e-9, spacing)
    gx, gy = np.meshgrid(r, r, indexing="ij")
    inside = gx**2 + gy**2 <= radius**2 + 1e-12
    return np.stack(
        [center[0] + gx[inside], center[1] + gy[inside], np.full(int(inside.sum()), center[2])], 1
    )


def yaw_quat(deg: float) -> tuple[float, float, float, float]:
    """wxyz quaternion of a turn of ``deg`` degrees about the world z axis."""
    a = np.deg2rad(deg) / 2
    return (float(np.cos(a)), 0.0, 0.0, float(np.sin(a)))


def arm_base(pos, heading: float) -> ArmBase:
    """An arm base at ``pos`` [m] turned ``heading`` degrees about z (its x axis, where the arm
    reaches, then points that way)."""
    return ArmBase(tuple(pos), yaw_quat(heading))
