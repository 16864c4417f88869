"""Directional rigidity (Ruan, McConachie, Berenson 2018, Eq. 6-9).

For point ``i`` and gripper ``g`` with command ``dq_g = [dx_g, dth_g]``::

    alpha_ig = exp(k_g * rho_ig * (cos(angle(d_ig, dx_g)) - 1))     motion that slackens the object
    beta_ig  = min(1, |d_ig| / rho_ig) ** k_D                        slack already there
    w_r_ig   = exp(-k_r * rho_ig)
    dp_i     = sum_g theta_ig * (alpha_ig * beta_ig * dx_g + w_r_ig * (dth_g x r_ig))

then Eq. 9 projects any predicted motion that enters an obstacle onto the obstacle's tangent plane.
Everything but ``alpha`` is independent of the command, so :meth:`DirectionalRigidity.prepare`
computes it once per state and :class:`DirectionalRigidityState` evaluates many commands cheaply.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from controllers.models.directional_kernels import predict_motion, predict_once, state_factors
from controllers.models.grasp_geometry import (
    DIRECTION_EPS,
    GeometryView,
    GraspGeometry,
    check_commands,
    check_gain,
    construct,
)

if TYPE_CHECKING:
    from dirigid_suite.geometry import ObstacleDistances, ObstacleSet

# A predicted motion counts as entering an obstacle only if it points inward by more than this
# fraction of its length: after a projection the normal component is zero up to rounding, and
# treating that rounding as a new contact would needlessly stop the point.
_INWARD_TOL = 1e-9
# The projected motion slides from the entry point along the surface and may run into a second
# obstacle (along the table into a box). That slide is checked from the entry point lifted this far
# (m) off the surface, so that the surface just left does not count as entered at lam = 0 and hide
# the next obstacle; the prediction itself is not lifted, so it ends at most this deep in an obstacle.
_LIFT = 1e-10
# Passes of the slide; a motion still entering after them (wedged between obstacles) stops at the
# next surface.
MAX_PROJECTION_PASSES = 4


def project_onto_obstacles(
    points: np.ndarray, dps: np.ndarray, obstacles: ObstacleSet, distances: ObstacleDistances | None = None
) -> np.ndarray:
    """Eq. 9: remove the part of each predicted motion that penetrates an obstacle.

    Args:
        points: ``(P, 3)`` [m] current positions ``p_i``.
        dps: ``(P, 3)`` or ``(N, P, 3)`` [m] predicted displacements.
        obstacles: the obstacles, already inflated by the object's radius.
        distances: optional ``obstacles.distances(points)``, computed once per state and shared (by
            the model state, constraints, scoring); built here when not given.

    Returns:
        Projected displacements, the shape of ``dps``. If ``p_i -> p_i + dp_i`` first enters an
        obstacle at fraction ``lam`` with outward normal ``n``,
        ``dp <- lam dp + (1 - lam)(I - n n^T) dp``: the point goes to the surface and slides along its
        tangent plane for the rest of the step. A point already in contact (``lam = 0``) keeps its
        tangential motion when ``dp . n < 0``; a motion that leaves the surface is left alone. If the
        slide enters another obstacle, the same rule is applied there (up to
        ``MAX_PROJECTION_PASSES``); with one obstacle this is exactly the paper's Eq. 9.

    The first pass queries all ``N * P`` segments from the points through ``distances`` (most are
    dismissed by a bound computed once per state); later passes query only the segments that entered
    something.
    """
    pts = np.asarray(points, dtype=np.float64)
    if distances is None:
        distances = obstacles.distances(pts)
    elif distances.obstacles is not obstacles:
        raise ValueError("distances were computed for another obstacle set")
    elif distances.points is not pts and (distances.points.shape != pts.shape or not (distances.points == pts).all()):
        raise ValueError("distances were computed for other points")
    return _project(distances, np.array(dps, dtype=np.float64))


def _project(distances: ObstacleDistances, dp: np.ndarray) -> np.ndarray:
    """:func:`project_onto_obstacles` on ``dp`` ``(..., P, 3)`` (a fresh array, overwritten), by the
    compiled loop of :meth:`ObstacleDistances.project`."""
    shape = dp.shape
    flat = np.ascontiguousarray(dp.reshape(-1, 3))
    distances.project(flat, _INWARD_TOL, _LIFT, MAX_PROJECTION_PASSES)
    return flat.reshape(shape)


def _unit_commands(dx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``dx`` ``(N, G, 3)`` -> unit directions ``(N, 3G)`` and ``moving`` ``(N, G)`` (1.0 / 0.0).

    A translation shorter than ``DIRECTION_EPS`` has no direction: its unit vector is 0.
    """
    num_n, num_g, _ = dx.shape
    norm = np.sqrt(np.einsum("ngk,ngk->ng", dx, dx))
    moving = (norm >= DIRECTION_EPS).astype(np.float64)
    inv = moving / np.maximum(norm, DIRECTION_EPS)
    return (dx * inv[..., None]).reshape(num_n, 3 * num_g), moving


def _static_factors(k_g: float, k_r: float):
    """``topology -> (rigid_f, k_g rho, exp(-k_r rho), theta exp(-k_r rho))``: the per-scene factors
    of one directional-rigidity model, cached on the topology."""

    def make(topo):
        return topo.rigid_f, topo.scaled_rho(k_g), topo.decay(k_r), topo.theta_decay(k_r)

    return make


def _static(topo, k_g: float, k_r: float):
    """``(rigid_f, k_g rho, exp(-k_r rho), theta exp(-k_r rho))`` of ``topo``, from its cache."""
    return topo.cached(("directional", k_g, k_r), _static_factors(k_g, k_r))


def _factors(geometry: GraspGeometry, k_g: float, k_D: float, k_r: float):
    """``(w_r, (beta, d_unit, alpha_gain, trans_gain, lever))`` of ``geometry``: the static factors
    from the topology's cache and the state's from the compiled loop
    :func:`~controllers.models.directional_kernels.state_factors`."""
    topo = geometry.topology
    rigid_f, gain, w_r, theta_decay = _static(topo, k_g, k_r)
    return w_r, state_factors(geometry.d, geometry.d_norm, topo.inv_rho, rigid_f, gain, topo.theta, theta_decay,
                              geometry.r, float(k_D), DIRECTION_EPS)


def _every_point(topo) -> np.ndarray:
    """(P,) int64 ``0..P-1``, cached on the topology (the index of a whole-object prediction)."""
    return topo.cached(("every_point",), lambda t: np.arange(t.num_points, dtype=np.int64))


@dataclasses.dataclass(frozen=True, eq=False, repr=False)
class DirectionalRigidityState(GeometryView):
    """The directional-rigidity model evaluated at one state, ready for many commands.

    Attributes (``P`` points, ``G`` grippers; to be read, not written):
        geometry: the shared :class:`GraspGeometry`; its ``points``, ``theta`` ``(P, G)``, ``rho``
            ``(P, G)``, ``closest`` ``(P, G)``, ``d`` ``(P, G, 3)`` and ``r`` ``(P, G, 3)`` are also
            attributes of the state.
        k_g: the model's ``k_g`` [1/m] (``alpha`` is the only command-dependent factor).
        beta: ``(P, G)`` in [0, 1], slackness factor; 1 for held points.
        w_r: ``(P, G)`` in (0, 1], rotational rigidity ``exp(-k_r rho)``.
        d_unit: ``(P, G, 3)``, ``d_ig / |d_ig|``; zero where ``|d_ig| < 1e-9`` (direction undefined).
        alpha_gain: ``(P, G)`` [-], ``k_g * rho_ig``, zero where ``alpha`` is 1 whatever the command
            (held points, undefined direction): ``alpha = exp(alpha_gain * (cos - 1))``.
        obstacles: the obstacle set used for Eq. 9, or None.
        distances: the :class:`~dirigid_suite.geometry.ObstacleDistances` of ``points`` used for Eq. 9
            (given to :meth:`DirectionalRigidity.prepare`, or built on first use), or None without
            obstacles. Share it: its ``dist``, ``normal``, ``penetration`` are the state's.

    The distances and the batch maps are built on first use and kept: a state is cheap to prepare
    for one prediction, and fast for many. Not thread-safe while they are built.
    """

    geometry: GraspGeometry
    k_g: float
    beta: np.ndarray
    w_r: np.ndarray
    d_unit: np.ndarray
    alpha_gain: np.ndarray
    obstacles: ObstacleSet | None = None
    # (P, G): theta * beta, the command-independent part of the translational weight.
    _trans_gain: np.ndarray = dataclasses.field(default=None, repr=False)
    # (P, G, 3): theta w_r r_ig; the rotation term is sum_g dth_g x _lever[:, g].
    _lever: np.ndarray = dataclasses.field(default=None, repr=False)
    # Built on first use (see the properties below): the distances, alpha's block matrix, every point's index.
    _lazy: dict = dataclasses.field(default_factory=dict, repr=False)

    @classmethod
    def build(
        cls, geometry: GraspGeometry, k_g: float, k_D: float, k_r: float, obstacles=None, distances=None
    ) -> DirectionalRigidityState:
        """Compute the command-independent factors of :class:`DirectionalRigidity` for ``geometry``."""
        w_r, (beta, d_unit, alpha_gain, trans_gain, lever) = _factors(geometry, k_g, k_D, k_r)
        return construct(
            cls, geometry=geometry, k_g=k_g, beta=beta, w_r=w_r, d_unit=d_unit, alpha_gain=alpha_gain,
            obstacles=obstacles, _trans_gain=trans_gain, _lever=lever,
            _lazy={} if distances is None else {"distances": distances},
        )

    @property
    def distances(self) -> ObstacleDistances | None:
        """The obstacle distances of the state's points (built on first use), or None without obstacles."""
        if self.obstacles is None:
            return None
        out = self._lazy.get("distances")
        if out is None:
            # The state's points are a validated private copy, never modified.
            out = self._lazy["distances"] = self.obstacles.distances(self.geometry.points, check=False)
        return out

    @property
    def _cos_map(self) -> np.ndarray:
        """(3G, P*G) block matrix: stacked dx @ it = d_unit_ig . dx_g, one matmul for all candidates."""
        out = self._lazy.get("cos_map")
        if out is None:
            out = self._lazy["cos_map"] = self.geometry.dot_map(self.d_unit)
        return out

    def _alpha(self, dx: np.ndarray) -> np.ndarray:
        """``dx`` ``(N, G, 3)`` -> ``alpha`` ``(N, P, G)``."""
        num_n, num_g, _ = dx.shape
        unit, moving = _unit_commands(dx)
        # A gripper that does not translate has unit 0 and moving 0: cos - 1 = 0, alpha = 1.
        cos_m1 = (unit @ self._cos_map).reshape(num_n, self.alpha_gain.shape[0], num_g)
        cos_m1 -= moving[:, None, :]
        return self._attenuation(cos_m1)

    def _attenuation(self, cos_m1: np.ndarray) -> np.ndarray:
        """``cos - 1`` ``(..., P, G)`` -> ``alpha`` in place."""
        np.minimum(cos_m1, 0.0, out=cos_m1)  # rounding of unit vectors must not give alpha > 1
        cos_m1 *= self.alpha_gain
        return np.exp(cos_m1, out=cos_m1)

    def alpha(self, dqs) -> np.ndarray:
        """``alpha`` for commands ``dqs`` ``(N, 6G)`` -> ``(N, P, G)`` in (0, 1]."""
        return self._alpha(check_commands(dqs, self.geometry.num_grippers, batch=True)[..., :3])

    def _motion(self, c: np.ndarray, index: np.ndarray) -> np.ndarray:
        """Unprojected displacements (N, A, 3) of the points ``index`` for commands ``c`` (N, G, 6): the
        compiled loop :func:`~controllers.models.directional_kernels.predict_motion`."""
        return predict_motion(np.ascontiguousarray(c), self.d_unit, self.alpha_gain, self._trans_gain, self._lever,
                              index, DIRECTION_EPS)

    def _predict(self, c: np.ndarray, project: bool) -> np.ndarray:
        dp = self._motion(c, self._every_point)
        if project and self.obstacles is not None:
            dp = _project(self.distances, dp)
        return dp

    @property
    def _every_point(self) -> np.ndarray:
        return _every_point(self.geometry.topology)

    def predict(self, dq, project: bool = True) -> np.ndarray:
        """Predicted displacement ``(P, 3)`` [m] for one command ``dq`` ``(6G,)``.

        ``project=False`` skips the obstacle projection (Eq. 9) even when obstacles were given.
        """
        return self._predict(check_commands(dq, self.geometry.num_grippers, batch=False), project)[0]

    def predict_batch(self, dqs, project: bool = True) -> np.ndarray:
        """Predicted displacements ``(N, P, 3)`` [m] for ``N`` commands ``dqs`` ``(N, 6G)``."""
        return self._predict(check_commands(dqs, self.geometry.num_grippers, batch=True), project)

    def predict_points(self, dqs, index) -> np.ndarray:
        """Unprojected displacements ``(N, A, 3)`` [m] of the points ``index`` ``(A,)`` only, for ``N``
        commands ``dqs`` ``(N, 6G)``: ``predict_batch(dqs, project=False)[:, index]`` without the other
        points' work (a controller scores the few points with a desired motion)."""
        index = np.asarray(index)
        num_p = self._trans_gain.shape[0]
        in_range = index.ndim == 1 and (not index.size or (0 <= index.min() and index.max() < num_p))
        if index.dtype == np.int64 and in_range:
            # Already what the loop takes (a controller's np.flatnonzero, every call): no conversion.
            return self._motion(check_commands(dqs, self.geometry.num_grippers, batch=True), index)
        if index.ndim != 1 or not np.issubdtype(index.dtype, np.integer):
            raise ValueError(f"index must be a 1-D integer array, got {index.dtype} of shape {index.shape}")
        if index.size and (index.min() < -num_p or index.max() >= num_p):
            raise IndexError(f"point index out of range for {num_p} points")
        index = np.where(index < 0, index + num_p, index).astype(np.int64)
        return self._motion(check_commands(dqs, self.geometry.num_grippers, batch=True), index)

    def project(self, dps) -> np.ndarray:
        """Eq. 9 on displacements ``(P, 3)`` or ``(N, P, 3)``; unchanged if there are no obstacles."""
        dps = np.asarray(dps, dtype=np.float64)
        if dps.shape[-2:] != self.geometry.points.shape or dps.ndim not in (2, 3):
            raise ValueError(f"dps must have shape (P, 3) or (N, P, 3) with P = {self.geometry.num_points}")
        if self.obstacles is None:
            return dps.copy()
        return _project(self.distances, dps.copy())


@dataclasses.dataclass(frozen=True)
class DirectionalRigidity:
    """The paper's directional-rigidity model of the object's motion.

    Attributes:
        k_g: [1/m] how strongly a motion that slackens the object (``dx`` against ``d``) attenuates.
        k_D: [-] how strongly existing slack (``|d| < rho``) attenuates translation.
        k_r: [1/m] decay of rotational rigidity with rest geodesic distance.

    Defaults are the paper's and the authors' code's. All must be finite and non-negative.
    """

    k_g: float = 4.0
    k_D: float = 10.0
    k_r: float = 20.0

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            object.__setattr__(self, f.name, check_gain(f.name, getattr(self, f.name)))

    def prepare(
        self,
        points,
        rest_geodesic,
        grasped: Sequence,
        gripper_pos,
        gripper_rot,
        obstacles: ObstacleSet | None = None,
        distances: ObstacleDistances | None = None,
    ) -> DirectionalRigidityState:
        """Compute everything that does not depend on the command, once per state.

        Args:
            points: ``(P, 3)`` [m] current positions.
            rest_geodesic: ``(P, P)`` [m] rest geodesic distances ``rho`` (static: cached by identity,
                see :func:`~controllers.models.grasp_geometry.grasp_topology`).
            grasped: ``G`` integer index arrays, the vertices held by each gripper.
            gripper_pos: ``(G, 3)`` [m] gripper origins.
            gripper_rot: ``(G, 3, 3)`` gripper rotations.
            obstacles: None or an ``ObstacleSet`` already inflated by the object's radius.
            distances: None or ``obstacles.distances(points)``, already computed for this state (e.g.
                for constraints or scoring), so that Eq. 9 reuses it; ``obstacles`` may then be
                omitted. Without it the state builds its own on the first projection.
        """
        obstacles = _check_obstacles(obstacles, distances)
        geometry = GraspGeometry.compute(points, rest_geodesic, grasped, gripper_pos, gripper_rot)
        if distances is not None:
            _check_same_points(distances, geometry)
        return DirectionalRigidityState.build(geometry, self.k_g, self.k_D, self.k_r, obstacles, distances)

    def predict(
        self, points, rest_geodesic, grasped, gripper_pos, gripper_rot, dq, obstacles=None, distances=None
    ) -> np.ndarray:
        """Predicted displacement ``(P, 3)`` [m] for one command ``dq`` ``(6G,)``; see :meth:`prepare`.

        The numbers of ``prepare(...).predict(dq)``, without building the state object (its lazy
        maps serve many commands; one command needs only the factors)."""
        obstacles = _check_obstacles(obstacles, distances)
        geometry = GraspGeometry.compute(points, rest_geodesic, grasped, gripper_pos, gripper_rot)
        if distances is not None:
            _check_same_points(distances, geometry)
        c = check_commands(dq, geometry.num_grippers, batch=False)
        topo = geometry.topology
        rigid_f, gain, _, theta_decay = _static(topo, self.k_g, self.k_r)
        dp = predict_once(c, geometry.d, geometry.d_norm, topo.inv_rho, rigid_f, gain, topo.theta, theta_decay,
                          geometry.r, float(self.k_D), _every_point(topo), DIRECTION_EPS)
        if obstacles is not None:
            if distances is None:
                distances = obstacles.distances(geometry.points, check=False)
            dp = _project(distances, dp)
        return dp[0]

    def predict_batch(
        self, points, rest_geodesic, grasped, gripper_pos, gripper_rot, dqs, obstacles=None, distances=None
    ) -> np.ndarray:
        """Predicted displacements ``(N, P, 3)`` [m] for commands ``dqs`` ``(N, 6G)``."""
        state = self.prepare(points, rest_geodesic, grasped, gripper_pos, gripper_rot, obstacles, distances)
        return state.predict_batch(dqs)


def _check_same_points(distances: ObstacleDistances, geometry: GraspGeometry) -> None:
    pts, own = distances.points, geometry.points
    # Byte equality first (a tenth of the cost of an elementwise comparison at these sizes); equal
    # numbers in other bytes (0.0 and -0.0) still pass by the comparison.
    if pts.shape != own.shape or not (pts.tobytes() == own.tobytes() or (pts == own).all()):
        raise ValueError("distances were computed for other points than this state's")


def _check_obstacles(obstacles, distances):
    """The obstacle set of a state: ``obstacles``, or that of ``distances``; TypeError/ValueError if bad."""
    if distances is not None:
        if not callable(getattr(distances, "entries", None)):
            raise TypeError(f"distances must be None or ObstacleDistances, got {type(distances).__name__}")
        if obstacles is None:
            return distances.obstacles
        if distances.obstacles is not obstacles:
            raise ValueError("distances were computed for another obstacle set")
    if obstacles is not None and not callable(getattr(obstacles, "distances", None)):
        raise TypeError(f"obstacles must be None or an ObstacleSet, got {type(obstacles).__name__}")
    return obstacles
