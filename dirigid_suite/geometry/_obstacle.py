"""Static primitive obstacles as data: the one description the simulation, the geometry queries and
the controllers share. Lengths in metres, quaternions ``wxyz``, poses in the world frame (z up)."""

from __future__ import annotations

import dataclasses
from typing import Literal

import numpy as np

from dirigid_suite.transforms import quat_to_rot

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]

OBSTACLE_KINDS = ("halfspace", "box", "cylinder", "capsule", "sphere")
# MJCF default classes of assets/mjcf/common/scene_base.xml (look and contact parameters).
OBSTACLE_STYLES = ("obstacle", "table", "floor", "pole")


@dataclasses.dataclass(frozen=True)
class Obstacle:
    """A static primitive obstacle.

    ``size`` follows MuJoCo's geom convention:

    - ``box``: half extents ``(hx, hy, hz)``;
    - ``cylinder`` / ``capsule``: ``(radius, half_length)``, axis along the local z axis;
    - ``sphere``: ``(radius,)``;
    - ``halfspace``: ``()``; the solid is the side below the plane through ``pos`` whose outward
      normal is the local z axis (a floor or an infinite table top).
    """

    name: str
    kind: Literal["halfspace", "box", "cylinder", "capsule", "sphere"]
    pos: Vec3
    size: tuple[float, ...] = ()
    quat: Quat = (1.0, 0.0, 0.0, 0.0)
    style: str = "obstacle"

    # ``style`` names an MJCF default class of assets/mjcf/common/obstacles.xml ("obstacle", "table",
    # "floor", "pole"): it sets the look and the contact parameters, the spec sets the geometry.

    def __post_init__(self) -> None:
        if self.kind not in OBSTACLE_KINDS:
            raise ValueError(f"obstacle {self.name!r}: kind {self.kind!r} is not one of {OBSTACLE_KINDS}")
        expected = {"halfspace": 0, "box": 3, "cylinder": 2, "capsule": 2, "sphere": 1}[self.kind]
        if len(self.size) != expected:
            raise ValueError(
                f"obstacle {self.name!r}: a {self.kind} needs {expected} size values, got {self.size!r}"
            )
        if any(s <= 0 for s in self.size):
            raise ValueError(f"obstacle {self.name!r}: sizes must be positive, got {self.size!r}")
        if self.style not in OBSTACLE_STYLES:
            raise ValueError(f"obstacle {self.name!r}: style {self.style!r} is not one of {OBSTACLE_STYLES}")
        if len(self.pos) != 3 or len(self.quat) != 4:
            raise ValueError(f"obstacle {self.name!r}: pos needs 3 values and quat 4 (wxyz)")

    def rotation(self) -> np.ndarray:
        """(3, 3) rotation matrix of the obstacle frame in the world frame."""
        return quat_to_rot(self.quat)
