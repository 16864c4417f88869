"""``dirigid``: the paper's problem (Eq. 1, design §5) as a CasADi NLP on the directional-rigidity model.

The model, the objective and the constraints are one symbolic expression in the command, with every
per-state quantity a parameter, so the NLP is built once per scene (per point and gripper count)
and re-solved each step with new parameters and a warm start; derivatives are exact (CasADi's AD).

Obstacle projection (Eq. 9) enters the NLP through each point's nearest obstacle surface taken as a
plane (distance ``l_i``, normal ``n_i``): projecting onto a plane is ``dp + max(0, -dp.n - l) n``,
exact for the table and first order for curved obstacles over one step. The cone ``u.v >= s|v|`` is
written with a smoothed norm (see ``_CONE_EPS``). The returned command is checked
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
_CONE_EPS = 1e-4  # smoothing of |v| in the cone row, in units of d_max


@dataclasses.dataclass(frozen=True)
class _Layout:
    """Where each per-state quantity sits in the NLP's parameter vector."""

    num_p: int
    num_g: int

    @functools.cached_property
    def slices(self) -> dict[str, tuple[slice, tuple[int, ...]]]:
        p, g = self.num_p, self.num_g
        n_cone = g * (g - 1)
        shapes = {
            "trans_gain": (p, g), "alpha_gain": (p, g), "d_unit": (p, g, 3), "rot_gain": (p, g),
            "lever": (p, g, 3), "plane_n": (p, 3), "plane_l": (p,), "delta": (p, 3), "weight": (p,),
            "coll_n": (g, 3), "coll_b": (g,), "cone_axis": (n_cone, 3), "cone_lever": (n_cone, 3),
            "cone_on": (n_cone,), "cos_half": (1,), "d_max": (1,), "f_scale": (1,),
        }
        out, start = {}, 0
        for name, shape in shapes.items():
            size = int(np.prod(shape))
            out[name] = (slice(start, start + size), shape)
            start += size
        return out

    @property
    def size(self) -> int:
        return max(s.stop for s, _ in self.slices.values())

    def pack(self, **values) -> np.ndarray:
        vec = np.zeros(self.size)
        for name, (sl, shape) in self.slices.items():
            vec[sl] = np.broadcast_to(np.asarray(values[name], float), shape).ravel()
        return vec

    def unpack(self, p) -> dict:
        """Symbolic views of the parameter vector, as lists of rows where a shape has rows."""
        return {name: p[sl] for name, (sl, _) in self.slices.items()}


def _soft_plus(x, eps):
    return 0.5 * (x + ca.sqrt(x * x + eps * eps))


@functools.lru_cache(maxsize=16)
def _build_solver(num_p: int, num_g: int, cone_pairs: tuple, solver: str, max_iter: int, tol: float):
    """The NLP for ``num_p`` points and ``num_g`` grippers; variables are ``dq / d_max``."""
    lay = _Layout(num_p, num_g)
    x = ca.SX.sym("x", 6 * num_g)
    p = ca.SX.sym("p", lay.size)
    v = lay.unpack(p)
    d_max = v["d_max"][0]
    dq = d_max * x
    # Smoothing of |dx| in alpha's cosine and of the plane projection's max(0, .): 10 um at the
    # default step bound, far below any motion that matters, and it keeps the Hessian bounded.
    eps_dir = 1e-3 * d_max

    def mat(name, rows, cols):
        return ca.reshape(v[name], cols, rows).T  # row-major packing

    tg, ag, rg = mat("trans_gain", num_p, num_g), mat("alpha_gain", num_p, num_g), mat("rot_gain", num_p, num_g)
    du = [mat("d_unit", num_p, 3 * num_g)[:, 3 * g : 3 * g + 3] for g in range(num_g)]
    lev = [mat("lever", num_p, 3 * num_g)[:, 3 * g : 3 * g + 3] for g in range(num_g)]
    dp = ca.SX.zeros(num_p, 3)
    for g in range(num_g):
        dx, dth = dq[6 * g : 6 * g + 3], dq[6 * g + 3 : 6 * g + 6]
        cos = ca.mtimes(du[g], dx) / ca.sqrt(ca.dot(dx, dx) + eps_dir**2)
        alpha = ca.exp(ag[:, g] * (cos - 1.0))
        dp += ca.repmat(tg[:, g] * alpha, 1, 3) * ca.repmat(dx.T, num_p, 1)
        # dth x r for every point: rows of (r x dth) negated.
        r = lev[g]
        cross = ca.horzcat(dth[1] * r[:, 2] - dth[2] * r[:, 1], dth[2] * r[:, 0] - dth[0] * r[:, 2],
                           dth[0] * r[:, 1] - dth[1] * r[:, 0])
        dp += ca.repmat(rg[:, g], 1, 3) * cross
    n = mat("plane_n", num_p, 3)
    pen = _soft_plus(-ca.sum2(dp * n) - v["plane_l"], 1e-3 * d_max)
    dp = dp + ca.repmat(pen, 1, 3) * n
    err = mat("delta", num_p, 3) - dp
    f = ca.dot(v["weight"], ca.sum2(err * err)) / v["f_scale"][0]

    rows = []
    for g in range(num_g):
        c = x[6 * g : 6 * g + 6]
        rows.append(ca.dot(c, c) - 1.0)  # <= 0
    coll_n = mat("coll_n", num_g, 3)
    for g in range(num_g):
        rows.append((ca.dot(coll_n[g, :].T, dq[6 * g : 6 * g + 3]) - v["coll_b"][g]) / d_max)  # >= 0
    axis, clev = mat("cone_axis", len(cone_pairs), 3), mat("cone_lever", len(cone_pairs), 3)
    s = v["cos_half"][0]
    for j, (g, _k) in enumerate(cone_pairs):
        dx, dth = x[6 * g : 6 * g + 3], x[6 * g + 3 : 6 * g + 6]
        rv = clev[j, :].T
        vel = dx + ca.cross(dth, rv)
        uv = ca.dot(axis[j, :].T, vel)
        on = v["cone_on"][j]
        # u.v >= s sqrt(|v|^2 + eps^2) - s eps: smooth, v = 0 feasible, and looser than the exact
        # cone by at most s*eps (the answer is checked, and repaired if needed, against the exact one).
        rows.append(on * (uv - s * ca.sqrt(ca.dot(vel, vel) + _CONE_EPS**2) + s * _CONE_EPS))  # >= 0
    g_expr = ca.vertcat(*rows)
    n_cone_rows = len(cone_pairs)
    lbg = np.concatenate([-np.inf * np.ones(num_g), np.zeros(num_g), np.zeros(n_cone_rows)])
    ubg = np.concatenate([np.zeros(num_g), np.inf * np.ones(num_g), np.inf * np.ones(n_cone_rows)])
    nlp = {"x": x, "p": p, "f": f, "g": g_expr}
    if solver == "ipopt":
        opts = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes", "ipopt.max_iter": max_iter,
                "ipopt.tol": tol, "ipopt.warm_start_init_point": "yes", "ipopt.mu_strategy": "adaptive"}
    else:
        opts = {"print_time": False, "print_header": False, "print_iteration": False, "print_status": False,
                "max_iter": max_iter, "tol_pr": tol, "tol_du": tol, "qpsol": "qrqp",
                "qpsol_options": {"print_iter": False, "print_header": False, "error_on_fail": False},
                "convexify_strategy": "regularize", "error_on_fail": False}
    return ca.nlpsol("dirigid", solver, nlp, opts), lay, lbg, ubg


@register("dirigid")
class DirigidController(Controller):
    """The paper's controller: Eq. 1 on the directional-rigidity model, solved as a CasADi NLP."""

    @dataclasses.dataclass(frozen=True)
    class Config(DirigidParams):
        """Attributes (beyond :class:`DirigidParams`):
            solver: CasADi NLP plugin, ``"sqpmethod"`` (SQP with CasADi's QP solver) or ``"ipopt"``.
            max_iter: solver iterations per call; tol: solver tolerance.
            plane_range: points nearer than ``plane_range * d_max`` to an obstacle get its plane.
        """

        solver: str = "sqpmethod"
        max_iter: int = 30
        tol: float = 1e-6
        plane_range: float = 3.0

        def __post_init__(self) -> None:
            if self.solver not in ("sqpmethod", "ipopt"):
                raise ValueError(f"solver must be 'sqpmethod' or 'ipopt', got {self.solver!r}")

    def reset(self, scene) -> None:
        super().reset(scene)
        cfg = self.config
        self.model = DirectionalRigidity(k_g=cfg.k_g, k_D=cfg.k_D, k_r=cfg.k_r)
        g = scene.num_grippers
        self._pairs = tuple((a, b) for a in range(g) for b in range(g) if a != b)
        self._solver, self._layout, self._lbg, self._ubg = _build_solver(
            scene.num_points, g, self._pairs, cfg.solver, cfg.max_iter, cfg.tol
        )
        self._previous = np.zeros(scene.action_size)
        self._lam_g = None
        self._failures = 0

    def _parameters(self, problem: Problem, cons, observation: dict) -> np.ndarray:
        st = problem.state
        points = observation["points"]
        plane_n = np.zeros_like(points)
        plane_l = np.full(len(points), _FAR)
        if self.scene.obstacles:
            dist, normal, _ = self.scene.obstacle_set.signed_distance(points)
            near = dist < self.config.plane_range * cons.d_max
            plane_n[near] = normal[near]
            plane_l[near] = np.maximum(dist[near], 0.0)
        cone_axis = np.zeros((len(self._pairs), 3))
        cone_lever = np.zeros((len(self._pairs), 3))
        cone_on = np.zeros(len(self._pairs))
        for cone in cons.cones:
            j = self._pairs.index((cone.gripper, cone.other))
            cone_axis[j] = cone.axis
            cone_lever[j] = cone.origin - observation["gripper_pos"][cone.gripper]
            cone_on[j] = 1.0
        f_scale = max(float(np.dot(problem.weight, np.einsum("pk,pk->p", problem.delta, problem.delta))), 1e-12)
        return self._layout.pack(
            trans_gain=st.theta * st.beta, alpha_gain=st.alpha_gain, d_unit=st.d_unit, rot_gain=st.theta * st.w_r,
            lever=st.r, plane_n=plane_n, plane_l=plane_l, delta=problem.delta, weight=problem.weight,
            coll_n=cons.collision_normal, coll_b=cons.collision_rhs, cone_axis=cone_axis, cone_lever=cone_lever,
            cone_on=cone_on, cos_half=cons.cones[0].cos_half if cons.cones else self.config.s_s,
            d_max=cons.d_max, f_scale=f_scale,
        )

    def act(self, observation: dict) -> np.ndarray:
        t0 = time.perf_counter()
        cfg = self.config
        problem = Problem(self.scene, observation, self.model)
        full = build_constraints(self.scene, observation, cfg.l_c, cfg.s_s)
        cons, warm, status = feasible_set(self._previous, full)
        params = self._parameters(problem, cons, observation)
        args = {"x0": warm / cons.d_max, "p": params, "lbg": self._lbg, "ubg": self._ubg}
        if self._lam_g is not None:
            args["lam_g0"] = self._lam_g
        iters, nlp_evals = 0, 0
        try:
            sol = self._solver(**args)
            stats = self._solver.stats()
            iters = int(stats.get("iter_count", 0))
            nlp_evals = int(stats.get("n_call_nlp_f", 0)) + int(stats.get("n_call_nlp_grad_f", 0))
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
        candidates = [c for c in candidates if cons.feasible(c)] or [warm]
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
