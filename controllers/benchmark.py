"""``benchmark``: Berenson (IROS 2013), the paper's baseline (after the authors' code).

Weighted damped least squares on the diminishing-rigidity Jacobian toward the desired motion plus a
stretching-correction term, over the step bound, with obstacle avoidance by null-space projection.
As in the authors' experiments (their ``optimization_enabled`` path,
``minSquaredNormSE3VelocityConstraints``), the least squares is solved over the step set by default;
``solve="clamp"`` solves it unconstrained and clamps the answer into the step set (their other path,
``ClampGripperPoseDeltas``). The step set is the one every controller shares
(:class:`dirigid_suite.step_bound.StepBound`: the authors' rotation-weighted step norm, plus a
wrist-speed bound on rotation, which is ours).
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from controllers.base import Controller, ControllerInfo
from controllers.conic import BACKENDS, solve_qp
from controllers.constraints import ConstraintSet, point_motion_map
from controllers.models import DiminishingRigidity
from controllers.problem import gripper_rotations
from controllers.registry import register


def stretching_correction(points, edges, rest_lengths, gamma_s):
    """Per-point correction (P, 3) [m] and weight (P,) for edges stretched past ``gamma_s``.

    For an edge (1, 2) longer than ``gamma_s`` times its rest length, with excess ``e``, node 1 gets
    ``+0.5 e (p2 - p1)`` and node 2 the opposite (as in the authors' code: the edge vector, not its
    direction); each node's weight becomes ``max(weight, 2000 e)``.
    """
    p1, p2 = points[edges[:, 0]], points[edges[:, 1]]
    vec = p2 - p1
    length = np.linalg.norm(vec, axis=1)
    over = length > gamma_s * rest_lengths
    corr = np.zeros_like(points)
    weight = np.zeros(len(points))
    if over.any():
        e = (length - rest_lengths)[over]
        step = 0.5 * e[:, None] * vec[over]
        np.add.at(corr, edges[over, 0], step)
        np.add.at(corr, edges[over, 1], -step)
        np.maximum.at(weight, edges[over, 0], 2000.0 * e)
        np.maximum.at(weight, edges[over, 1], 2000.0 * e)
    return corr, weight


@register("benchmark")
class BenchmarkController(Controller):
    """Berenson 2013 with the stretching correction and obstacle avoidance of the authors' code."""

    @dataclasses.dataclass(frozen=True)
    class Config:
        """Attributes:
            k_t, k_r: diminishing-rigidity gains [1/m]; ``None``: 10 (rope) / 14 (cloth).
            k_c: obstacle-severity gain [1/m]; ``None``: 200 (rope) / 1000 (cloth).
            lambda_floor, lambda_target: damping added when the smallest eigenvalue of
                ``J^T W J`` is below ``lambda_floor``: ``(lambda_target - lambda_min) I``.
            solve: ``"constrained"`` (the least squares minimised over the step set, exactly) or
                ``"clamp"`` (solved unconstrained, then clamped into the step set).
            qp_backend: the constrained solve's conic solver, ``"clarabel"`` (default: the results
                reported were measured with it) or ``"dense"`` (:mod:`controllers.dense_conic`, the
                same minimiser to its tolerance, without Clarabel's setup on every call).
        """

        k_t: float | None = None
        k_r: float | None = None
        k_c: float | None = None
        lambda_floor: float = 1.1e-4
        lambda_target: float = 1.4e-4
        solve: str = "constrained"
        qp_backend: str = "clarabel"

        def __post_init__(self) -> None:
            if self.solve not in ("constrained", "clamp"):
                raise ValueError(f"solve must be 'constrained' or 'clamp', got {self.solve!r}")
            if self.qp_backend not in BACKENDS:
                raise ValueError(f"qp_backend must be one of {', '.join(map(repr, BACKENDS))}, got {self.qp_backend!r}")
            for name in ("k_t", "k_r", "k_c"):
                value = getattr(self, name)
                if value is not None and not (np.isfinite(value) and value >= 0):
                    raise ValueError(f"{name} must be a finite number >= 0 (or None for the default), got {value!r}")
            if not (0 <= self.lambda_floor <= self.lambda_target and np.isfinite(self.lambda_target)):
                raise ValueError("need 0 <= lambda_floor <= lambda_target < inf")

    def reset(self, scene) -> None:
        super().reset(scene)
        defaults = DiminishingRigidity.for_object(scene.kind)
        self.model = DiminishingRigidity(
            k_t=self.config.k_t if self.config.k_t is not None else defaults.k_t,
            k_r=self.config.k_r if self.config.k_r is not None else defaults.k_r,
        )
        self.k_c = self.config.k_c if self.config.k_c is not None else (200.0 if scene.kind == "rope" else 1000.0)
        self._edges = scene.structural_edges
        rest = scene.rest_points
        self._rest_lengths = np.linalg.norm(rest[self._edges[:, 1]] - rest[self._edges[:, 0]], axis=1)

    def act(self, observation: dict) -> np.ndarray:
        t0 = time.perf_counter()
        scene = self.scene
        points = observation["points"]
        jac = self.model.jacobian(points, scene.rest_geodesic, scene.grasped, observation["gripper_pos"],
                                  gripper_rotations(observation))
        delta_err = np.asarray(observation["desired_delta"], float)
        w_err = np.asarray(observation["desired_weight"], float)
        corr, w_str = stretching_correction(points, self._edges, self._rest_lengths, scene.gamma_s)
        # Keep the stretching correction whole and the error term only across it.
        nsq = np.einsum("pk,pk->p", corr, corr)
        along = np.where(nsq > 0, np.einsum("pk,pk->p", delta_err, corr) / np.maximum(nsq, 1e-300), 0.0)
        delta = corr + delta_err - along[:, None] * corr
        w = w_err + w_str
        if w.max() > 0:
            w = w / w.max()
        wr = np.repeat(w, 3)
        jtw = jac.T * wr
        a = jtw @ jac
        lam_min = float(np.linalg.eigvalsh(a)[0])
        if lam_min < self.config.lambda_floor:
            a = a + (self.config.lambda_target - lam_min) * np.eye(len(a))
        b = jtw @ delta.ravel()
        dq = None
        if self.config.solve == "constrained":
            dq, _ = solve_qp(2.0 * a, -2.0 * b, ConstraintSet.step_only(scene.num_grippers, scene.step_bound),
                             backend=self.config.qp_backend)
        if dq is None:  # "clamp", or the conic solve failed (never seen): the authors' other path
            dq = scene.step_bound.clip(np.linalg.solve(a, b))
        dq = self._avoid_obstacles(dq, observation)
        self.last_info = ControllerInfo(solve_time_s=time.perf_counter() - t0, model_evals=1, iterations=1,
                                        objective=float(np.sum(wr * (jac @ dq - delta.ravel()) ** 2)))
        return dq

    def _avoid_obstacles(self, dq: np.ndarray, observation: dict) -> np.ndarray:
        """Blend toward motion away from the nearest obstacle as it gets close (null-space projection)."""
        c = dq.reshape(-1, 6).copy()
        step = self.scene.step_bound
        d_max = step.d_max
        for g in range(len(c)):
            dist = float(observation["gripper_obstacle_distance"][g])
            n = np.asarray(observation["gripper_obstacle_normal"][g], float)
            if not np.any(n):
                continue
            severity = min(1.0, float(np.exp(-self.k_c * (dist - 0.005))))
            if severity < 1e-6:
                continue
            jc = point_motion_map(observation["gripper_obstacle_point"][g] - observation["gripper_pos"][g])
            pinv = np.linalg.pinv(jc)
            v_avoid = pinv @ n
            v_avoid *= d_max / max(float(step.norms(v_avoid)[0]), 1e-300)  # a whole step in the step norm
            null = np.eye(6) - pinv @ jc
            c[g] = severity * (v_avoid + null @ c[g]) + (1.0 - severity) * c[g]
        return step.clip(c.ravel())
