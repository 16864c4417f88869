"""Jacobian models of how a rope or cloth moves when the grippers move.

- :class:`DirectionalRigidity`: the paper's model (Ruan, McConachie, Berenson 2018), nonlinear in
  the command, with obstacle projection.
- :class:`DiminishingRigidity`: the benchmark (Berenson 2013), linear in the command.

Both share one signature::

    dp = model.predict(points, rest_geodesic, grasped, gripper_pos, gripper_rot, dq, obstacles=None)
    state = model.prepare(points, rest_geodesic, grasped, gripper_pos, gripper_rot, obstacles=None)
    dps = state.predict_batch(dqs)        # many candidate commands at one state

The per-scene quantities (closest held point, ``rho``, ``theta``) are cached by the identity of the
``rest_geodesic`` array; see :func:`grasp_topology`. The directional model's obstacle projection reads
the state's :class:`~dirigid_suite.geometry.ObstacleDistances`; a caller that needs the nearest
obstacle of each point too (constraints, scoring) builds it once, ``obstacles.distances(points)``, and
passes it as ``prepare(..., distances=...)`` so that both share one computation.
"""

from controllers.models.diminishing_rigidity import (
    DIMINISHING_DEFAULTS,
    DiminishingRigidity,
    DiminishingRigidityState,
)
from controllers.models.directional_rigidity import (
    DirectionalRigidity,
    DirectionalRigidityState,
    project_onto_obstacles,
)
from controllers.models.grasp_geometry import (
    GraspGeometry,
    GraspTopology,
    clear_topology_cache,
    grasp_topology,
)

__all__ = [
    "DIMINISHING_DEFAULTS",
    "DiminishingRigidity",
    "DiminishingRigidityState",
    "DirectionalRigidity",
    "DirectionalRigidityState",
    "GraspGeometry",
    "GraspTopology",
    "clear_topology_cache",
    "grasp_topology",
    "project_onto_obstacles",
]
