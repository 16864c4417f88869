"""Static data of a loaded task, handed to controllers through ``env.task.scene``."""

from __future__ import annotations

import dataclasses
import functools

import numpy as np

from dirigid_suite.geometry import Obstacle
from dirigid_suite.spec import SceneSpec
from dirigid_suite.step_bound import MAX_ROTATION, ROTATION_WEIGHT, StepBound


@dataclasses.dataclass(frozen=True, eq=False)
class Scene:
    """Everything static a controller may use (computed once per task).

    Attributes:
        spec: the scene description the task was built from.
        kind: ``"rope"`` or ``"cloth"``.
        num_points: P, the number of object points (flex vertices).
        num_grippers: G.
        rest_points: (P, 3) rest positions in vertex order [m].
        rest_geodesic: (P, P) rest geodesic distance rho [m].
        grasped: G int arrays of the vertices each gripper holds.
        edges: (E, 2) flex edges (the simulated ones, cloth diagonals included).
        rest_edge_lengths: (E,) [m].
        structural_edges: (S, 2) rope neighbours / cloth grid 4-neighbours (benchmark stretching term).
        obstacles: static obstacles (the table included).
        object_radius: rope radius / cloth half-thickness [m]; obstacles are inflated by it.
        gamma_s: stretching-detection ratio; tear_strain: edge strain at which the object is torn.
        success_threshold: task error [m] below which the task is solved.
        d_max: per-gripper bound on the weighted step norm ``|[dx, w dth]|`` per control step [m].
        dt: control period [s].
        script: scripted command segments (model-accuracy tasks; empty otherwise).
        targets: (T, 3) goal points (empty for goal-less tasks).
        gripper_mode: ``"floating"`` or ``"iiwa"``.
        gripper_geoms: per gripper, the MuJoCo geom names of its geometry (distance queries).
        rotation_weight: ``w`` of the step norm [m/rad]; max_rotation: rotation bound [rad per step].
    """

    spec: SceneSpec
    kind: str
    num_points: int
    num_grippers: int
    rest_points: np.ndarray
    rest_geodesic: np.ndarray
    grasped: tuple[np.ndarray, ...]
    edges: np.ndarray
    rest_edge_lengths: np.ndarray
    structural_edges: np.ndarray
    obstacles: tuple[Obstacle, ...]
    object_radius: float
    gamma_s: float
    tear_strain: float
    success_threshold: float
    d_max: float
    dt: float
    script: tuple
    targets: np.ndarray
    gripper_mode: str
    gripper_geoms: tuple[tuple[str, ...], ...]
    rotation_weight: float = ROTATION_WEIGHT
    max_rotation: float = MAX_ROTATION

    def __post_init__(self) -> None:
        # Shared with every controller: read-only, so that no one edits the task's copy by accident.
        for field in dataclasses.fields(self):
            value = getattr(self, field.name)
            for array in value if isinstance(value, tuple) else (value,):
                if isinstance(array, np.ndarray):
                    array.setflags(write=False)

    @functools.cached_property
    def obstacle_set(self):
        """:class:`~dirigid_suite.geometry.ObstacleSet` of the obstacles inflated by the object radius."""
        from dirigid_suite.geometry import ObstacleSet

        return ObstacleSet(self.obstacles, inflate=self.object_radius)

    @functools.cached_property
    def step_bound(self) -> StepBound:
        """The per-gripper step set every controller and the task's clipping share."""
        return StepBound(self.d_max, self.rotation_weight, self.max_rotation)

    @property
    def action_size(self) -> int:
        return 6 * self.num_grippers
