"""``dirigid_pgd``: the paper's own optimiser (§IV-C) for its problem (Eq. 1).

Numerical gradient of the objective (forward differences, one batched model evaluation), a
backtracking line search along it, and projection of each trial step back onto the feasible set,
solved with OSQP (:mod:`controllers.projection`).
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from controllers.base import Controller, ControllerInfo
from controllers.constraints import build_constraints
from controllers.models import DirectionalRigidity
from controllers.pair_observer import PairObserver
from controllers.problem import Problem
from controllers.projection import feasible_set, project
from controllers.registry import register
from controllers.reversal import ReversalDamper
from controllers.step_trust import StepTrust
from controllers.stretching_rows import STRETCHING_MODES, StretchRowParams, check_path_stretch, is_taut
from dirigid_suite.step_bound import StepBound

# The paper's cone-only controller as ``make`` overrides: every option beyond the paper off (the
# stretching rows, the reversal damping, the trust region on the step bound).
PAPER_OPTIONS = (("reversal_shrink", 1.0), ("stretching", "cone"), ("trust_shrink", 1.0))


@dataclasses.dataclass(frozen=True)
class DirigidParams:
    """Model and constraint parameters shared by the paper's controllers (paper §V defaults).

    Attributes:
        k_g, k_D, k_r: directional-rigidity gains.
        s_s: cosine of the stretching cone's half-angle.
        l_c: safe gripper-obstacle distance [m].
        stretching: ``"rows"`` (default, beyond the paper: the paper's cone on every grasped point
            at the edge of a grasp, plus the always-on path and pair rows of
            :mod:`controllers.stretching_rows`) or ``"cone"`` (the paper's cone-only controller).
        kappa, path_margin, path_cap, pair_count, pair_margin, pair_cap, anchor_distance,
            pair_follow: the stretching rows' gains and margins
            (:class:`~controllers.stretching_rows.StretchRowParams`).
        path_stretch: the stretch the path rows compare with their ``gamma_t``, ``"path"`` (the
            path's own, default) or ``"object"`` (the object's gamma; see
            :mod:`controllers.stretching_rows`).
        slack_rope_pairs: whether a rope's pairs between two grippers keep their pair rows while the
            object is slack (default False; :class:`~controllers.stretching_rows.StretchRowParams`).
        pair_observe: beyond the paper (:mod:`controllers.pair_observer`): while the object is taut,
            each pair row's right-hand side gains this fraction of how much its pair lengthened
            beyond the row's prediction on the last step (0: off). Measured at 1 (seeds 0-9): the
            pole's max gamma 1.177-1.186 -> 1.161-1.173 and mean final error 18.27 -> 18.05 (cone-only
            17.26); the robustness runs that had sat above gamma_s + 0.02 for 13-37 steps
            (``kappa=0.375``, ``path_margin=0.03``, ``pair_margin=0.01125`` on their failing seeds)
            spent no step there; zig path 0.043 -> 0.042 m, rope wrapping 13.26 -> 13.23, two
            cylinders 14.44 -> 17.07 (cone-only 16.45).
        reversal_shrink: beyond the paper (:mod:`controllers.reversal`): while the object is taut
            (gamma over ``gamma_s - path_margin``) the step shrinks by this factor each time the
            command turns back at full step, and grows back by its inverse otherwise (1: off).
            Measured at 0.5 with the path rows on the path's own stretch (seeds 0-9): the rope
            wrapping's full-step reversals 35% -> 3.2% of steps on the worst seed; counted whether
            taut or not, the zig path stalled at 0.41 m (0.068 m when counted only while taut).
        trust_shrink, trust_levels, trust_patience, trust_tolerance: the trust region on the step
            bound, beyond the paper (:mod:`controllers.step_trust`): the bound shrinks by
            ``trust_shrink`` after a step that raised the task error by more than
            ``trust_tolerance`` of itself while the object is taut (:meth:`taut`), down to
            ``trust_shrink ** trust_levels``, and grows back
            one level after ``trust_patience`` steps that did not (``trust_shrink`` 1: off, the
            paper's fixed bound).
    """

    k_g: float = 4.0
    k_D: float = 10.0
    k_r: float = 20.0
    s_s: float = 0.4
    l_c: float = 0.023
    stretching: str = "rows"
    # The stretching rows' defaults live in StretchRowParams (one copy).
    kappa: float = StretchRowParams.kappa
    path_margin: float = StretchRowParams.path_margin
    path_cap: float = StretchRowParams.path_cap
    pair_count: int = StretchRowParams.pair_count
    pair_margin: float = StretchRowParams.pair_margin
    pair_cap: float = StretchRowParams.pair_cap
    anchor_distance: float = StretchRowParams.anchor_distance
    pair_follow: float = StretchRowParams.pair_follow
    path_stretch: str = StretchRowParams.path_stretch
    slack_rope_pairs: bool = StretchRowParams.slack_rope_pairs
    pair_observe: float = 1.0
    reversal_shrink: float = 0.5
    trust_shrink: float = 0.5
    trust_levels: int = 6
    trust_patience: int = 3
    trust_tolerance: float = 1e-3

    def __post_init__(self) -> None:
        if not 0.0 <= self.s_s < 1.0:
            raise ValueError(f"s_s is the cosine of the cone's half-angle: 0 <= s_s < 1, got {self.s_s}")
        for name in ("k_g", "k_D", "k_r", "l_c", "kappa", "path_margin", "path_cap", "pair_margin", "pair_cap",
                     "anchor_distance", "pair_follow", "pair_observe", "trust_tolerance"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
        if self.stretching not in STRETCHING_MODES:
            raise ValueError(f"stretching must be one of {STRETCHING_MODES}, got {self.stretching!r}")
        check_path_stretch(self.path_stretch)
        if not 0.0 < self.reversal_shrink <= 1.0:
            raise ValueError(f"reversal_shrink must be in (0, 1], got {self.reversal_shrink!r}")
        if self.pair_count < 0:
            raise ValueError(f"pair_count must be >= 0, got {self.pair_count}")
        if not 0.0 < self.trust_shrink <= 1.0:
            raise ValueError(f"trust_shrink must be in (0, 1], got {self.trust_shrink!r}")
        for name in ("trust_levels", "trust_patience"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be an integer >= 1, got {getattr(self, name)!r}")

    def formulate(self, scene, observation: dict, model: DirectionalRigidity, step: StepBound | None = None,
                  pair_offsets: dict | None = None):
        """``(problem, constraints)`` at ``observation``: the objective of Eq. 1 and the full feasible
        set (at ``step``, default the scene's step bound), sharing one obstacle query."""
        problem = Problem(scene, observation, model)
        full = build_constraints(scene, observation, self.l_c, self.s_s, step=step,
                                 stretching=self.stretch_params(), distances=problem.distances,
                                 pair_offsets=pair_offsets)
        return problem, full

    def taut(self, scene, observation: dict) -> bool:
        """Whether the object is taut, gamma over ``gamma_s - path_margin`` (the path rows'
        ``gamma_t``): the reversal damping and the trust region act only then."""
        return is_taut(float(observation["stretch_ratio"]), scene.gamma_s, self.path_margin)

    def trust(self) -> StepTrust:
        """A fresh trust region on the step bound (per episode)."""
        return StepTrust(self.trust_shrink, self.trust_levels, self.trust_patience, self.trust_tolerance)

    def stretch_params(self) -> StretchRowParams | None:
        """The stretching rows' parameters, or None for the paper's cone-only controller."""
        if self.stretching == "cone":
            return None
        return StretchRowParams(self.kappa, self.path_margin, self.path_cap, self.pair_count, self.pair_margin,
                                self.pair_cap, self.anchor_distance, self.pair_follow, self.k_D, self.k_r,
                                self.path_stretch, self.slack_rope_pairs)


def gradient_descent(problem: Problem, constraints, start: np.ndarray, iterations: int, fd_step: float,
                     shrink: float, armijo: float, max_backtracks: int, tol: float):
    """Projected gradient descent from the feasible ``start``; returns (dq, objective, iterations)."""
    x = start
    fx = problem.objective(x)
    scale = constraints.d_max
    it = 0
    while it < iterations:
        it += 1
        h = fd_step * scale
        probes = x[None] + h * np.eye(len(x))
        grad = (problem.objective_batch(probes) - fx) / h
        gnorm = np.linalg.norm(grad)
        if gnorm < 1e-15:
            break
        t = scale / gnorm  # first trial: a whole step bound along the gradient
        improved = False
        for _ in range(max_backtracks):
            trial, ok = project(x - t * grad, constraints)
            if ok:
                ft = problem.objective(trial)
                if ft < fx and ft <= fx - armijo * grad @ (x - trial):
                    improved = True
                    break
            t *= shrink
        if not improved:
            break
        gain = fx - ft
        x, fx = trial, ft
        if gain <= tol * max(fx, 1e-30):
            break
    return x, fx, it


@register("dirigid_pgd")
class DirigidPGDController(Controller):
    """Projected numerical-gradient descent on the directional-rigidity objective."""

    @dataclasses.dataclass(frozen=True)
    class Config(DirigidParams):
        """Attributes (beyond :class:`DirigidParams`):
            iterations: outer iterations (one gradient each).
            fd_step: forward-difference step, as a fraction of the step bound.
            shrink, armijo, max_backtracks: backtracking line search.
            tol: stop when an iteration lowers the objective by less than this fraction.
        """

        iterations: int = 20
        fd_step: float = 1e-4
        shrink: float = 0.5
        armijo: float = 1e-4
        max_backtracks: int = 12
        tol: float = 1e-6

        def __post_init__(self) -> None:
            super().__post_init__()
            for name in ("iterations", "max_backtracks"):
                if getattr(self, name) < 1:
                    raise ValueError(f"{name} must be an integer >= 1, got {getattr(self, name)!r}")
            for name, low, high in (("fd_step", 0.0, 1.0), ("shrink", 0.0, 1.0), ("armijo", 0.0, 1.0)):
                value = getattr(self, name)
                if not (np.isfinite(value) and low < value < high):
                    raise ValueError(f"{name} must be in ({low:g}, {high:g}), got {value!r}")
            if not (np.isfinite(self.tol) and self.tol >= 0):
                raise ValueError(f"tol must be a finite number >= 0, got {self.tol!r}")

    def reset(self, scene) -> None:
        super().reset(scene)
        cfg = self.config
        self.model = DirectionalRigidity(k_g=cfg.k_g, k_D=cfg.k_D, k_r=cfg.k_r)
        self._previous = np.zeros(scene.action_size)
        self._failures = 0
        self._damper = ReversalDamper(cfg.reversal_shrink)
        self._observer = PairObserver(cfg.pair_observe, scene.num_points)
        self._trust = cfg.trust()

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
        cons, warm, status = feasible_set(self._previous, full)
        # Start from the better of the previous command (warm start) and no motion, made feasible.
        starts = [warm] if cons.feasible(warm) else []
        zero, ok = project(np.zeros_like(warm), cons)
        if ok:
            starts.append(zero)
        if not starts:  # nothing feasible at all: send no motion and say so
            starts = [np.zeros_like(warm)]
            status = "no feasible command found; sent no motion"
        values = problem.objective_batch(np.array(starts))
        start = starts[int(np.argmin(values))]
        dq, fx, iters = gradient_descent(problem, cons, start, cfg.iterations, cfg.fd_step, cfg.shrink,
                                         cfg.armijo, cfg.max_backtracks, cfg.tol)
        if not cons.feasible(dq):  # only when nothing is feasible: never send an infeasible command
            self._failures += 1
            status = "no feasible command found; sent no motion"
            dq = np.zeros_like(dq)
            fx = problem.objective(dq)
        dq = self._damper(dq, cons, taut)
        if self._damper.scale < 1.0:
            fx = problem.objective(dq)
        self._previous = dq
        self._observer.record(full.stretch, observation, dq)
        self.last_info = ControllerInfo(
            solve_time_s=time.perf_counter() - t0, objective=fx, model_evals=problem.evals, iterations=iters,
            status=status, active_constraints=cons.active(dq), failures=self._failures,
        )
        self._debug = (problem, cons, dq)
        return dq
