"""Scenes as data: frozen descriptions from which every task is built.

A task is fully described by a :class:`SceneSpec`: the deformable object, the grippers and what they
grasp, the static obstacles, the goal and the bounds of the desired-motion grid, and optionally where
the arms of the arm mode stand (:class:`ArmLayout`). The registered tasks are instances of it; a
user's own task is another instance passed to :func:`dirigid_suite.load_scene`. All lengths are
metres, angles radians, poses in the world frame (z up), quaternions ``wxyz``.
"""

from __future__ import annotations

import dataclasses
from typing import Literal

import numpy as np

from dirigid_suite.geometry import Obstacle
from dirigid_suite.materials import material_for
from dirigid_suite.step_bound import MAX_ROTATION, ROTATION_WEIGHT, StepBound

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]

#: ``SceneSpec.name`` when none is given.
DEFAULT_SCENE_NAME = "scene"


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


def vertex_rest_positions(obj: ObjectSpec) -> np.ndarray:
    """(P, 3) rest positions of the object's vertices in flex vertex order [m]."""
    if obj.kind == "rope":
        axis = np.asarray(obj.axis, dtype=float)
        axis = axis / np.linalg.norm(axis)
        s = np.linspace(-obj.size[0] / 2, obj.size[0] / 2, obj.count[0])
        return np.asarray(obj.center) + s[:, None] * axis
    nx, ny = obj.count
    xs = np.linspace(-obj.size[0] / 2, obj.size[0] / 2, nx)
    ys = np.linspace(-obj.size[1] / 2, obj.size[1] / 2, ny)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")  # MuJoCo's grid order: index = ix * ny + iy
    flat = np.stack([gx.ravel(), gy.ravel(), np.zeros(gx.size)], axis=1)
    return np.asarray(obj.center) + flat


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
class ArmBase:
    """Pose of one arm's base in the world frame: ``pos`` (3,) in m, ``quat`` (4,) wxyz (x axis: where
    the arm reaches)."""

    pos: Vec3
    quat: Quat = (1.0, 0.0, 0.0, 0.0)


@dataclasses.dataclass(frozen=True)
class ArmLayout:
    """Where the arms of one scene stand in the arm mode (``gripper="iiwa"``).

    Attributes:
        bases: per gripper, the pose of its arm's base.
        hand_yaw: per gripper, the hand's turn about its approach axis relative to the gripper frame
            [deg] (0: the fingers close along the gripper's y axis). Chosen so that joint 7 starts
            near the middle of its range; ``None``: 0 for every hand.
        workspace: per gripper, ``(low, high)`` corners [m] of the box of gripper origins the bases
            were chosen to reach with the start orientation; ``None`` for scripted scenes, whose path
            is the workspace.
        reachable_steps: for a scripted scene, how many steps of the script the arms can follow
            without the hand entering an obstacle (``None``: all of it).
        start_poses: per gripper, the start pose ``(pos, quat)`` the bases were chosen for. Left
            ``None``, the :class:`SceneSpec` it is given to fills in its own grippers' poses; a copy of
            the scene with grippers that start elsewhere then no longer fits it
            (:meth:`fits`), and the arm mode places the arms by its default rule instead.
    """

    bases: tuple[ArmBase, ...]
    hand_yaw: tuple[float, ...] | None = None
    workspace: tuple[tuple[Vec3, Vec3], ...] | None = None
    reachable_steps: int | None = None
    start_poses: tuple[tuple[Vec3, Quat], ...] | None = None

    def fits(self, grippers: tuple[GripperSpec, ...]) -> bool:
        """Whether the layout was made for ``grippers``' start poses (any, if none are recorded)."""
        if self.start_poses is None:
            return len(self.bases) == len(grippers)
        return len(self.start_poses) == len(grippers) and all(
            np.array_equal(pos, g.pos) and np.array_equal(quat, g.quat)
            for (pos, quat), g in zip(self.start_poses, grippers, strict=True)
        )

    def check(self) -> None:
        """``ValueError`` unless every per-gripper field has one entry per base."""
        g = len(self.bases)
        for name in ("hand_yaw", "workspace", "start_poses"):
            value = getattr(self, name)
            if value is not None and len(value) != g:
                raise ValueError(f"arm layout: {len(value)} {name} entries for {g} arm bases")


def start_poses(grippers: tuple[GripperSpec, ...]) -> tuple[tuple[Vec3, Quat], ...]:
    """Per gripper, its start pose ``(pos, quat)`` as tuples of floats [m, wxyz]."""
    return tuple((tuple(float(v) for v in g.pos), tuple(float(v) for v in g.quat)) for g in grippers)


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
    settling removes small vertex noise; ``arm_layout``: where the arms stand in the arm mode
    (``None``: the default placement of :func:`dirigid_suite.arms.placement.default_layout`), bound to
    the grippers' start poses here (:attr:`ArmLayout.start_poses`). ``name`` is keyword-only: a
    registered scene gets ``"<domain>.<function name>"`` from
    :func:`dirigid_suite.loading.scene`.
    """

    # Keyword-only, so that it may default while the fields after it do not.
    name: str = dataclasses.field(default=DEFAULT_SCENE_NAME, kw_only=True)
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
    arm_layout: ArmLayout | None = None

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
        self._bind_arm_layout()

    def _bind_arm_layout(self) -> None:
        """Record the grippers' start poses in a layout given without them (see :class:`ArmLayout`);
        a layout that already records poses is kept as it is, fitting or not."""
        layout = self.arm_layout
        if layout is None:
            return
        layout.check()
        if layout.start_poses is None:
            if len(layout.bases) != len(self.grippers):
                raise ValueError(f"{self.name}: {len(layout.bases)} arm bases for {len(self.grippers)} grippers")
            object.__setattr__(self, "arm_layout",
                               dataclasses.replace(layout, start_poses=start_poses(self.grippers)))

    def replace(self, **changes) -> SceneSpec:
        return dataclasses.replace(self, **changes)
