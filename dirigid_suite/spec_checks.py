"""Checks of a user's scene before it is built: what would make a task silently meaningless.

Each returns sentences; :func:`dirigid_suite.load_scene` turns them into warnings (the scene still
builds: an experiment may want exactly that), a wrong shape or value is already an error in the
spec's own ``__post_init__``.
"""

from __future__ import annotations

import numpy as np

from dirigid_suite.geometry import ObstacleSet
from dirigid_suite.spec import SceneSpec, vertex_rest_positions


class SceneWarning(UserWarning):
    """A scene that builds but may not mean what its author intended (targets out of reach, an object
    starting inside an obstacle, a gripper leaving the bounds during an episode)."""


def scene_problems(spec: SceneSpec, radius: float) -> list[str]:
    """What is wrong with ``spec`` for an object of collision radius ``radius`` [m]."""
    problems = []
    low, high = np.asarray(spec.bounds.low), np.asarray(spec.bounds.high)
    targets = spec.goal.targets
    if targets is not None:
        outside = np.flatnonzero(np.any((targets < low) | (targets > high), axis=1))
        if outside.size:
            problems.append(f"{spec.name}: {outside.size} of {len(targets)} targets lie outside the bounds "
                            f"{low.tolist()}..{high.tolist()} (e.g. target {int(outside[0])} at "
                            f"{np.round(targets[outside[0]], 3).tolist()}): the desired motion cannot lead there")
    if spec.obstacles:
        obstacles = ObstacleSet(spec.obstacles, inflate=radius)
        rest = vertex_rest_positions(spec.object)
        depth = -obstacles.signed_distance(rest)[0]
        inside = np.flatnonzero(depth > 1e-9)
        if inside.size:
            problems.append(f"{spec.name}: {inside.size} object points start inside an obstacle (inflated by the "
                            f"object radius {radius} m; deepest {1e3 * depth.max():.1f} mm at vertex "
                            f"{int(inside[np.argmax(depth[inside])])}): move the object clear of it")
        grippers = np.array([g.pos for g in spec.grippers], float)
        gdepth = -ObstacleSet(spec.obstacles).signed_distance(grippers)[0]
        for g in np.flatnonzero(gdepth > 0):
            problems.append(f"{spec.name}: gripper {spec.grippers[g].name!r} starts inside an obstacle "
                            f"({1e3 * gdepth[g]:.1f} mm deep)")
    for g in spec.grippers:
        if np.any(np.asarray(g.pos) < low) or np.any(np.asarray(g.pos) > high):
            problems.append(f"{spec.name}: gripper {g.name!r} starts outside the bounds at {g.pos}")
    return problems
