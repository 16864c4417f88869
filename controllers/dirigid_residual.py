"""The per-point residual of ``dirigid``'s smoothed model and its exact Jacobian, from one CasADi function.

For a weighted point ``i`` the objective of Eq. 1 is ``|r_i|^2`` with the residual

    r_i(x) = sqrt(w_i) (delta_i - dp_i(d_max x))        (3,)

of the smoothed directional-rigidity model with plane projection (:func:`point_prediction`: the
model of :mod:`controllers.dirigid_nlp`, shared by both solve paths). ``x = dq / d_max`` is the
scaled command. The function is one SX expression per gripper count (CasADi's fastest evaluation
for small dense expressions), mapped over the points; a map is built once per point count and
evaluated through a :class:`casadi.FunctionBuffer` on NumPy arrays it reads and writes in place, so a
call costs the expression's own instructions (about 1.5 us per point at two grippers) instead of the
~50 us of CasADi's generic Python call.
"""

from __future__ import annotations

import functools
import os
import tempfile
import warnings

import casadi as ca
import numpy as np

from controllers.gn_kernels import fill_point_parameters

FAR = 1e3  # [m] plane distance of points too far from any obstacle to reach it in one step


def point_rows(num_g: int) -> int:
    """Length of one point's parameter vector at ``num_g`` grippers: per gripper (trans_gain,
    alpha_gain, rot_gain, d_unit (3), lever (3)), then the plane normal (3) and distance, the desired
    displacement (3) and the weight."""
    return 9 * num_g + 8


def _soft_plus(x, eps):
    return 0.5 * (x + ca.sqrt(x * x + eps * eps))


def point_prediction(x, d_max, q, num_g: int):
    """The smoothed model's displacement ``dp`` (3,) [m] of one point, an SX expression.

    Args:
        x: (6G,) SX, the scaled command ``dq / d_max``; d_max: SX scalar [m].
        q: (point_rows(G),) SX, the point's parameters.
    """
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
    n, dist = q[o : o + 3], q[o + 3]
    return dp + _soft_plus(-ca.dot(dp, n) - dist, eps) * n  # Eq. 9 against the point's nearest plane


@functools.lru_cache(maxsize=8)
def point_residual(num_g: int, jit: bool = False) -> ca.Function:
    """``(x (6G,), d_max, q (point_rows,)) -> (r (3,), J^T (6G, 3))``: one point's residual and the
    transpose of its exact Jacobian ``dr/dx``, built once per gripper count.

    ``jit``: the same SX function compiled to C by CasADi's just-in-time compiler (the system C
    compiler, about 0.3 s once per gripper count and process; its files live in the system temporary
    folder and are removed with the function). Measured at 39 points: 8 us per evaluation instead of
    48 us in CasADi's virtual machine, with identical results. Falls back to the virtual machine,
    with a warning, when no compiler works.
    """
    if jit:
        return _compiled(point_residual(num_g))
    x = ca.SX.sym("x", 6 * num_g)
    d_max = ca.SX.sym("d_max")
    q = ca.SX.sym("q", point_rows(num_g))
    o = 9 * num_g
    delta, weight = q[o + 4 : o + 7], q[o + 7]
    r = ca.sqrt(weight) * (delta - point_prediction(x, d_max, q, num_g))
    # J^T per point: mapped over N points the (6G, 3N) output, read column-major, is the (3N, 6G)
    # stacked Jacobian in row-major order, with no transposition on the NumPy side.
    return ca.Function("point_residual", [x, d_max, q], [r, ca.densify(ca.jacobian(r, x).T)])


class ResidualMap:
    """The stacked residual ``r`` (3N,) and Jacobian ``J`` (3N, 6G) of ``N`` points at a scaled
    command, for fixed parameters (one state).

    The map for ``N`` points is cached in :func:`_mapped`; one object per point count can be kept and
    given each state's parameters with :meth:`set_params` (binding a buffer costs about as much as
    three evaluations). :meth:`__call__` writes ``x`` into the bound buffer, evaluates, and returns
    views of the output arrays (copy them to keep them past the next call).
    """

    def __init__(self, num_g: int, params: np.ndarray, d_max: float, jit: bool = False):
        """params: (N, point_rows(G)) per-point parameters; d_max [m]; jit: see :func:`point_residual`."""
        self.num_g = num_g
        self.size = len(params)
        n = 6 * num_g
        self._x = np.zeros(n)
        self._d = np.array([float(d_max)])
        self._q = np.ascontiguousarray(params, dtype=float)  # (N, m) row-major = (m, N) column-major
        self._r = np.zeros(3 * self.size)
        self._jac = np.zeros((3 * self.size, n))
        self.evals = 0
        if self.size:
            buf, self._trigger = _mapped(num_g, self.size, jit).buffer()
            buf.set_arg(0, memoryview(self._x))
            buf.set_arg(1, memoryview(self._d))
            buf.set_arg(2, memoryview(self._q.reshape(-1)))
            buf.set_res(0, memoryview(self._r))
            buf.set_res(1, memoryview(self._jac.reshape(-1)))
            self._buf = buf  # the buffer must outlive the trigger

    def set_params(self, params: np.ndarray, d_max: float) -> None:
        """New per-point parameters (N, point_rows(G)) of the same N, and step bound [m]."""
        self._q[...] = params
        self._d[0] = d_max
        self.evals = 0

    def __call__(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(6G,) scaled command -> (r (3N,), J (3N, 6G)) views, valid until the next call."""
        self.evals += 1
        if self.size:
            self._x[:] = x
            self._trigger()
        return self._r, self._jac


def _compiled(function: ca.Function) -> ca.Function:
    """``function`` just-in-time compiled, or itself if compilation fails."""
    options = {"jit": True, "compiler": "shell", "jit_cleanup": True, "jit_temp_suffix": True,
               "jit_options": {"flags": ["-O2"], "verbose": False, "cleanup": True,
                               "directory": os.path.join(tempfile.gettempdir(), "")}}
    try:
        inputs = function.sx_in()
        return ca.Function(f"{function.name()}_jit", inputs, function.call(inputs), options)
    except RuntimeError as exc:  # no working C compiler: the virtual machine gives the same numbers
        warnings.warn(f"dirigid: JIT compilation failed, evaluating in CasADi's virtual machine ({exc})",
                      RuntimeWarning, stacklevel=3)
        return function


@functools.lru_cache(maxsize=64)
def _mapped(num_g: int, size: int, jit: bool) -> ca.Function:
    """:func:`point_residual` mapped over ``size`` points, ``x`` and ``d_max`` shared (serial: a map
    of the compiled function calls it per point, so no size is compiled)."""
    return point_residual(num_g, jit).map("point_residual_map", "serial", size, [0, 1], [])


def point_parameters(problem, observation: dict, scene, d_max: float, plane_range: float,
                     points: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Per-point parameters of the smoothed model at this state.

    Args:
        problem: the :class:`~controllers.problem.Problem` (its model state, ``delta``, ``weight``).
        observation: the task observation (``points``).
        scene: the task scene (obstacles).
        d_max: the step bound [m]; points nearer than ``plane_range * d_max`` to an obstacle get its
            plane, the others a plane ``FAR`` away (its projection term then vanishes).
        points: indices of the points to include (default all).

    Returns:
        ``(q, index)``: (N, point_rows(G)) parameters of the points ``index`` (N,).
    """
    st = problem.state
    num_p, num_g = st.theta.shape
    index = np.arange(num_p) if points is None else np.asarray(points, np.int64)
    q = np.empty((len(index), point_rows(num_g)))
    dist, normal = _NO_PLANES
    if scene.obstacles and len(index):
        if getattr(problem, "distances", None) is not None:
            dist, normal = problem.distances.dist, problem.distances.normal
        else:
            dist, normal, _ = scene.obstacle_set.signed_distance(np.asarray(observation["points"], float))
    # One compiled loop writes every column (the same numbers as NumPy's indexing and products,
    # without their two dozen calls: this runs on every controller call).
    fill_point_parameters(index, _c(st.theta), _c(st.beta), _c(st.alpha_gain), _c(st.w_r), _c(st.d_unit),
                          _c(st.r), plane_range * d_max, _c(dist), _c(normal), FAR, _c(problem.delta),
                          _c(problem.weight), q)
    return q, index


_NO_PLANES = (np.zeros(0), np.zeros((0, 3)))


def _c(a) -> np.ndarray:
    """``a`` as a C-contiguous float64 array (a view when it already is one)."""
    return np.ascontiguousarray(a, dtype=float)
