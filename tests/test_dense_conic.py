"""The dense interior-point backend of the conic subproblems against Clarabel, and in ``dirigid``."""

from __future__ import annotations

import numpy as np
import pytest
from rollout_states import rollout_states
from test_gauss_newton import CASES, L_C, S_S, _run, _variants, empty_set_state

import controllers
from controllers import dense_conic
from controllers.conic import ConicQP, conic_rows
from controllers.constraints import build_constraints
from controllers.models import DirectionalRigidity
from controllers.problem import Problem


def _sets(rng: np.random.Generator):
    """Constraint sets of rollout states (rope, cloth, arm mode), stretching cones on and off,
    obstacles near and far."""
    params = controllers.make("dirigid").config.stretch_params()
    for domain, task, gripper in CASES:
        scene, states = rollout_states(domain, task, 3, gripper=gripper)
        for obs in states:
            for o, _ in _variants(scene, obs, rng):
                yield build_constraints(scene, o, L_C, S_S, stretching=params)


def _objective(p, q, x):
    return 0.5 * x @ p @ x + q @ x


def test_dense_solves_match_clarabel_and_meet_the_exact_set():
    rng = np.random.default_rng(5)
    count = 0
    for cons in (c for c in _sets(rng) for _ in range(2)):  # two objectives per set
        n = 6 * cons.num_grippers
        m = rng.normal(size=(n + 4, n))
        p, q = m.T @ m / len(m) * rng.uniform(1e-4, 1.0), rng.normal(size=n) * rng.uniform(1e-3, 1.0)
        x_c, status_c = ConicQP(cons, tol=1e-8).solve(p, q)
        dense = ConicQP(cons, tol=1e-8, backend="dense")
        x_d, status_d = dense.solve(p, q)
        assert dense.fallbacks == 0
        assert status_d == status_c
        count += 1
        if status_c == "infeasible":
            continue
        assert cons.feasible(x_d * cons.d_max)  # tightened by 1e-9 m: the exact set holds
        f_c, f_d = _objective(p, q, x_c), _objective(p, q, x_d)
        assert f_d <= f_c + 1e-7 * max(1.0, abs(f_c)), (f_d, f_c)
    assert count >= 190


def test_an_empty_set_is_certified_and_a_feasible_one_never_is():
    scene, params, cons, o = empty_set_state()  # test_gauss_newton's empty set, and its feasible one
    n = 6 * scene.num_grippers
    for c, empty in ((build_constraints(scene, o, L_C, S_S, stretching=params), True), (cons, False)):
        a, b, _ = conic_rows(c)
        qp = ConicQP(c, backend="dense")
        status, x, s, z, _ = dense_conic.solve(np.eye(n), np.zeros(n), np.ascontiguousarray(a), b,
                                               qp.structure[1], qp._sizes, scene.num_grippers, 1e-8, 50)
        assert status == (dense_conic.INFEASIBLE if empty else dense_conic.SOLVED)
        if empty:
            # The certificate itself: z in the (self-dual) cone, and b'z below what any x of the
            # step balls can reach.
            assert np.all(z[: qp.structure[1]] > 0)
            assert dense_conic._certified_empty(np.ascontiguousarray(a), b, z, qp.structure[1],
                                                np.cumsum(np.r_[qp.structure[1], qp._sizes[:-1]]),
                                                qp._sizes, scene.num_grippers)
        else:
            assert c.feasible(x * c.d_max)


def test_dirigid_with_the_dense_backend_meets_the_set_and_matches_clarabel():
    rng = np.random.default_rng(11)
    model = DirectionalRigidity()
    ratios = []
    for domain, task, gripper in CASES:
        scene, states = rollout_states(domain, task, 3, gripper=gripper)
        for k, obs in enumerate(states):
            overrides = {"stretching": "cone"} if k % 2 else {}
            for o, previous in _variants(scene, obs, rng):
                dq, info = _run({"qp_backend": "dense", **overrides}, scene, o, previous)
                dq_c, info_c = _run({"qp_backend": "clarabel", **overrides}, scene, o, previous)
                assert np.all(np.isfinite(dq)) and info.status == info_c.status
                params = controllers.make("dirigid", **overrides).config.stretch_params()
                full = build_constraints(scene, o, L_C, S_S, stretching=params)
                if info.status == "ok":
                    assert full.violation(dq).max() <= 1e-9
                problem = Problem(scene, o, model)
                ratios.append((problem.objective(dq) + 1e-12) / (problem.objective(dq_c) + 1e-12))
    ratios = np.array(ratios)
    assert len(ratios) >= 90
    assert np.mean(ratios <= 1.0 + 1e-4) >= 0.99, np.sort(ratios)[-5:]
    assert ratios.max() <= 1.01


def test_config_checks_the_backend():
    with pytest.raises(ValueError, match="qp_backend must be one of"):
        controllers.make("dirigid", qp_backend="osqp")
    with pytest.raises(ValueError, match="backend must be one of"):
        ConicQP(build_constraints(*_one_state(), L_C, S_S), backend="mosek")
    with pytest.raises(ValueError, match="qp_backend must be one of"):
        controllers.make("benchmark", qp_backend="osqp")


def test_the_benchmark_takes_the_same_steps_with_the_dense_solver():
    # Its step-set least squares (a strictly convex QP over the balls): one minimiser, so the two
    # solvers agree to their tolerance, from the same observations.
    for domain, task in (("rope", "wrapping_cylinder"), ("cloth", "passing_single_pole")):
        scene, states = rollout_states(domain, task)
        sent = {}
        for backend in ("clarabel", "dense"):
            ctrl = controllers.make("benchmark", qp_backend=backend)
            ctrl.reset(scene)
            sent[backend] = np.array([ctrl(dict(o)) for o in states])
        np.testing.assert_allclose(sent["dense"], sent["clarabel"], rtol=0, atol=5e-6)  # micrometres
        assert np.abs(sent["dense"]).max() > 1e-3  # they moved


def _one_state():
    scene, states = rollout_states("rope", "wrapping_cylinder", 1)
    return scene, states[0]
