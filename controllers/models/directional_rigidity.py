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
import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from controllers.models.grasp_geometry import (
    DIRECTION_EPS,
    GeometryView,
    GraspGeometry,
    check_commands,
    check_gain,
)

if TYPE_CHECKING:
    from dirigid_suite.geometry import ObstacleSet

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


def project_onto_obstacles(points: np.ndarray, dps: np.ndarray, obstacles: ObstacleSet) -> np.ndarray:
    """Eq. 9: remove the part of each predicted motion that penetrates an obstacle.

    Args:
        points: ``(P, 3)`` [m] current positions ``p_i``.
        dps: ``(P, 3)`` or ``(N, P, 3)`` [m] predicted displacements.
        obstacles: the obstacles, already inflated by the object's radius.

    Returns:
        Projected displacements, the shape of ``dps``. If ``p_i -> p_i + dp_i`` first enters an
        obstacle at fraction ``lam`` with outward normal ``n``,
        ``dp <- lam dp + (1 - lam)(I - n n^T) dp``: the point goes to the surface and slides along its
        tangent plane for the rest of the step. A point already in contact (``lam = 0``) keeps its
        tangential motion when ``dp . n < 0``; a motion that leaves the surface is left alone. If the
        slide enters another obstacle, the same rule is applied there (up to
        ``MAX_PROJECTION_PASSES``); with one obstacle this is exactly the paper's Eq. 9.

    The first pass is one ``segment_entry`` query over all ``N * P`` segments; later passes query
    only the segments that entered something.
    """
    shape = dps.shape
    starts = np.broadcast_to(points, shape).reshape(-1, 3)
    dp = np.array(dps, dtype=np.float64).reshape(-1, 3)
    lam, n, ndot, hit = _entries(obstacles, starts, dp)
    if not hit.any():
        return dp.reshape(shape)
    idx = np.flatnonzero(hit)
    base, rest, lift = _slide(obstacles, starts[idx], dp[idx], lam[hit], n[hit], ndot[hit])
    dp[idx] = base + rest - starts[idx]
    for _ in range(MAX_PROJECTION_PASSES - 1):
        lam, n, ndot, hit = _entries(obstacles, base + lift, rest)
        if not hit.any():
            return dp.reshape(shape)
        idx = idx[hit]
        base, rest, lift = _slide(obstacles, base[hit], rest[hit], lam[hit], n[hit], ndot[hit])
        dp[idx] = base + rest - starts[idx]
    lam, _, _, hit = _entries(obstacles, base + lift, rest)
    dp[idx[hit]] = base[hit] + lam[hit, None] * rest[hit] - starts[idx[hit]]
    return dp.reshape(shape)


def _entries(obstacles: ObstacleSet, starts: np.ndarray, v: np.ndarray):
    """First entry of segments ``starts -> starts + v`` ``(M, 3)``: lam, normal, n . v, entering."""
    lam, n, _ = obstacles.segment_entry(starts, starts + v)
    ndot = np.einsum("ij,ij->i", n, v)
    vnorm = np.sqrt(np.einsum("ij,ij->i", v, v))
    hit = (lam < 1.0) & (ndot < -_INWARD_TOL * vnorm)
    return lam, n, ndot, hit


def _slide(obstacles: ObstacleSet, start, v, lam, n, ndot):
    """Entry point, tangential remainder of the motion, and the lift of the next query (all (M, 3))."""
    base = start + lam[:, None] * v
    rest = (1.0 - lam)[:, None] * (v - ndot[:, None] * n)
    depth = np.full(lam.shape, _LIFT)
    inside = lam == 0.0  # in contact or penetrating already: lift the query out of the obstacle
    if inside.any():
        depth[inside] += np.maximum(-obstacles.signed_distance(base[inside])[0], 0.0)
    return base, rest, n * depth[:, None]


def _unit_commands(dx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``dx`` ``(N, G, 3)`` -> unit directions ``(N, 3G)`` and ``moving`` ``(N, G)`` (1.0 / 0.0).

    A translation shorter than ``DIRECTION_EPS`` has no direction: its unit vector is 0.
    """
    num_n, num_g, _ = dx.shape
    if num_n == 1:
        # One command (the common single-prediction call): G <= 2 norms in Python floats cost a
        # third of the numpy calls, whose fixed overhead dominates at this size.
        unit, moving = [], []
        for x, y, z in dx[0].tolist():
            norm = math.sqrt(x * x + y * y + z * z)
            s = 1.0 / norm if norm >= DIRECTION_EPS else 0.0
            unit += (x * s, y * s, z * s)
            moving.append(1.0 if norm >= DIRECTION_EPS else 0.0)
        return np.array(unit)[None], np.array(moving)[None]
    norm = np.sqrt(np.einsum("ngk,ngk->ng", dx, dx))
    moving = (norm >= DIRECTION_EPS).astype(np.float64)
    inv = moving / np.maximum(norm, DIRECTION_EPS)
    return (dx * inv[..., None]).reshape(num_n, 3 * num_g), moving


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
    """

    geometry: GraspGeometry
    k_g: float
    beta: np.ndarray
    w_r: np.ndarray
    d_unit: np.ndarray
    alpha_gain: np.ndarray
    obstacles: ObstacleSet | None = None
    # (3G, P*G) block matrix: stacked dx @ it = d_unit_ig . dx_g, one matmul for all candidates.
    _cos_map: np.ndarray = dataclasses.field(default=None, repr=False)
    # (P, G): theta * beta, the command-independent part of the translational weight.
    _trans_gain: np.ndarray = dataclasses.field(default=None, repr=False)
    # (3G, 3P): stacked dth @ it = sum_g theta w_r (dth_g x r_ig), stacked over points.
    _rot_map_t: np.ndarray = dataclasses.field(default=None, repr=False)

    @classmethod
    def build(cls, geometry: GraspGeometry, k_g: float, k_D: float, k_r: float, obstacles=None):
        """Compute the command-independent factors of :class:`DirectionalRigidity` for ``geometry``."""
        topo = geometry.topology
        # |d|/rho is the paper's tautness ratio; a held point (rho = 0) is taut by definition.
        ratio = geometry.d_norm * topo.inv_rho
        ratio += topo.rigid_f
        beta = np.minimum(ratio, 1.0, out=ratio)
        beta **= k_D
        w_r = topo.decay(k_r)
        defined = geometry.d_norm >= DIRECTION_EPS
        inv_norm = defined / np.maximum(geometry.d_norm, DIRECTION_EPS)
        d_unit = geometry.d * inv_norm[..., None]
        alpha_gain = defined * topo.scaled_rho(k_g)
        cos_map = geometry.dot_map(d_unit)
        trans_gain = topo.theta * beta
        rot_map_t = geometry.rotation_map(topo.theta_decay(k_r)).T
        return cls(geometry, k_g, beta, w_r, d_unit, alpha_gain, obstacles, cos_map, trans_gain, rot_map_t)

    def _alpha(self, dx: np.ndarray) -> np.ndarray:
        """``dx`` ``(N, G, 3)`` -> ``alpha`` ``(N, P, G)``."""
        num_n, num_g, _ = dx.shape
        unit, moving = _unit_commands(dx)
        # A gripper that does not translate has unit 0 and moving 0: cos - 1 = 0, alpha = 1.
        cos_m1 = (unit @ self._cos_map).reshape(num_n, self.alpha_gain.shape[0], num_g)
        cos_m1 -= moving[:, None, :]
        np.minimum(cos_m1, 0.0, out=cos_m1)  # rounding of unit vectors must not give alpha > 1
        cos_m1 *= self.alpha_gain
        return np.exp(cos_m1, out=cos_m1)

    def alpha(self, dqs) -> np.ndarray:
        """``alpha`` for commands ``dqs`` ``(N, 6G)`` -> ``(N, P, G)`` in (0, 1]."""
        return self._alpha(check_commands(dqs, self.geometry.num_grippers, batch=True)[..., :3])

    def _predict(self, c: np.ndarray, project: bool) -> np.ndarray:
        num_n, num_g, _ = c.shape
        dx = c[..., :3]
        w = self._alpha(dx)
        w *= self._trans_gain
        dp = w @ dx  # (N, P, G) @ (N, G, 3): sum over grippers
        dp += (c[..., 3:].reshape(num_n, 3 * num_g) @ self._rot_map_t).reshape(dp.shape)
        if project and self.obstacles is not None:
            dp = project_onto_obstacles(self.geometry.points, dp, self.obstacles)
        return dp

    def predict(self, dq, project: bool = True) -> np.ndarray:
        """Predicted displacement ``(P, 3)`` [m] for one command ``dq`` ``(6G,)``.

        ``project=False`` skips the obstacle projection (Eq. 9) even when obstacles were given.
        """
        return self._predict(check_commands(dq, self.geometry.num_grippers, batch=False), project)[0]

    def predict_batch(self, dqs, project: bool = True) -> np.ndarray:
        """Predicted displacements ``(N, P, 3)`` [m] for ``N`` commands ``dqs`` ``(N, 6G)``."""
        return self._predict(check_commands(dqs, self.geometry.num_grippers, batch=True), project)

    def project(self, dps) -> np.ndarray:
        """Eq. 9 on displacements ``(P, 3)`` or ``(N, P, 3)``; unchanged if there are no obstacles."""
        dps = np.asarray(dps, dtype=np.float64)
        if dps.shape[-2:] != self.geometry.points.shape or dps.ndim not in (2, 3):
            raise ValueError(f"dps must have shape (P, 3) or (N, P, 3) with P = {self.geometry.num_points}")
        if self.obstacles is None:
            return dps.copy()
        return project_onto_obstacles(self.geometry.points, dps, self.obstacles)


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
        """
        if obstacles is not None and not callable(getattr(obstacles, "segment_entry", None)):
            raise TypeError(f"obstacles must be None or an ObstacleSet, got {type(obstacles).__name__}")
        geometry = GraspGeometry.compute(points, rest_geodesic, grasped, gripper_pos, gripper_rot)
        return DirectionalRigidityState.build(geometry, self.k_g, self.k_D, self.k_r, obstacles)

    def predict(
        self, points, rest_geodesic, grasped, gripper_pos, gripper_rot, dq, obstacles=None
    ) -> np.ndarray:
        """Predicted displacement ``(P, 3)`` [m] for one command ``dq`` ``(6G,)``; see :meth:`prepare`."""
        return self.prepare(points, rest_geodesic, grasped, gripper_pos, gripper_rot, obstacles).predict(dq)

    def predict_batch(
        self, points, rest_geodesic, grasped, gripper_pos, gripper_rot, dqs, obstacles=None
    ) -> np.ndarray:
        """Predicted displacements ``(N, P, 3)`` [m] for commands ``dqs`` ``(N, 6G)``."""
        state = self.prepare(points, rest_geodesic, grasped, gripper_pos, gripper_rot, obstacles)
        return state.predict_batch(dqs)
