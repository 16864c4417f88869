"""Analytic geometry of static primitive obstacles (NumPy only: no simulator is imported).

The obstacle description (:class:`Obstacle`), signed distances, segment entry and the per-state
distance cache a model's obstacle projection uses. Lengths are metres, points world-frame
``(N, 3)`` float64 arrays. The modules inside are private: import from here.

>>> from dirigid_suite.geometry import Obstacle, ObstacleSet
>>> ObstacleSet([Obstacle("ball", "sphere", (0.0, 0.0, 0.0), (0.1,))]).signed_distance([0.3, 0.0, 0.0])
array(0.2)
"""

from dirigid_suite.geometry._obstacle import OBSTACLE_KINDS, OBSTACLE_STYLES, Obstacle
from dirigid_suite.geometry._obstacle_set import ObstacleDistances, ObstacleSet, segment_entry, signed_distance

__all__ = ["OBSTACLE_KINDS", "OBSTACLE_STYLES", "Obstacle", "ObstacleDistances", "ObstacleSet", "segment_entry",
           "signed_distance"]
