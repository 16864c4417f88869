"""The exact feasible set of §5 as a conic program, and convex QPs over it solved exactly.

Every constraint of a :class:`~controllers.constraints.ConstraintSet` is a cone in the command
``dq`` ((6G,)):

- the step bound per gripper: ``|[dx, w dth]| <= d_max`` (SOC of size 7) and ``|dth| <= max_rotation``
  (SOC of size 4);
- each stretching cone ``u . v >= c |v|`` with ``v = M dq_g`` the grasped point's motion: ``[u . v,
  c v]`` in SOC(4) (a half-space when ``c = 0``);
- the collision, link and stretching rows ``a . dq >= b``: the non-negative cone.

:func:`solve_qp` minimises ``1/2 dq' H dq + g' dq`` over that set exactly (no pyramids, no tangent
cuts). The problem is posed in ``x = dq / d_max``, and every constraint is tightened by ``tighten``
(in ``dq`` units) so that the answer passes the exact check :meth:`ConstraintSet.violation` despite
the solver's own tolerance. :class:`ConicQP` poses a sequence of QPs over sets of one structure
(Gauss-Newton's subproblems, then the next states'), solved by the compiled dense interior-point
method of :mod:`controllers.dense_conic` (``backend="dense"``) or by one Clarabel problem updated in
place (``"clarabel"``, also the dense method's fallback), and bounds a QP's minimum from the last
dual without solving it (:meth:`ConicQP.lower_bound`); :class:`ConicQPCache` keeps one per
structure. :func:`solve_qp` (the projections) is Clarabel's.

Measured on 1,095 Gauss-Newton subproblems of the four Table I tasks (``dirigid`` and its cone-only
variant, 100 replayed states each): the dense method 0.06-0.13 ms a solve (10-12 iterations of 5-9
us), Clarabel 0.11-0.30 ms (8-10 iterations; its per-call and per-iteration overheads dominate a
dozen variables); the objectives agree to 1e-8 of the scaled objective, the same 30 sets were found
empty, and no solve fell back.
"""

from __future__ import annotations

import functools

import clarabel
import numpy as np
from scipy import sparse

from controllers import constraint_kernels, dense_conic, dual_bounds, gn_kernels
from controllers.constraints import ConstraintSet
from controllers.gauss_newton import GaussNewtonResult
from dirigid_suite.step_bound import StepBound

BACKENDS = ("clarabel", "dense")
DENSE_MAX_ITER = 50  # the dense solver's iterations before Clarabel takes over (it needs 8-25)
_INFEASIBLE = (clarabel.SolverStatus.PrimalInfeasible, clarabel.SolverStatus.AlmostPrimalInfeasible)
_SOLVED = (clarabel.SolverStatus.Solved, clarabel.SolverStatus.AlmostSolved)


def _settings(tol: float = 1e-10) -> clarabel.DefaultSettings:
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    settings.max_threads = 1  # a dozen variables: threads only cost
    settings.tol_gap_abs = settings.tol_gap_rel = tol
    settings.tol_feas = tol
    # Iterative refinement stays on (the default): measured on 126 subproblems of the cloth pole
    # task, without it a solve took 27% less time, but answers broke their rows by up to 2e-8 m
    # (past the 1e-9 m tightening, so repaired by projection) and some ended InsufficientProgress.
    # Also measured and not kept, on 142 subproblems of dirigid's replayed pole states (0.33 ms and
    # 10.4 iterations each at these settings): equilibration off 1.20x the time (12.2 iterations,
    # answers moved by up to 3e-2), the faer solver 1.07x, qdldl 0.99x (the same answers), at most 3
    # refinement steps 0.97x, max_step_fraction 0.995 1.01x. A solve's cost is its size: with the
    # stretching rows a subproblem has 48 rows and takes 10.6 iterations, against 30 and 8.4 for the
    # paper's cones alone, twice the time per solve.
    settings.presolve_enable = False  # required for data updates (ConicQP); nothing to presolve here
    settings.input_sparse_dropzeros = False  # keep P's explicit zeros: its pattern must not change
    return settings


def conic_rows(cons: ConstraintSet, tighten: float = 1e-9) -> tuple[np.ndarray, np.ndarray, list]:
    """``(A, b, cones)`` with ``b - A x`` in ``cones`` exactly when ``dq = d_max x`` is in the set
    (each constraint tightened by ``tighten`` [m]).

    Order of the blocks: linear rows (one non-negative cone), then per gripper the step SOC(7) and
    the rotation SOC(4), then one SOC(4) per stretching cone. Rows are in metres (``d_max x``): with
    rows of order one instead, Clarabel took 4% more iterations on the Gauss-Newton subproblems.
    ``cones`` are Clarabel's (:func:`clarabel_cones` of :func:`conic_matrix`'s structure).
    """
    a, b, num_lin, sizes = conic_matrix(cons, tighten)
    return a, b, clarabel_cones(num_lin, sizes)


def conic_matrix(cons: ConstraintSet, tighten: float = 1e-9) -> tuple[np.ndarray, np.ndarray, int, np.ndarray]:
    """``(A, b, num_lin, sizes)`` of :func:`conic_rows`: the rows, the number of linear rows and the
    second-order cones' sizes (int64) in row order, written by one compiled loop
    (:func:`controllers.constraint_kernels.conic_matrix`)."""
    d = cons.d_max
    num_g = cons.num_grippers
    normal, rhs, rows, rows_rhs, cone_gripper, cone_map, cone_axis, cone_cos = cons.packed()
    socs = int(np.count_nonzero(cone_cos > 0.0))
    num_lin = num_g + len(rows_rhs) + len(cone_cos) - socs
    step_a, step_b, _ = _step_rows(num_g, cons.step, tighten)
    a = np.zeros((num_lin + len(step_b) + 4 * socs, 6 * num_g))
    b = np.zeros(len(a))
    constraint_kernels.conic_matrix(normal, rhs, rows, rows_rhs, cone_gripper, cone_map, cone_axis, cone_cos,
                                    step_a, step_b, tighten, d, a, b)
    return a, b, num_lin, _soc_sizes(num_g, socs)


@functools.lru_cache(maxsize=64)
def _soc_sizes(num_g: int, socs: int) -> np.ndarray:
    """The second-order cones' sizes in :func:`conic_rows`' order: (7, 4) per gripper, 4 per stretching cone."""
    out = np.array([7, 4] * num_g + [4] * socs, np.int64)
    out.flags.writeable = False
    return out


def clarabel_cones(num_lin: int, sizes) -> list:
    """Clarabel's cones for ``num_lin`` linear rows then second-order cones of ``sizes``."""
    cones = [clarabel.NonnegativeConeT(num_lin)] if num_lin else []
    return cones + [clarabel.SecondOrderConeT(int(k)) for k in sizes]


@functools.lru_cache(maxsize=16)
def _step_rows(num_g: int, step: StepBound, tighten: float) -> tuple[np.ndarray, np.ndarray, list]:
    """The step-bound blocks of :func:`conic_rows` (they depend on the bound only): per gripper
    ``[1 - t/d ; scale * x_g]`` in SOC(7) and ``[max_rotation/d - t/d ; x_rot]`` in SOC(4)."""
    d = step.d_max
    n = 6 * num_g
    a = np.zeros((11 * num_g, n))
    b = np.zeros(11 * num_g)
    for g in range(num_g):
        o = 11 * g
        a[o + 1 : o + 7, 6 * g : 6 * g + 6] = -np.diag(step.scale)
        b[o] = 1.0 - tighten / d
        a[o + 8 : o + 11, 6 * g + 3 : 6 * g + 6] = -np.eye(3)
        b[o + 7] = (step.max_rotation - tighten) / d
    a.flags.writeable = b.flags.writeable = False  # shared by every call
    return a, b, [clarabel.SecondOrderConeT(7), clarabel.SecondOrderConeT(4)] * num_g


def _structure(cons: ConstraintSet, num_rows: int) -> tuple:
    """What fixes the pattern of :func:`conic_rows`'s ``A`` (``num_rows`` rows): the command size, the
    number of linear rows, the gripper of each stretching SOC (its rows touch that gripper's columns
    only), and the step bound (its rows are fixed)."""
    socs = tuple(k.gripper for k in cons.cones if k.cos_half > 0.0)
    num_lin = num_rows - 11 * cons.num_grippers - 4 * len(socs)
    return 6 * cons.num_grippers, num_lin, socs, cons.step


def _pattern(structure: tuple) -> np.ndarray:
    """(m, n) bool, the fixed pattern of ``A`` for a structure: the linear rows dense (any row may touch
    any gripper), the step and rotation SOCs and the stretching SOCs their gripper's block."""
    n, num_lin, socs, _ = structure
    num_g = n // 6
    rows = [np.ones((num_lin, n), bool)]
    for g in range(num_g):
        block = np.zeros((11, n), bool)
        block[1:7, 6 * g : 6 * g + 6] = np.eye(6, dtype=bool)
        block[8:, 6 * g + 3 : 6 * g + 6] = np.eye(3, dtype=bool)
        rows.append(block)
    for g in socs:
        block = np.zeros((4, n), bool)
        block[:, 6 * g : 6 * g + 6] = True
        rows.append(block)
    return np.vstack(rows)


_CSC_TEMPLATES: dict = {}


def _csc_template(rows: np.ndarray, indptr: np.ndarray, shape: tuple, key: tuple) -> sparse.csc_matrix:
    """A CSC matrix of the pattern ``rows``, ``indptr`` (``shape``), built once per ``key`` (a size or
    a constraint structure); the caller sets its ``data`` (nnz,) before use and clears it after."""
    out = _CSC_TEMPLATES.get(key)
    if out is None:
        if len(_CSC_TEMPLATES) >= 64:  # bounded: structures are few per scene, but scenes change
            _CSC_TEMPLATES.clear()
        out = _CSC_TEMPLATES[key] = sparse.csc_matrix((np.zeros(len(rows)), rows, indptr), shape=shape)
    return out


# Proofs of emptiness kept per constraint structure, tried before the interior-point method spends
# 5-10 iterations finding a new one (see ConicQP.still_empty).
FARKAS_KEPT = 4


class ConicQP:
    """``min 1/2 x' P x + q' x`` over the exact set of a :class:`ConstraintSet`, in ``x = dq / d_max``,
    by the dense interior-point method (``backend="dense"``, the rows as a dense ``A``) or on one
    Clarabel problem re-solved for new data (``"clarabel"``, and the dense method's fallback).

    For Clarabel, ``P`` has a fixed pattern, its whole upper triangle, and ``A`` the pattern of its constraint
    structure (:func:`_pattern`, explicit zeros kept), so that after the first :meth:`solve` new values
    of ``P``, ``q`` (each Gauss-Newton iteration) and of ``A``, ``b`` (a new state with the same
    structure, :class:`ConicQPCache`) only go to ``DefaultSolver.update`` (presolve off, zeros not
    dropped) instead of a new setup (measured at 12 variables: setup 40 us plus 37 us of
    dense-to-sparse conversion, against 6 us for an update and about 100 us for a solve).
    """

    def __init__(self, cons: ConstraintSet, tighten: float = 1e-9, tol: float = 1e-10, rows: tuple | None = None,
                 backend: str = "clarabel"):
        """cons: the set; tighten: as :func:`conic_rows`; tol: the solver's gap and feasibility
        tolerances; rows: ``conic_matrix(cons, tighten)`` if already computed; backend: ``"clarabel"``,
        or ``"dense"`` (:mod:`controllers.dense_conic`, with Clarabel where it does not converge)."""
        if backend not in BACKENDS:
            raise ValueError(f"backend must be one of {', '.join(map(repr, BACKENDS))}, got {backend!r}")
        self.tighten, self.tol, self.backend = tighten, tol, backend
        a, b, num_lin, sizes = conic_matrix(cons, tighten) if rows is None else rows
        self.structure = _structure(cons, len(b))
        self.size = self.structure[0]
        self._sizes = sizes  # conic_rows' SOCs in order
        self._cones = None  # Clarabel's, built on its first use
        self._a_shape = a.shape
        self._a_flat = None  # Clarabel's sparsity patterns, built on its first use (_clarabel_pattern)
        self._layout()
        self._set_values(a, b)
        self._solver = None
        self.solves, self.iterations = 0, 0  # solves and interior-point iterations, for reports
        self.fallbacks = 0  # dense solves handed to Clarabel
        self._z = None  # the last solve's dual, for lower_bound
        # The dual that last proved this structure's set empty (dense backend), tried on new data
        # first: measured, a relaxation's full set stays empty for runs of states, and the old proof
        # mostly still holds, where the interior-point method needs 5-10 iterations to find a new one.
        self._farkas: list[np.ndarray] = []  # most recent first, at most FARKAS_KEPT

    def _layout(self) -> None:
        """Where the blocks of :func:`conic_rows` sit, for :meth:`lower_bound`."""
        n, num_lin, socs, step = self.structure
        num_g = n // 6
        d = step.d_max
        # Step SOCs: rows num_lin + 11 g (norm) and + 7 (rotation), radii in x units after tightening.
        self._step_heads = num_lin + 11 * np.arange(num_g)
        self._rot_heads = self._step_heads + 7
        self._d = d  # the rows' scale (conic_rows: metres)
        self._radius = 1.0 - self.tighten / d
        self._rot_radius = (step.max_rotation - self.tighten) / d
        self._scale2 = step.scale**2
        self._lin = np.arange(num_lin)
        self._soc_rows = num_lin + 11 * num_g + np.arange(4 * len(socs))

    def _clarabel_pattern(self) -> None:
        """The CSC patterns of ``A`` and ``P`` and the flat positions of their entries (Clarabel only:
        the dense backend reads ``A`` as it is)."""
        if self._a_flat is not None:
            return
        n = self.size
        cols, rows = np.nonzero(_pattern(self.structure).T)  # column-major order of the pattern
        self._a_rows = rows
        self._a_indptr = np.r_[0, np.cumsum(np.bincount(cols, minlength=n))]
        self._a_flat = rows * n + cols
        # Column-major upper triangle of P: column j holds rows 0..j.
        self._p_cols = np.repeat(np.arange(n), np.arange(1, n + 1))
        self._p_rows = np.concatenate([np.arange(j + 1) for j in range(n)])
        self._p_indptr = np.r_[0, np.cumsum(np.arange(1, n + 1))]
        # Flat positions of the patterns' entries: take() on the raveled matrix gathers the same values
        # as indexing with (rows, cols), in a fraction of the time (once per subproblem).
        self._p_flat = self._p_rows * n + self._p_cols

    def _a_values_of(self, a: np.ndarray) -> np.ndarray:
        """``A``'s entries in Clarabel's pattern order."""
        self._clarabel_pattern()
        values = np.ravel(a).take(self._a_flat)
        if np.count_nonzero(values) != np.count_nonzero(a):
            raise ValueError("constraint rows outside their structure's pattern")
        return values

    def _set_values(self, a: np.ndarray, b: np.ndarray) -> None:
        self._a, self._b = np.ascontiguousarray(a, float), b
        # Clarabel's copy of A's entries, gathered only when Clarabel solves.
        self._a_values = self._a_values_of(a) if self.backend == "clarabel" else None
        self._a_lin, self._a_soc = a[: len(self._lin)], a[len(b) - len(self._soc_rows) :]
        self._new_rows = True

    def solve(self, p: np.ndarray, q: np.ndarray) -> tuple[np.ndarray | None, str]:
        """``argmin 1/2 x' P x + q' x`` over the set (scaled units).

        Args:
            p: (n, n) symmetric positive semi-definite; q: (n,).

        Returns:
            ``(x, status)`` as :func:`solve_qp` (``x`` in scaled units, None unless ``"ok"``).
        """
        q = np.asarray(q, float)
        if self.backend == "dense":
            if self.still_empty():
                return None, "infeasible"
            status, x, _, z, iterations = dense_conic.solve(
                np.ascontiguousarray(p, float), q, self._a, self._b, self.structure[1], self._sizes,
                self.size // 6, self.tol, DENSE_MAX_ITER)
            self.solves += 1
            self.iterations += iterations
            if status == dense_conic.SOLVED:
                # Views with NumPy's own float64 descriptor (Numba's arrays carry an equal one of
                # their own, which np.asarray(..., float) then wraps in a new view further down).
                self._z = np.asarray(z, float)
                return np.asarray(x, float), "ok"
            if status == dense_conic.INFEASIBLE:
                self._keep_proof(z)
                return None, "infeasible"
            self.fallbacks += 1  # not converged: Clarabel decides
            if self._a_values is None:
                self._a_values = self._a_values_of(self._a)
        values = np.ravel(np.asarray(p, float)).take(self._p_flat)
        if self._solver is None:
            # The patterns' CSC matrices are built once per structure (SciPy's constructor checks
            # them, 20 us each) and given this problem's values: Clarabel copies them at setup.
            pm = _csc_template(self._p_rows, self._p_indptr, (self.size, self.size), ("P", self.size))
            am = _csc_template(self._a_rows, self._a_indptr, self._a_shape, ("A", self.structure))
            pm.data, am.data = values, self._a_values
            if self._cones is None:
                self._cones = clarabel_cones(self.structure[1], self._sizes)
            self._solver = clarabel.DefaultSolver(pm, q, am, self._b, self._cones, _settings(self.tol))
            pm.data = am.data = None  # the shared templates keep no problem's values
        elif self._new_rows:
            self._solver.update(P=values, q=q, A=self._a_values, b=self._b)
        else:
            self._solver.update(P=values, q=q)
        self._new_rows = False
        solution = self._solver.solve()
        self.solves += 1
        self.iterations += solution.iterations
        if solution.status in _INFEASIBLE:
            return None, "infeasible"
        if solution.status not in _SOLVED:
            return None, f"clarabel: {solution.status}"
        self._z = np.asarray(solution.z, float)
        return np.asarray(solution.x, float), "ok"

    def gauss_newton(self, points: np.ndarray, d_max: float, x0: np.ndarray, feasible: bool, max_iter: int,
                     rtol: float, ridge: float = 1e-9, armijo: float = 1e-4, shrink: float = 0.5,
                     max_backtracks: int = 12) -> GaussNewtonResult | None:
        """:func:`controllers.gauss_newton.gauss_newton` over this set on ``dirigid``'s residual, as one
        compiled loop (:func:`controllers.gn_kernels.gauss_newton`; dense backend only).

        Args:
            points: (N, point_rows(G)) the points' parameters
                (:func:`controllers.dirigid_residual.point_parameters`); d_max: the step bound [m].
            x0: (n,) the scaled start; feasible: whether it is in the set; the rest as
                :func:`~controllers.gauss_newton.gauss_newton` (with this problem's
                :meth:`lower_bound` and :meth:`refit_lower_bound`).

        Returns:
            The run, or None when a subproblem did not converge in the dense method (the caller then
            runs the Python loop, whose subproblems fall back to Clarabel); nothing is changed then.
        """
        if self.backend != "dense":
            raise ValueError("the compiled Gauss-Newton loop needs backend='dense'")
        if not feasible and self.still_empty():  # no solve, no evaluation: the old proof holds
            return GaussNewtonResult(np.asarray(x0, float).copy(), np.inf, 0, 0, "infeasible")
        has_z = self._z is not None
        z = self._z if has_z else np.zeros(len(self._b))
        status, x, f, solves, evals, iterations, z, has_z, farkas = gn_kernels.gauss_newton(
            np.ascontiguousarray(points, float), float(d_max), np.asarray(x0, float), bool(feasible), self._a,
            self._b, self.structure[1], self._sizes, self.size // 6, self.tol, DENSE_MAX_ITER, z, has_z,
            self._lin, self._soc_rows, self._step_heads, self._rot_heads, self._scale2, self._d, self._radius,
            self._rot_radius, max_iter, rtol, ridge, armijo, shrink, max_backtracks)
        if status == gn_kernels.FALLBACK:
            return None
        self.solves += solves
        self.iterations += iterations
        if has_z:
            self._z = np.asarray(z, float)
        if status == gn_kernels.INFEASIBLE:
            self._keep_proof(farkas)
        return GaussNewtonResult(np.asarray(x, float), float(f), int(solves), int(evals),
                                 "infeasible" if status == gn_kernels.INFEASIBLE else "ok")

    def still_empty(self) -> bool:
        """Whether one of the duals that proved this structure's set empty on earlier data proves the
        current one empty (:func:`controllers.dense_conic.certifies_empty`, a proof that holds is a
        proof); False without one. The one that holds moves to the front."""
        for k, proof in enumerate(self._farkas):
            if dense_conic.certifies_empty(self._a, self._b, proof, self.structure[1], self._sizes, self.size // 6):
                if k:
                    self._farkas.insert(0, self._farkas.pop(k))
                return True
        return False

    def _keep_proof(self, farkas: np.ndarray) -> None:
        self._farkas.insert(0, np.asarray(farkas, float))
        del self._farkas[FARKAS_KEPT:]

    def lower_bound(self, p: np.ndarray, q: np.ndarray) -> float:
        """A lower bound on ``min 1/2 x' P x + q' x`` over the (tightened) set, without a solve.

        Lagrangian relaxation with the last solve's dual ``z`` (any ``z`` in the dual cone gives a
        bound, for any data): the linear and stretching rows keep their linear term ``z'(A x - b)``;
        each step-bound SOC ``|S x_g| <= r`` becomes the quadratic ``lam/2 (|S x_g|^2 - r^2) <= 0``
        with ``lam = z_0 d_max / r`` (equal gradients on the boundary), which keeps the relaxed
        Hessian ``P + sum lam S^2`` well conditioned where ``P`` is nearly singular. -inf before any
        solve. Computed by :func:`controllers.dual_bounds.previous_dual_bound`.
        """
        if self._z is None:
            return -np.inf
        return dual_bounds.previous_dual_bound(
            np.asarray(p, float), np.asarray(q, float), self._z, self._lin, self._soc_rows, self._step_heads,
            self._rot_heads, self._a_lin, self._a_soc, self._b, self._scale2, self._d, self._radius, self._rot_radius)

    def refit_lower_bound(self, p: np.ndarray, q: np.ndarray, x: np.ndarray) -> float:
        """:meth:`lower_bound` with the multipliers fitted at the feasible point ``x`` instead of taken
        from the last solve (whose data were the previous Gauss-Newton model's): -inf before any solve.

        The constraints tight at ``x`` (within 1e-6 of their boundary) and every step and rotation
        bound get multipliers by least squares on the stationarity ``P x + q + A' z + sum lam S^2 x_g
        = 0``, clipped into the dual cones (a stretching SOC's along its boundary normal at ``x``):
        :func:`controllers.dual_bounds.refitted_bound`. Any such multipliers give a valid bound, and
        when ``x`` solves the new subproblem too, a tight one.
        """
        if self._z is None:
            return -np.inf
        return dual_bounds.refitted_bound(
            np.asarray(p, float), np.asarray(q, float), np.asarray(x, float), self._a_lin, self._b[self._lin],
            self._a_soc, self._b[self._soc_rows], self._scale2, self._radius, self._rot_radius, 1e-6)


class ConicQPCache:
    """One :class:`ConicQP` per constraint structure, kept across states (a controller's episode):
    a state whose structure was seen re-uses that solver with new ``A``, ``b``."""

    def __init__(self, tighten: float = 1e-9, tol: float = 1e-10, max_size: int = 8, backend: str = "clarabel"):
        self.tighten, self.tol, self.max_size, self.backend = tighten, tol, max_size, backend
        self._qps: dict = {}

    def get(self, cons: ConstraintSet) -> ConicQP:
        """A :class:`ConicQP` posed over ``cons``."""
        rows = conic_matrix(cons, self.tighten)
        key = _structure(cons, len(rows[1]))
        qp = self._qps.get(key)
        if qp is None:
            if len(self._qps) >= self.max_size:
                self._qps.pop(next(iter(self._qps)))
            qp = self._qps[key] = ConicQP(cons, self.tighten, self.tol, rows, self.backend)
        else:
            qp._set_values(rows[0], rows[1])
        return qp


def solve_qp(hessian: np.ndarray, gradient: np.ndarray, cons: ConstraintSet,
             tighten: float = 1e-9, backend: str = "clarabel") -> tuple[np.ndarray | None, str]:
    """``argmin 1/2 dq' H dq + g' dq`` over the exact set ``cons``.

    Args:
        hessian: (6G, 6G) symmetric positive semi-definite ``H``; gradient: (6G,) ``g``.
        cons: the constraint set.
        tighten: margin [m] by which every constraint is tightened.
        backend: as :class:`ConicQP` (``"clarabel"``, or ``"dense"`` with Clarabel where the dense
            method does not converge); both at a tolerance of 1e-10.

    Returns:
        ``(dq, status)``: ``status`` is ``"ok"``, ``"infeasible"`` (the set is empty; ``dq`` None)
        or the solver's status when it failed (``dq`` None).
    """
    d = cons.d_max
    qp = ConicQP(cons, tighten, backend=backend)
    x, status = qp.solve(np.asarray(hessian, float) * d * d, np.asarray(gradient, float) * d)
    return (None if x is None else x * d), status
