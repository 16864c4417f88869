"""``dirigid``: the paper's problem (Eq. 1) as a CasADi NLP on the directional-rigidity model.

The model, the objective and the constraints are one symbolic expression in the command, with every
per-state quantity a parameter, so the NLP is built once per scene (per point and gripper count)
and re-solved each step with new parameters and a warm start; derivatives are exact (CasADi's AD).

Obstacle projection (Eq. 9) enters the NLP through each point's nearest obstacle surface taken as a
plane (distance ``l_i``, normal ``n_i``): projecting onto a plane is ``dp + max(0, -dp.n - l) n``,
exact for the table and first order for curved obstacles over one step. Each stretching cone enters
as the pyramid inscribed in it (``cone_sides`` faces, linear rows like the collision rows): every
command it admits satisfies the exact cone, and the solver (IPOPT by default) converges in a few
iterations, where a smoothed second-order cone made SQP zigzag along the cone's intersection with
the step-bound ball until its iteration limit. The returned command is checked
against the exact constraints and scored with the NumPy model; if the solver fails, the best
feasible candidate (warm start, no motion) is sent and the failure counted.
"""

from __future__ import annotations

import dataclasses
import functools
import time

import casadi as ca
import numpy as np

from controllers.base import Controller, ControllerInfo
from controllers.constraints import build_constraints
from controllers.dirigid_pgd import DirigidParams
from controllers.models import DirectionalRigidity
from controllers.problem import Problem
from controllers.projection import feasible_set, project
from controllers.registry import register

_FAR = 1e3  # [m] plane distance of points too far from any obstacle to reach it in one step


# Per-point parameters, in the order of the rows of the (m, P) parameter matrix of the mapped
# per-point objective (G grippers): per gripper (trans_gain, alpha_gain, rot_gain, d_unit (3),
# lever (3)), then the plane normal (3) and distance, the desired displacement (3) and the weight.
def _point_rows(num_g: int) -> int:
    return 9 * num_g + 8


# Scene-level parameters: the linear rows A (R, 6G) row-major (collision, links, cone pyramids)
# and their bounds b (R); the step bound, the objective scale, the step norm's rotation weight and
# the rotation bound over d_max.
def _global_size(num_g: int, num_rows: int) -> int:
    return num_rows * (6 * num_g + 1) + 4


def _soft_plus(x, eps):
    return 0.5 * (x + ca.sqrt(x * x + eps * eps))


def _point_objective(num_g: int) -> ca.Function:
    """``w |delta - dp|^2`` of one point as a function of the scaled command and its parameters."""
    x = ca.SX.sym("x", 6 * num_g)
    d_max = ca.SX.sym("d_max")
    q = ca.SX.sym("q", _point_rows(num_g))
    dq = d_max * x
    # Smoothing of |dx| in alpha's cosine and of the plane projection's max(0, .): 10 um at the
    # default step bound, far below any motion that matters, and it keeps the Hessian bounded.
    eps = 1e-3 * d_max
    dp = ca.SX.zeros(3)
    for g in range(num_g):
        o = 9 * g
        trans_gain, alpha_gain, rot_gain = q[o], q[o + 1], q[o + 2]
        d_unit, lever = q[o + 3 : o + 6], q[o + 6 : o + 9]
        dx, dth = dq[6 * g : 6 * g + 3], dq[6 * g + 3 : 6 * g + 6]
        cos = ca.dot(d_unit, dx) / ca.sqrt(ca.dot(dx, dx) + eps**2)
        dp += trans_gain * ca.exp(alpha_gain * (cos - 1.0)) * dx + rot_gain * ca.cross(dth, lever)
    o = 9 * num_g
    n, dist, delta, weight = q[o : o + 3], q[o + 3], q[o + 4 : o + 7], q[o + 7]
    dp += _soft_plus(-ca.dot(dp, n) - dist, eps) * n  # Eq. 9 against the point's nearest plane
    err = delta - dp
    return ca.Function("point_objective", [x, d_max, q], [weight * ca.dot(err, err)])


def build_nlp(num_p: int, num_g: int, num_rows: int) -> tuple[dict, np.ndarray, np.ndarray]:
    """The NLP ``{x, p, f, g}`` over ``num_p`` point slots and ``num_g`` grippers with its bounds.

    Variables are ``dq / d_max``; per gripper two rows bound the step (weighted norm, rotation).

    One symbolic expression (SX: CasADi's fastest evaluation for small dense problems) of the
    per-point objective summed over the slots.
    """
    x = ca.SX.sym("x", 6 * num_g)
    q = ca.SX.sym("q", _point_rows(num_g), num_p)
    s = ca.SX.sym("s", _global_size(num_g, num_rows))
    n_x = 6 * num_g
    rows_a = ca.reshape(s[: num_rows * n_x], n_x, num_rows).T  # row-major packing
    rows_b = s[num_rows * n_x : num_rows * (n_x + 1)]
    o = num_rows * (n_x + 1)
    d_max, f_scale, weight, rot_bound = s[o], s[o + 1], s[o + 2], s[o + 3]

    point_f = _point_objective(num_g)
    f = sum(point_f(x, d_max, q[:, k]) for k in range(num_p)) / f_scale

    # The step set (dirigid_suite.step_bound): weighted norm |[x_t, w x_r]| <= 1 and |x_r| <= rot_bound.
    rows = []
    for g in range(num_g):
        x_t, x_r = x[6 * g : 6 * g + 3], x[6 * g + 3 : 6 * g + 6]
        rows += [ca.dot(x_t, x_t) + weight**2 * ca.dot(x_r, x_r) - 1.0, ca.dot(x_r, x_r) - rot_bound**2]  # <= 0
    rows += [(ca.dot(rows_a[r, :].T, d_max * x) - rows_b[r]) / d_max for r in range(num_rows)]
    lbg = np.concatenate([-np.inf * np.ones(2 * num_g), np.zeros(num_rows)])
    ubg = np.concatenate([np.zeros(2 * num_g), np.inf * np.ones(num_rows)])
    nlp = {"x": x, "p": ca.vertcat(ca.vec(q), s), "f": f, "g": ca.vertcat(*rows)}
    return nlp, lbg, ubg


def solver_options(solver: str, max_iter: int, tol: float, verbose: bool = False) -> dict:
    """CasADi options of the NLP plugin ``solver``."""
    if solver == "ipopt":
        return {"ipopt.print_level": 5 if verbose else 0, "print_time": False, "ipopt.sb": "yes",
                "ipopt.max_iter": max_iter, "ipopt.tol": tol, "ipopt.constr_viol_tol": 1e-8,
                "ipopt.warm_start_init_point": "yes",
                "ipopt.mu_strategy": "adaptive"}
    return {"print_time": False, "print_header": verbose, "print_iteration": verbose, "print_status": verbose,
            "max_iter": max_iter, "tol_pr": 1e-8, "tol_du": tol, "qpsol": "qrqp",
            "qpsol_options": {"print_iter": False, "print_header": False, "error_on_fail": False},
            "convexify_strategy": "regularize", "error_on_fail": False}


@functools.lru_cache(maxsize=16)
def _build_solver(num_p: int, num_g: int, num_rows: int, solver: str, max_iter: int, tol: float):
    """The solver for :func:`build_nlp`, built once per size in a process."""
    nlp, lbg, ubg = build_nlp(num_p, num_g, num_rows)
    return ca.nlpsol("dirigid", solver, nlp, solver_options(solver, max_iter, tol)), lbg, ubg


@register("dirigid")
class DirigidController(Controller):
    """The paper's controller: Eq. 1 on the directional-rigidity model, solved as a CasADi NLP."""

    @dataclasses.dataclass(frozen=True)
    class Config(DirigidParams):
        """Attributes (beyond :class:`DirigidParams`):
            solver: CasADi NLP plugin, ``"ipopt"`` (interior point: robust when many pyramid faces meet
                at the cone's apex) or ``"sqpmethod"`` (SQP with CasADi's active-set QP solver, which
                stalls on that degeneracy more often).
            max_iter: solver iterations per call; tol: tolerance on stationarity (the objective is
                scaled to 1 at no motion; primal feasibility is held to 1e-8 and then checked
                exactly).
            plane_range: points nearer than ``plane_range * d_max`` to an obstacle get its plane.
            cone_sides: faces of the pyramid inscribed in each stretching cone (16: its half-angle's
                tangent is cut by at most 2%).
        """

        solver: str = "ipopt"
        max_iter: int = 30
        tol: float = 1e-4
        plane_range: float = 3.0
        cone_sides: int = 16

        def __post_init__(self) -> None:
            super().__post_init__()
            if self.solver not in ("sqpmethod", "ipopt"):
                raise ValueError(f"solver must be 'sqpmethod' or 'ipopt', got {self.solver!r}")

    def reset(self, scene) -> None:
        super().reset(scene)
        cfg = self.config
        self.model = DirectionalRigidity(k_g=cfg.k_g, k_D=cfg.k_D, k_r=cfg.k_r)
        g = scene.num_grippers
        self._build = functools.partial(_build_solver, num_g=g, solver=cfg.solver,
                                        max_iter=cfg.max_iter, tol=cfg.tol)
        self._previous = np.zeros(scene.action_size)
        self._lam_g = None
        self._failures = 0

    def _parameters(self, problem: Problem, cons, observation: dict) -> tuple[int, int, np.ndarray]:
        """The NLP's parameter vector at this state: per-point matrix (column-major) then scene data."""
        st = problem.state
        points = observation["points"]
        num_p, num_g = st.theta.shape
        plane_n = np.zeros_like(points)
        plane_l = np.full(num_p, _FAR)
        if self.scene.obstacles:
            dist, normal, _ = self.scene.obstacle_set.signed_distance(points)
            near = dist < self.config.plane_range * cons.d_max
            plane_n[near] = normal[near]
            plane_l[near] = np.maximum(dist[near], 0.0)
        per_gripper = np.concatenate(
            [(st.theta * st.beta)[..., None], st.alpha_gain[..., None], (st.theta * st.w_r)[..., None], st.d_unit,
             st.r], axis=2,
        ).reshape(num_p, 9 * num_g)
        q = np.hstack([per_gripper, plane_n, plane_l[:, None], problem.delta, problem.weight[:, None]])
        # Only points with a positive weight enter the objective: the NLP gets those, in slots
        # padded with zero-weight rows (a few solver sizes, each built once).
        active = np.flatnonzero(problem.weight > 0)
        slots = min(num_p, max(8, 1 << int(np.ceil(np.log2(max(len(active), 1))))))
        q_slots = np.zeros((slots, q.shape[1]))
        q_slots[: len(active)] = q[active]
        f_scale = max(float(np.dot(problem.weight, np.einsum("pk,pk->p", problem.delta, problem.delta))), 1e-12)
        rows_a, rows_b = cons.polyhedral(self.config.cone_sides)
        step = cons.step
        scene_part = np.concatenate([rows_a.ravel(), rows_b, [step.d_max, f_scale, step.rotation_weight,
                                                               step.max_rotation / step.d_max]])
        # q is (slots, m) here; the NLP's (m, slots) matrix is vectorised column-major: row by row.
        return slots, len(rows_b), np.concatenate([q_slots.ravel(), scene_part])

    def act(self, observation: dict) -> np.ndarray:
        t0 = time.perf_counter()
        cfg = self.config
        problem = Problem(self.scene, observation, self.model)
        full = build_constraints(self.scene, observation, cfg.l_c, cfg.s_s)
        cons, warm, status = feasible_set(self._previous, full)
        slots, num_rows, params = self._parameters(problem, cons, observation)
        solver, lbg, ubg = self._build(slots, num_rows=num_rows)
        args = {"x0": warm / cons.d_max, "p": params, "lbg": lbg, "ubg": ubg}
        if self._lam_g is not None and len(self._lam_g) == len(lbg):  # same rows as last step
            args["lam_g0"] = self._lam_g
        iters, nlp_evals = 0, 0
        try:
            sol = solver(**args)
            stats = solver.stats()
            iters = int(stats.get("iter_count", 0))
            # Objective evaluations, with or without derivatives (names differ between plugins).
            nlp_evals = sum(int(v) for k, v in stats.items() if k.startswith("n_call_nlp_") and
                            any(t in k for t in ("_f", "fg", "hess")))
            x = np.asarray(sol["x"], float).ravel() * cons.d_max
            self._lam_g = np.asarray(sol["lam_g"], float).ravel()
            if not stats.get("success", False):
                status = f"solver: {stats.get('return_status', 'failed')}"
                self._failures += 1
        except RuntimeError as exc:  # CasADi raises on evaluation errors
            x, status = np.full(self.scene.action_size, np.nan), f"solver error: {exc}"
            self._failures += 1
        # Candidates: the NLP's answer (repaired onto the exact set if needed), the warm start and
        # no motion; send the feasible one with the best NumPy objective.
        candidates = []
        if np.all(np.isfinite(x)):
            candidates.append(x if cons.feasible(x) else project(x, cons)[0])
        candidates += [warm, np.zeros_like(warm)]
        candidates = [c for c in candidates if cons.feasible(c)]
        if not candidates:  # only when nothing is feasible: send no motion and say so
            candidates = [np.zeros_like(warm)]
            status = "no feasible command found; sent no motion"
            self._failures += 1
        values = problem.objective_batch(np.array(candidates))
        best = int(np.argmin(values))
        dq = candidates[best]
        self._previous = dq
        self.last_info = ControllerInfo(
            solve_time_s=time.perf_counter() - t0, objective=float(values[best]),
            model_evals=problem.evals + nlp_evals,
            iterations=iters, status=status, active_constraints=cons.active(dq), failures=self._failures,
        )
        self._debug = (problem, cons, dq)
        return dq
