"""The compiled Gauss-Newton loop: its residual against the CasADi function, its runs against the Python loop."""

from __future__ import annotations

import numpy as np
import pytest
from rollout_states import rollout_states
from test_gauss_newton import CASES, D_MAX, _random_params, _variants

import controllers
from controllers.conic import FARKAS_KEPT, ConicQPCache
from controllers.dirigid_residual import ResidualMap, point_parameters
from controllers.gauss_newton import gauss_newton
from controllers.gn_kernels import point_residuals
from controllers.problem import Problem


@pytest.mark.parametrize("num_g", [1, 2, 3])
def test_residual_matches_the_casadi_function_and_finite_differences(num_g):
    rng = np.random.default_rng(10 + num_g)
    q = _random_params(rng, 30, num_g)
    reference = ResidualMap(num_g, q, D_MAX, jit=False)
    r, jac = np.empty(90), np.empty((90, 6 * num_g))
    starts = [np.zeros(6 * num_g)] + [rng.normal(size=6 * num_g) for _ in range(12)]
    for x in starts:
        x *= rng.uniform(0.0, 1.2) / max(np.linalg.norm(x), 1e-30)
        r_ref, jac_ref = (a.copy() for a in reference(x))
        point_residuals(x, D_MAX, q, num_g, r, jac)
        np.testing.assert_allclose(r, r_ref, rtol=0, atol=1e-12 * max(1.0, np.abs(r_ref).max()))
        np.testing.assert_allclose(jac, jac_ref, rtol=0, atol=1e-12 * max(1.0, np.abs(jac_ref).max()))
        h = 1e-7
        fd = np.empty_like(jac)
        rp, rm, scratch = np.empty(90), np.empty(90), np.empty_like(jac)
        for j in range(6 * num_g):
            e = np.zeros(6 * num_g)
            e[j] = h
            point_residuals(x + e, D_MAX, q, num_g, rp, scratch)
            point_residuals(x - e, D_MAX, q, num_g, rm, scratch)
            fd[:, j] = (rp - rm) / (2 * h)
        np.testing.assert_allclose(fd, jac, rtol=0, atol=1e-6 * max(1.0, np.abs(jac).max()))


def _subproblems():
    """(scene, qp, points, d_max, start, feasible) on the controllers' test states and variants."""
    rng = np.random.default_rng(5)
    for domain, task, gripper in CASES:
        scene, states = rollout_states(domain, task, gripper=gripper)
        ctrl = controllers.make("dirigid")
        ctrl.reset(scene)
        cfg = ctrl.config
        cache = ConicQPCache(tol=cfg.qp_tol, backend="dense")
        for obs, previous in _variants(scene, states[-1], rng):
            problem, full = cfg.formulate(scene, obs, ctrl.model)
            d = full.d_max
            points, _ = point_parameters(problem, obs, scene, d, cfg.plane_range, np.flatnonzero(problem.weight > 0))
            points[:, -1] /= max(float(problem.weight @ np.einsum("pk,pk->p", problem.delta, problem.delta)), 1e-12)
            for _, cons in full.relaxations():
                qp = cache.get(cons)
                yield scene, qp, points, d, previous / d, cons.feasible(previous)
                break


def test_the_compiled_loop_takes_the_python_loops_iterates():
    runs = 0
    for scene, qp, points, d, start, feasible in _subproblems():
        z_before = None if qp._z is None else qp._z.copy()
        qp._farkas = []  # both loops find an empty set themselves (the kept proofs: below)
        compiled = qp.gauss_newton(points, d, start, feasible, max_iter=20, rtol=1e-7)
        assert compiled is not None  # the dense method converged on every subproblem here
        qp._z, qp._farkas = z_before, []  # the Python loop starts from the same dual for its bounds
        residual = ResidualMap(scene.num_grippers, points, d, jit=False)
        python = gauss_newton(residual, qp.solve, start, feasible, max_iter=20, rtol=1e-7,
                              lower_bound=qp.lower_bound, refit_bound=qp.refit_lower_bound)
        assert compiled.status == python.status
        assert (compiled.iterations, compiled.evals) == (python.iterations, python.evals)
        np.testing.assert_allclose(compiled.x, python.x, rtol=0, atol=1e-9)
        assert abs(compiled.f - python.f) <= 1e-9 * max(1.0, python.f)
        runs += compiled.status == "ok"
    assert runs >= 20


def test_dirigid_commands_do_not_depend_on_the_loop():
    scene, states = rollout_states("cloth", "passing_single_pole")
    sent = {}
    for compiled in (True, False):
        ctrl = controllers.make("dirigid", compiled_loop=compiled)
        ctrl.reset(scene)
        sent[compiled] = [ctrl(dict(o)) for o in states]
        assert ctrl.last_info.iterations >= 1
    for a, b in zip(sent[True], sent[False], strict=True):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-10)


def test_the_compiled_loop_needs_the_dense_backend():
    scene, states = rollout_states("rope", "wrapping_cylinder")
    ctrl = controllers.make("dirigid")
    ctrl.reset(scene)
    problem, full = ctrl.config.formulate(scene, states[0], ctrl.model)
    qp = ConicQPCache(backend="clarabel").get(full)
    with pytest.raises(ValueError, match="dense"):
        qp.gauss_newton(np.zeros((0, 26)), full.d_max, np.zeros(scene.action_size), True, 20, 1e-7)
    assert isinstance(problem, Problem)


def test_a_kept_proof_of_an_empty_set_only_ever_says_empty():
    # Each subproblem's set with the proofs of the earlier empty ones of its structure (kept across
    # sets that were not empty): where a proof says empty, a solve from scratch (no proof) finds it
    # empty too; they are tried on every set.
    empty, proved = 0, 0
    for _, qp, points, d, start, feasible in _subproblems():
        claims = qp.still_empty()
        proofs, qp._farkas = list(qp._farkas), []
        run = qp.gauss_newton(points, d, start, feasible, max_iter=20, rtol=1e-7)
        empty += run.status == "infeasible"
        if claims:
            proved += 1
            assert run.status == "infeasible" and not feasible
        if run.status == "infeasible":
            qp._farkas = (qp._farkas + proofs)[:FARKAS_KEPT]  # the new proof first, as the solver keeps it
        else:
            qp._farkas = proofs  # the old proofs for the structure's next set
    assert empty >= 2 and proved >= 1
