"""The paper's Eq. 1 at one state, evaluated with the NumPy directional-rigidity model.

``objective(dq) = sum_i w_i |delta_i - model(dq)_i|^2`` with the task's desired motion ``delta``
(observation ``desired_delta``) and weights ``w`` (``desired_weight``). Shared by every controller
that optimises it, so that their objectives are the same number.
"""

from __future__ import annotations

import numpy as np

from controllers.models import DirectionalRigidity, project_onto_obstacles
from dirigid_suite.transforms import quat_to_rot


def gripper_rotations(observation: dict) -> np.ndarray:
    """(G, 3, 3) gripper rotation matrices from the observation's wxyz quaternions."""
    return quat_to_rot(observation["gripper_quat"])


class Problem:
    """Objective of Eq. 1 at one observation.

    Attributes:
        state: the prepared :class:`~controllers.models.DirectionalRigidityState` (obstacle
            projection on, with the scene's obstacles inflated by the object radius).
        delta: (P, 3) desired displacement [m]; weight: (P,) its weights.
    """

    def __init__(self, scene, observation: dict, model: DirectionalRigidity):
        self.scene = scene
        points = np.asarray(observation["points"], float)
        self.state = model.prepare(
            points, scene.rest_geodesic, scene.grasped, observation["gripper_pos"],
            gripper_rotations(observation), obstacles=scene.obstacle_set if scene.obstacles else None,
        )
        # One obstacle query per state, shared by the model, the constraints and the scoring: the
        # state's, built on the copy of the points prepare validated (the same numbers as the
        # observation's, without a second check and copy of them).
        self.distances = self.state.distances
        self.gripper_pos = np.asarray(observation["gripper_pos"], float)
        self.delta = np.asarray(observation["desired_delta"], float)
        self.weight = np.asarray(observation["desired_weight"], float)
        # Only weighted points enter the objective: predict and project only those.
        self._active = np.flatnonzero(self.weight > 0)
        self._active_delta, self._active_weight = self.delta[None, self._active], self.weight[self._active]
        self._obstacles = self.state.obstacles
        self._active_distances_ = None
        self.evals = 0

    @property
    def active(self) -> np.ndarray:
        """(N,) int64, the weighted points (``weight > 0``): the only ones the objective predicts."""
        return self._active

    @property
    def _active_distances(self):
        """``distances`` of the weighted points only, taken on first use: by then the constraints have
        asked for the nearest obstacles of every point, and the subset inherits those exact distances
        instead of computing them again."""
        if self._active_distances_ is None and self.distances is not None:
            self._active_distances_ = self.distances.take(self._active)
        return self._active_distances_

    def objective_batch(self, dqs: np.ndarray) -> np.ndarray:
        """(N,) objective of the (N, 6G) commands."""
        dqs = np.atleast_2d(dqs)
        self.evals += len(dqs)
        if self._active.size == 0:
            return np.zeros(len(dqs))
        dps = self.state.predict_points(dqs, self._active)
        if self._obstacles is not None:
            distances = self._active_distances
            dps = project_onto_obstacles(distances.points, dps, self._obstacles, distances=distances)
        err = self._active_delta - dps
        return np.einsum("p,npk,npk->n", self._active_weight, err, err)

    def objective(self, dq: np.ndarray) -> float:
        return float(self.objective_batch(np.asarray(dq, float)[None])[0])
