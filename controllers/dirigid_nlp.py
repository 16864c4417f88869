"""``dirigid``: the paper's problem (Eq. 1) on the directional-rigidity model, exact derivatives.

Both solve paths see the same smoothed model (:func:`controllers.dirigid_residual.point_prediction`):
obstacle projection (Eq. 9) through each point's nearest obstacle surface taken as a plane
(distance ``l_i``, normal ``n_i``; projecting onto a plane is ``dp + max(0, -dp.n - l) n``, exact for
the table and first order for curved obstacles over one step), ``|dx|`` and ``max(0, .)`` smoothed at
1e-3 of the step bound.

- ``solver="gauss_newton"`` (default): Gauss-Newton on the weighted points' residuals
  (:mod:`controllers.gauss_newton`), each subproblem a convex QP over the *exact* feasible set (step
  bound, collision, link and stretching rows, second-order cones) solved by a compiled dense
  interior-point method (:mod:`controllers.dense_conic`; Clarabel, set up once per constraint
  structure and updated in place, where it does not converge, or with ``qp_backend="clarabel"``:
  :class:`controllers.conic.ConicQP`).
  Iterates stay feasible (convex combinations of feasible points); an infeasible warm start is
  replaced by the first subproblem's answer; an empty set is relaxed in
  :func:`controllers.projection.feasible_set`'s order.
- ``solver="ipopt"`` / ``"sqpmethod"`` (the reference): the model, the objective and the
  constraints as one CasADi NLP, built once per size and re-solved each step with new parameters
  and a warm start. Each stretching cone enters as the pyramid inscribed in it (``cone_sides``
  faces): every command it admits satisfies the exact cone, and IPOPT converges in a few
  iterations, where a smoothed second-order cone made SQP zigzag along the cone's intersection with
  the step-bound ball until its iteration limit.

Either way the candidates (the answer, the previous command, no motion) that satisfy the exact
constraints are scored with the NumPy model (:class:`controllers.problem.Problem`) and the best is
sent; if the solver fails, the best feasible candidate is sent and the failure counted.
"""

from __future__ import annotations

import dataclasses
import functools
import time

import casadi as ca
import numpy as np

from controllers.base import Controller, ControllerInfo
from controllers.conic import BACKENDS, ConicQP, ConicQPCache
from controllers.dirigid_pgd import DirigidParams
from controllers.dirigid_residual import ResidualMap, point_parameters, point_prediction, point_residual, point_rows
from controllers.gauss_newton import gauss_newton
from controllers.models import DirectionalRigidity
from controllers.pair_observer import PairObserver
from controllers.problem import Problem
from controllers.projection import feasible_set, project
from controllers.registry import register
from controllers.reversal import ReversalDamper

SOLVERS = ("gauss_newton", "ipopt", "sqpmethod")


# Per-point parameters: the rows of the (m, P) parameter matrix of the mapped per-point objective
# (controllers.dirigid_residual.point_rows).
_point_rows = point_rows


# Scene-level parameters: the linear rows A (R, 6G) row-major (collision, links, cone pyramids)
# and their bounds b (R); the step bound, the objective scale, the step norm's rotation weight and
# the rotation bound over d_max.
def _global_size(num_g: int, num_rows: int) -> int:
    return num_rows * (6 * num_g + 1) + 4


def _point_objective(num_g: int) -> ca.Function:
    """``w |delta - dp|^2`` of one point as a function of the scaled command and its parameters."""
    x = ca.SX.sym("x", 6 * num_g)
    d_max = ca.SX.sym("d_max")
    q = ca.SX.sym("q", _point_rows(num_g))
    o = 9 * num_g
    delta, weight = q[o + 4 : o + 7], q[o + 7]
    err = delta - point_prediction(x, d_max, q, num_g)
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
    """The paper's controller: Eq. 1 on the directional-rigidity model, by Gauss-Newton with exact
    conic subproblems (default) or as a CasADi NLP."""

    @dataclasses.dataclass(frozen=True)
    class Config(DirigidParams):
        """Attributes (beyond :class:`DirigidParams`):
            solver: ``"gauss_newton"`` (Gauss-Newton on the smoothed model, each subproblem a conic QP
                over the exact feasible set, ``qp_backend``), or a CasADi NLP plugin, ``"ipopt"``
                (interior point on the pyramid-approximated set: the reference) or ``"sqpmethod"``
                (SQP with CasADi's active-set QP solver, which stalls at the cone's apex more often).
            max_iter: NLP solver iterations per call; tol: its tolerance on stationarity (the
                objective is scaled to 1 at no motion; primal feasibility is held to 1e-8 and then
                checked exactly).
            gn_max_iter: Gauss-Newton subproblems per call; gn_rtol: stop when the model predicts a
                decrease below this fraction of the (scaled) objective; qp_tol: the conic solver's gap and
                feasibility tolerance on each subproblem (scaled to 1 at no motion); jit: evaluate the
                residual compiled to C (:func:`controllers.dirigid_residual.point_residual`).
            qp_backend: Gauss-Newton only: the subproblems' solver, ``"dense"``
                (:mod:`controllers.dense_conic`, a compiled interior-point method for these tiny
                problems, with Clarabel where it does not converge: measured 1.5-3x faster a solve
                with the same objectives to 1e-8) or ``"clarabel"`` (the reference).
            compiled_loop: Gauss-Newton with the dense backend: the whole loop as one compiled
                function (:mod:`controllers.gn_kernels`, the residual's Jacobian derived by hand and
                tested against the CasADi function to 1e-12); False: the Python loop on the CasADi
                residual (the reference; also where a dense subproblem does not converge).
            zero_start: Gauss-Newton only: a second run from no motion after the run from the
                previous command, ``"auto"`` (only when that run failed: measured, it pays too rarely
                otherwise, see :meth:`DirigidController._wants_zero_start`), ``"always"`` or ``"never"``.
            plane_range: points nearer than ``plane_range * d_max`` to an obstacle get its plane.
            cone_sides: NLP only: faces of the pyramid inscribed in each stretching cone (16: its
                half-angle's tangent is cut by at most 2%).
        """

        solver: str = "gauss_newton"
        max_iter: int = 30
        tol: float = 1e-4
        gn_max_iter: int = 20
        gn_rtol: float = 1e-7
        qp_tol: float = 1e-8
        jit: bool = True
        qp_backend: str = "dense"
        compiled_loop: bool = True
        zero_start: str = "auto"
        plane_range: float = 3.0
        cone_sides: int = 16

        def __post_init__(self) -> None:
            super().__post_init__()
            if self.solver not in SOLVERS:
                raise ValueError(f"solver must be one of {', '.join(map(repr, SOLVERS))}, got {self.solver!r}")
            if self.qp_backend not in BACKENDS:
                raise ValueError(f"qp_backend must be one of {', '.join(map(repr, BACKENDS))}, "
                                 f"got {self.qp_backend!r}")
            if self.zero_start not in ("auto", "always", "never"):
                raise ValueError(f"zero_start must be 'auto', 'always' or 'never', got {self.zero_start!r}")
            for name in ("max_iter", "gn_max_iter"):
                if getattr(self, name) < 1:
                    raise ValueError(f"{name} must be an integer >= 1, got {getattr(self, name)!r}")
            for name in ("tol", "gn_rtol", "qp_tol", "plane_range"):
                value = getattr(self, name)
                if not (np.isfinite(value) and value > 0):
                    raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
            if self.cone_sides < 3:
                raise ValueError(f"cone_sides must be an integer >= 3 (a pyramid has at least 3 faces), "
                                 f"got {self.cone_sides!r}")

    def reset(self, scene) -> None:
        super().reset(scene)
        cfg = self.config
        self.model = DirectionalRigidity(k_g=cfg.k_g, k_D=cfg.k_D, k_r=cfg.k_r)
        g = scene.num_grippers
        if cfg.solver == "gauss_newton":
            point_residual(g, cfg.jit)  # build (and compile) now, once per gripper count, not in a call
        else:
            self._build = functools.partial(_build_solver, num_g=g, solver=cfg.solver,
                                            max_iter=cfg.max_iter, tol=cfg.tol)
        # Conic problems per constraint structure, re-used across states and episodes (only the
        # data changes): set up once per structure instead of once per call.
        if getattr(self, "_qps", None) is None:
            self._qps = ConicQPCache(tol=cfg.qp_tol, max_size=16, backend=cfg.qp_backend)
        self._residuals = {}  # point count -> ResidualMap (per scene: its gripper count)
        self._previous = np.zeros(scene.action_size)
        self._lam_g = None
        self._failures = 0
        self._damper = ReversalDamper(cfg.reversal_shrink)
        self._observer = PairObserver(cfg.pair_observe, self.scene.num_points)
        self._trust = cfg.trust()

    # -- the NLP path (IPOPT / SQP) -----------------------------------------------------------------

    def _parameters(self, problem: Problem, cons, observation: dict) -> tuple[int, int, np.ndarray]:
        """The NLP's parameter vector at this state: per-point matrix (column-major) then scene data."""
        # Only points with a positive weight enter the objective: the NLP gets those, in slots
        # padded with zero-weight rows (a few solver sizes, each built once).
        active = problem.active
        q, _ = point_parameters(problem, observation, self.scene, cons.d_max, self.config.plane_range, active)
        num_p = len(problem.weight)
        slots = min(num_p, max(8, 1 << int(np.ceil(np.log2(max(len(active), 1))))))
        q_slots = np.zeros((slots, q.shape[1]))
        q_slots[: len(active)] = q
        f_scale = _objective_scale(problem)
        rows_a, rows_b = cons.polyhedral(self.config.cone_sides)
        step = cons.step
        scene_part = np.concatenate([rows_a.ravel(), rows_b, [step.d_max, f_scale, step.rotation_weight,
                                                               step.max_rotation / step.d_max]])
        # q is (slots, m) here; the NLP's (m, slots) matrix is vectorised column-major: row by row.
        return slots, len(rows_b), np.concatenate([q_slots.ravel(), scene_part])

    def _solve_nlp(self, problem: Problem, full, observation: dict):
        """The NLP from the previous command made feasible: (cons, feasible candidates (answer, warm
        start), iterations, evals, status)."""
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
            x, status = None, f"solver error: {exc}"
            self._failures += 1
        if x is not None and not np.all(np.isfinite(x)):
            x = None
        if x is not None and not cons.feasible(x):  # repaired onto the exact set
            x = project(x, cons)[0]
        candidates = [c for c in (x, warm) if c is not None and cons.feasible(c)]
        return cons, candidates, iters, nlp_evals, status

    # -- the Gauss-Newton path ----------------------------------------------------------------------

    def _solve_gauss_newton(self, problem: Problem, full, observation: dict):
        """Gauss-Newton from the previous command (and, when it pays, from no motion): (cons, feasible
        candidates (answer, previous command), iterations, evals, status)."""
        cfg = self.config
        d = full.d_max
        active = problem.active
        q, _ = point_parameters(problem, observation, self.scene, d, cfg.plane_range, active)
        q[:, -1] /= _objective_scale(problem)  # f = 1 at no motion: the conic solver sees numbers of order one
        previous = self._previous
        iters = evals = 0
        # feasible_set's relaxations, in its order: the first set that holds the previous command or
        # whose first subproblem is not empty (only an infeasible start can meet an empty set). The
        # first subproblem's answer replaces an infeasible start: no separate projection.
        for level, cons in full.relaxations():
            qp, status = self._qps.get(cons), level
            prev_ok = cons.feasible(previous)
            run = self._gauss_newton(qp, q, d, previous / d, prev_ok)
            iters, evals = iters + run.iterations, evals + run.evals
            if run.status != "infeasible":
                break
        if run.status != "ok" and not prev_ok:
            # The conic solver failed before reaching the set: start again from feasible_set's projection.
            cons, warm, status = feasible_set(previous, cons)
            qp, prev_ok = self._qps.get(cons), False
            run = self._gauss_newton(qp, q, d, warm / d, cons.feasible(warm))
            iters, evals = iters + run.iterations, evals + run.evals
        if run.status != "ok":
            status = f"gauss_newton: {run.status}"
            self._failures += 1
        best = run
        if self._wants_zero_start(run, previous):
            zero = np.zeros_like(previous)
            again = self._gauss_newton(qp, q, d, zero, cons.admits_no_motion())
            iters, evals = iters + again.iterations, evals + again.evals
            if again.status == "ok" and (best.status != "ok" or again.f < best.f):
                best = again
        candidates = [previous] if prev_ok else []
        if best.status == "ok" and np.all(np.isfinite(best.x)):
            x = best.x * d
            if not cons.feasible(x):  # the solver's tolerance beyond the tightening: repair exactly
                x, ok = project(x, cons)
                if not ok:
                    return cons, candidates, iters, evals, status
            candidates.insert(0, x)
        return cons, candidates, iters, evals, status

    def _gauss_newton(self, qp: ConicQP, q: np.ndarray, d: float, x0: np.ndarray, feasible: bool):
        """One Gauss-Newton run on the points' parameters ``q`` at step bound ``d`` [m]: the compiled
        loop with the dense backend (``compiled_loop``), else, or where a dense subproblem does not
        converge, the Python loop on the CasADi residual."""
        cfg = self.config
        run = None
        if cfg.compiled_loop and qp.backend == "dense":
            run = qp.gauss_newton(q, d, x0, feasible, cfg.gn_max_iter, cfg.gn_rtol)
        if run is None:
            residual = self._residuals.get(len(q))
            if residual is None:
                residual = self._residuals[len(q)] = ResidualMap(self.scene.num_grippers, q, d, cfg.jit)
            else:
                residual.set_params(q, d)
            run = gauss_newton(residual, qp.solve, x0, feasible, max_iter=cfg.gn_max_iter, rtol=cfg.gn_rtol,
                               lower_bound=qp.lower_bound, refit_bound=qp.refit_lower_bound)
        return run

    def _wants_zero_start(self, run, previous: np.ndarray) -> bool:
        """Whether to run Gauss-Newton again from no motion after the run from ``previous``.

        Measured with ``"always"`` against ``"never"``: on 80 warm-started benchmark states the second
        start never improved the NumPy objective by 1e-4 (at most 5e-5), and on 232 random states
        (half with a random, often infeasible, warm start) once by 1.3e-4, while adding 50 to 100%
        subproblems. So ``"auto"`` runs it only when the first run failed.
        """
        policy = self.config.zero_start
        if policy == "never" or not previous.any():
            return False
        return policy == "always" or run.status != "ok"

    # -- the call -----------------------------------------------------------------------------------

    def act(self, observation: dict) -> np.ndarray:
        t0 = time.perf_counter()
        cfg = self.config
        taut = cfg.taut(self.scene, observation)
        self._trust.update(observation, count_rise=taut)
        # Corrected only while taut, as the damping and the trust region act (a slack rope's pairs
        # slide beyond their predictions without stretching).
        offsets = self._observer.offsets(observation) if taut else None
        problem, full = cfg.formulate(self.scene, observation, self.model, self._trust.bound(self.scene.step_bound),
                                      offsets)
        solve = self._solve_gauss_newton if cfg.solver == "gauss_newton" else self._solve_nlp
        cons, candidates, iters, solver_evals, status = solve(problem, full, observation)
        # Candidates: the solver's answer, the warm start and no motion; send the feasible one with
        # the best NumPy objective (the solvers see the smoothed model with plane projection).
        if cons.admits_no_motion():
            candidates.append(np.zeros(self.scene.action_size))
        if not candidates:  # only when nothing is feasible: send no motion and say so
            candidates = [np.zeros(self.scene.action_size)]
            status = "no feasible command found; sent no motion"
            self._failures += 1
        # The damping of the first candidate (the solver's answer, mostly the best) is scored with
        # the candidates: one model evaluation instead of a second call (45-60 us on a taut rope).
        damped, scale = self._damper.propose(candidates[0], cons, taut)
        extra = [] if damped is candidates[0] else [damped]
        values = problem.objective_batch(np.array(candidates + extra))
        best = int(np.argmin(values[: len(candidates)]))
        if best == 0:
            dq, objective = damped, float(values[-1] if extra else values[0])
        else:
            dq, scale = self._damper.propose(candidates[best], cons, taut)
            objective = float(values[best]) if dq is candidates[best] else problem.objective(dq)
        self._damper.commit(dq, scale)
        self._previous = dq
        self._observer.record(full.stretch, observation, dq)
        self.last_info = ControllerInfo(
            solve_time_s=time.perf_counter() - t0, objective=objective,
            model_evals=problem.evals + solver_evals,
            iterations=iters, status=status, active_constraints=cons.active(dq), failures=self._failures,
        )
        self._debug = (problem, cons, dq)
        return dq


def _objective_scale(problem: Problem) -> float:
    """``sum_i w_i |delta_i|^2``, the objective at no motion without obstacles (floored at 1e-12)."""
    return max(float(np.dot(problem.weight, np.einsum("pk,pk->p", problem.delta, problem.delta))), 1e-12)
