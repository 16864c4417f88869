"""Scenes as data: frozen descriptions from which every task is built.

A task is fully described by a :class:`SceneSpec`: the deformable object, the grippers and what they
grasp, the static obstacles, the goal and the bounds of the desired-motion grid. The registered tasks
are instances of it; a user's own task is another instance passed to
:func:`dirigid_suite.load_scene`. All lengths are metres, angles radians, poses in the world frame
(z up), quaternions ``wxyz``.
"""

from __future__ import annotations

import dataclasses
from typing import Literal

import numpy as np

from dirigid_suite.materials import material_for
from dirigid_suite.step_bound import MAX_ROTATION, ROTATION_WEIGHT, StepBound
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


@dataclasses.dataclass(frozen=True)
class ObjectSpec:
    """The deformable object: a rope (``dim=1``) or a cloth (``dim=2``) flex grid.

    The rope lies along ``axis`` (a world unit vector) with ``count[0]`` vertices spanning
    ``size[0]``; the cloth lies flat (normal +z) with ``count`` vertices spanning ``size`` in x and y.
    ``center`` is the centre of the rest shape. ``material`` names an entry of
    :data:`dirigid_suite.materials.MATERIALS`.
    """

    kind: Literal["rope", "cloth"]
    size: tuple[float, ...]
    count: tuple[int, ...]
    center: Vec3
    axis: Vec3 = (1.0, 0.0, 0.0)
    material: str = ""

    def __post_init__(self) -> None:
        if self.kind not in ("rope", "cloth"):
            raise ValueError(f"object kind {self.kind!r} is not 'rope' or 'cloth'")
        n = 1 if self.kind == "rope" else 2
        if len(self.size) != n or len(self.count) != n:
            raise ValueError(f"a {self.kind} needs {n} size and count values")
        if any(c < 2 for c in self.count) or any(s <= 0 for s in self.size):
            raise ValueError("object counts must be >= 2 and sizes positive")

    @property
    def num_points(self) -> int:
        return int(np.prod(self.count))

    @property
    def spacing(self) -> tuple[float, ...]:
        return tuple(s / (c - 1) for s, c in zip(self.size, self.count, strict=True))


def material_timestep(obj: ObjectSpec) -> float:
    """Physics time step [s] of the object's material."""
    return material_for(obj.kind, obj.material).timestep


@dataclasses.dataclass(frozen=True)
class GripperSpec:
    """One gripper: its initial pose and the object vertices it holds.

    ``grasped`` are flex vertex indices (``ix * ny + iy`` for the cloth, MuJoCo's grid order). They
    are attached to the gripper with stiff equality constraints; the gripper origin starts at ``pos``.
    """

    name: str
    pos: Vec3
    grasped: tuple[int, ...]
    quat: Quat = (1.0, 0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        if not self.grasped:
            raise ValueError(f"gripper {self.name!r} grasps no vertex")


@dataclasses.dataclass(frozen=True)
class ScriptSegment:
    """A segment of a scripted command: ``steps`` steps of the per-step action ``dq`` ((6G,))."""

    steps: int
    dq: tuple[float, ...]
    label: str = ""


@dataclasses.dataclass(frozen=True)
class GoalSpec:
    """What the task asks of the object.

    ``kind="cover"``: every ``target`` point should have an object point within ``cover_distance``;
    correspondence is by field distance. ``kind="match"``: target ``k`` corresponds to object point
    ``correspondence[k]`` (fixed). ``kind="none"``: no goal (model-accuracy tasks).
    ``success_threshold`` is on the task error (metres, summed over uncovered targets).
    """

    kind: Literal["cover", "match", "none"]
    targets: np.ndarray | None = None
    correspondence: tuple[int, ...] | None = None
    cover_distance: float = 0.025
    success_threshold: float = 0.0

    def __post_init__(self) -> None:
        if self.kind not in ("cover", "match", "none"):
            raise ValueError(f"goal kind {self.kind!r} is not one of ('cover', 'match', 'none')")
        if self.kind != "none":
            targets = None if self.targets is None else np.array(self.targets, dtype=float)  # a copy
            if targets is None or targets.ndim != 2 or targets.shape[1] != 3 or len(targets) == 0:
                shape = None if targets is None else targets.shape
                raise ValueError(f"a {self.kind} goal needs (T, 3) target points, got shape {shape}")
            if not np.all(np.isfinite(targets)):
                raise ValueError("goal targets must be finite")
            targets.setflags(write=False)
            object.__setattr__(self, "targets", targets)
        if self.kind == "match" and (
            self.correspondence is None or len(self.correspondence) != len(self.targets)
        ):
            raise ValueError("a match goal needs one object point index per target")


@dataclasses.dataclass(frozen=True)
class Bounds:
    """Axis-aligned box (metres) over which the desired-motion grid is laid, with its cell size."""

    low: Vec3
    high: Vec3
    resolution: float = 0.025

    def __post_init__(self) -> None:
        low, high = np.asarray(self.low, float), np.asarray(self.high, float)
        if low.shape != (3,) or high.shape != (3,) or not np.all(high > low):
            raise ValueError(f"bounds need low < high in x, y and z, got low={self.low} high={self.high}")
        if not self.resolution > 0:
            raise ValueError(f"bounds resolution must be positive, got {self.resolution}")


@dataclasses.dataclass(frozen=True)
class SceneSpec:
    """A whole task scene.

    ``gamma_s``: stretching-detection ratio; ``d_max``: per-gripper bound on the weighted step norm
    ``sqrt(|dx|^2 + (rotation_weight |dth|)^2)`` per control step [m]; ``rotation_weight`` [m/rad]
    (the authors' 1/20) and ``max_rotation``, the bound on ``|dth|`` alone [rad per control step]
    (:class:`dirigid_suite.step_bound.StepBound`); ``script``: scripted command for the
    model-accuracy tasks; ``start_offset``: half-widths [m] of the uniform random translation of the
    grippers (and with them the object) at reset, per world axis: what makes seeds differ, since
    settling removes small vertex noise.
    """

    name: str
    object: ObjectSpec
    grippers: tuple[GripperSpec, ...]
    obstacles: tuple[Obstacle, ...]
    goal: GoalSpec
    bounds: Bounds
    time_limit_steps: int
    gamma_s: float
    d_max: float = 0.01
    control_dt: float = 0.01
    script: tuple[ScriptSegment, ...] = ()
    rotation_weight: float = ROTATION_WEIGHT
    max_rotation: float = MAX_ROTATION
    start_offset: Vec3 = (0.01, 0.01, 0.0)

    def __post_init__(self) -> None:
        if not 1 <= len(self.grippers) <= 2:
            raise ValueError(f"a scene has one or two grippers, got {len(self.grippers)}")
        gripper_names = [g.name for g in self.grippers]
        if len(set(gripper_names)) != len(gripper_names):
            raise ValueError(f"gripper names must be unique, got {gripper_names}")
        steps = self.control_dt / material_timestep(self.object)
        if abs(steps - round(steps)) > 1e-9 or round(steps) < 1:
            raise ValueError(
                f"control_dt {self.control_dt} s must be a whole number of physics steps "
                f"({material_timestep(self.object)} s for this object)"
            )
        n = self.object.num_points
        for g in self.grippers:
            bad = [i for i in g.grasped if not 0 <= i < n]
            if bad:
                raise ValueError(f"gripper {g.name!r} grasps vertices {bad} outside 0..{n - 1}")
        for seg in self.script:
            if len(seg.dq) != 6 * len(self.grippers):
                raise ValueError(f"script segment {seg.label!r} needs {6 * len(self.grippers)} values")
        names = [o.name for o in self.obstacles]
        if len(set(names)) != len(names):
            raise ValueError(f"obstacle names must be unique, got {names}")
        StepBound(self.d_max, self.rotation_weight, self.max_rotation)  # raises on a bad bound
        if len(self.start_offset) != 3 or any(not (np.isfinite(o) and o >= 0) for o in self.start_offset):
            raise ValueError(f"start_offset needs three half-widths >= 0 [m], got {self.start_offset!r}")

    def replace(self, **changes) -> SceneSpec:
        return dataclasses.replace(self, **changes)
