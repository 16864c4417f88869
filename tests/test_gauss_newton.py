"""``dirigid``'s Gauss-Newton path: residual and Jacobian, the conic subproblem, commands against IPOPT."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from rollout_states import rollout_states

import controllers
from controllers.conic import ConicQP, ConicQPCache, solve_qp
from controllers.constraints import build_constraints
from controllers.dirigid_nlp import _point_objective
from controllers.dirigid_residual import ResidualMap, point_residual, point_rows
from controllers.models import DirectionalRigidity
from controllers.problem import Problem
from controllers.projection import feasible_set, outer_infeasible

L_C, S_S = 0.023, 0.4
D_MAX = 0.01


def _random_params(rng: np.random.Generator, num_p: int, num_g: int) -> np.ndarray:
    """(num_p, point_rows) plausible per-point parameters: gains, unit directions, levers of a few
    cm, planes near (some touching) and far, desired motions of about a step, positive weights."""
    q = np.zeros((num_p, point_rows(num_g)))
    for g in range(num_g):
        o = 9 * g
        q[:, o] = rng.uniform(0.0, 1.0, num_p)  # theta * beta
        q[:, o + 1] = rng.uniform(0.0, 2.0, num_p)  # k_g rho
        q[:, o + 2] = rng.uniform(0.0, 1.0, num_p)  # theta * w_r
        d = rng.normal(size=(num_p, 3))
        q[:, o + 3 : o + 6] = d / np.linalg.norm(d, axis=1, keepdims=True)
        q[:, o + 6 : o + 9] = rng.normal(scale=0.05, size=(num_p, 3))
    o = 9 * num_g
    n = rng.normal(size=(num_p, 3))
    near = rng.uniform(size=num_p) < 0.6
    q[:, o : o + 3] = np.where(near[:, None], n / np.linalg.norm(n, axis=1, keepdims=True), 0.0)
    q[:, o + 3] = np.where(near, rng.choice([0.0, 1e-5, 0.003], num_p), 1e3)
    q[:, o + 4 : o + 7] = rng.normal(scale=D_MAX, size=(num_p, 3))
    q[:, o + 7] = rng.uniform(0.1, 2.0, num_p)
    return q


@pytest.mark.parametrize("num_g", [1, 2])
def test_residual_jacobian_matches_finite_differences_and_the_nlp_objective(num_g):
    rng = np.random.default_rng(num_g)
    q = _random_params(rng, 25, num_g)
    res = ResidualMap(num_g, q, D_MAX, jit=False)
    res_jit = ResidualMap(num_g, q, D_MAX, jit=True)
    point_f = _point_objective(num_g)
    for _ in range(10):
        x = rng.normal(size=6 * num_g)
        x *= rng.uniform(0.05, 1.0) / np.linalg.norm(x)
        r, jac = (a.copy() for a in res(x))
        assert r.shape == (75,) and jac.shape == (75, 6 * num_g)
        # Compiled and virtual-machine evaluations of the one SX function agree to rounding.
        r_jit, jac_jit = res_jit(x)
        np.testing.assert_allclose(r_jit, r, rtol=0, atol=1e-12 * max(1.0, np.abs(r).max()))
        np.testing.assert_allclose(jac_jit, jac, rtol=0, atol=1e-12 * max(1.0, np.abs(jac).max()))
        # |r|^2 is the objective of the IPOPT path's NLP (same model expression).
        f_nlp = sum(float(point_f(x, D_MAX, q[k])) for k in range(len(q)))
        assert abs(r @ r - f_nlp) <= 1e-12 * max(f_nlp, 1e-30)
        # Central differences (the smoothing scale is 1e-3 of the step: h is far below it).
        h = 1e-7
        fd = np.empty_like(jac)
        for j in range(6 * num_g):
            e = np.zeros(6 * num_g)
            e[j] = h
            fd[:, j] = (res(x + e)[0].copy() - res(x - e)[0]) / (2 * h)
        np.testing.assert_allclose(fd, jac, rtol=0, atol=1e-6 * max(1.0, np.abs(jac).max()))


def test_residual_is_one_function_per_gripper_count():
    assert point_residual(2) is point_residual(2)
    assert isinstance(point_residual(2), ca.Function) and point_residual(2).n_in() == 3


def _random_cons_rope():
    scene, states = _states("rope", "wrapping_cylinder")
    obs = dict(states[-1])
    obs["stretch_ratio"] = np.float64(scene.gamma_s + 0.05)
    return scene, obs


def test_conic_qp_updates_match_fresh_solves_and_bound_the_minimum():
    scene, obs = _random_cons_rope()
    rng = np.random.default_rng(3)
    cache = ConicQPCache(tol=1e-10)
    n = 6 * scene.num_grippers
    for _ in range(6):
        o = dict(obs)
        normal = rng.normal(size=(scene.num_grippers, 3))
        o["gripper_obstacle_normal"] = normal / np.linalg.norm(normal, axis=1, keepdims=True)
        o["gripper_obstacle_distance"] = L_C + rng.uniform(-0.004, 0.004, scene.num_grippers)
        cons = build_constraints(scene, o, L_C, S_S)
        m = rng.normal(size=(40, n))
        p, q = m.T @ m / 40, rng.normal(size=n)
        qp = cache.get(cons)
        before = qp.lower_bound(p, q)  # stale dual (another state): still a valid bound
        x, status = qp.solve(p, q)
        assert status == "ok" and cons.feasible(x * cons.d_max)
        fresh, _ = ConicQP(cons, tol=1e-10).solve(p, q)
        obj = 0.5 * x @ p @ x + q @ x
        assert obj <= 0.5 * fresh @ p @ fresh + q @ fresh + 1e-8
        assert before <= obj + 1e-9
        assert obj - 1e-7 <= qp.lower_bound(p, q) <= obj + 1e-9  # the fresh dual: tight
        # Multipliers refitted at the solution: valid and nearly tight there; at other points, and
        # for other data, still valid.
        assert obj - 1e-6 * abs(obj) <= qp.refit_lower_bound(p, q, x) <= obj + 1e-9
        assert qp.refit_lower_bound(p, q, np.zeros(n)) <= obj + 1e-9
        assert qp.refit_lower_bound(p + np.eye(n), q, x) <= 0.5 * x @ (p + np.eye(n)) @ x + q @ x + 1e-9
        dq, _ = solve_qp(p / cons.d_max**2, q / cons.d_max, cons)
        np.testing.assert_allclose(dq / cons.d_max, fresh, atol=1e-6)
    assert len(cache._qps) == 1  # one structure, one Clarabel problem


_states = rollout_states


def _variants(scene, obs: dict, rng: np.random.Generator):
    """The state with the stretching cones on and off, obstacles near and far, the desired motion
    rescaled and turned; each with a warm start of no motion and of a random command of the step set
    (often infeasible for the collision rows)."""
    for cone_on in (False, True):
        for near in (False, True):
            o = dict(obs)
            o["stretch_ratio"] = np.float64(scene.gamma_s + (0.03 if cone_on else -0.05))
            if near:
                n = rng.normal(size=(scene.num_grippers, 3))
                o["gripper_obstacle_normal"] = n / np.linalg.norm(n, axis=1, keepdims=True)
                o["gripper_obstacle_distance"] = L_C + rng.uniform(-0.004, 0.004, scene.num_grippers)
            o["desired_delta"] = rng.uniform(0.3, 3.0) * o["desired_delta"] + rng.normal(
                scale=0.3 * np.abs(o["desired_delta"]).max(), size=o["desired_delta"].shape)
            yield o, np.zeros(scene.action_size)
            yield o, scene.step_bound.clip(rng.normal(scale=scene.d_max, size=scene.action_size))


def _run(name_overrides: dict, scene, obs: dict, previous: np.ndarray):
    ctrl = controllers.make("dirigid", **name_overrides)
    ctrl.reset(scene)
    ctrl._previous = previous.copy()  # the warm start, as if the last command had been `previous`
    return ctrl(obs), ctrl.last_info


CASES = [("rope", "wrapping_cylinder", None), ("rope", "matching_zig_path", None),
         ("cloth", "passing_single_pole", None), ("rope", "wrapping_cylinder", "iiwa")]


def test_commands_meet_the_exact_constraints_and_match_ipopt():
    rng = np.random.default_rng(11)
    model = DirectionalRigidity()
    ratios = []
    for domain, task, gripper in CASES:
        scene, states = _states(domain, task, 5 if gripper else 6, gripper=gripper)
        for k, obs in enumerate(states):
            # Every other state with the paper's cone-only constraints (no stretching rows).
            overrides = {"stretching": "cone"} if k % 2 else {}
            params = controllers.make("dirigid", **overrides).config.stretch_params()
            for o, previous in _variants(scene, obs, rng):
                dq, info = _run(overrides, scene, o, previous)
                dq_ip, _ = _run({"solver": "ipopt", **overrides}, scene, o, previous)
                full = build_constraints(scene, o, L_C, S_S, stretching=params)
                assert np.all(np.isfinite(dq)) and info.iterations <= 20 * 2
                if gripper:
                    assert len(full.link_rhs) > 0
                # The set feasible_set optimises over from the same warm start (relaxed only when
                # empty), and its status.
                cons, _, status = feasible_set(previous, full)
                assert info.status == status
                viol = cons.violation(dq)
                assert viol.max() <= 1e-9, f"{domain}.{task}: violation {viol}"
                problem = Problem(scene, o, model)
                assert info.objective == pytest.approx(problem.objective(dq), rel=1e-12, abs=1e-18)
                ratios.append((problem.objective(dq) + 1e-12) / (problem.objective(dq_ip) + 1e-12))
    ratios = np.array(ratios)
    assert len(ratios) >= 180
    within = ratios <= 1.0 + 1e-4
    assert np.mean(within) >= 0.99, f"worse than IPOPT on {np.mean(~within):.1%}: {np.sort(ratios)[-5:]}"
    assert ratios.max() <= 1.01, f"worst ratio {ratios.max():.4f}"


def empty_set_state():
    """``(scene, params, cons, o)``: a stretched rope's constraints ``cons`` at its observation, and
    an observation ``o`` whose set is empty. Gripper 0 touches an obstacle behind its cone: backing
    off (half a step along n) and moving the grasp inside the cone around -n cannot both hold."""
    scene, obs = _random_cons_rope()
    params = controllers.make("dirigid").config.stretch_params()
    cons = build_constraints(scene, obs, L_C, S_S, stretching=params)
    axis = next(k.axis for k in cons.cones if k.gripper == 0)
    o = dict(obs)
    o["gripper_obstacle_normal"] = np.array(obs["gripper_obstacle_normal"], float)
    o["gripper_obstacle_normal"][0] = -axis
    o["gripper_obstacle_distance"] = np.array(obs["gripper_obstacle_distance"], float)
    o["gripper_obstacle_distance"][0] = 0.0
    return scene, params, cons, o


def test_an_empty_set_is_relaxed_as_feasible_set_does():
    scene, params, _, o = empty_set_state()
    full = build_constraints(scene, o, L_C, S_S, stretching=params)
    assert outer_infeasible(full)
    for previous in (np.zeros(scene.action_size), scene.step_bound.clip(np.ones(scene.action_size))):
        dq, info = _run({}, scene, o, previous)
        cons, _, status = feasible_set(previous, full)
        assert info.status == status != "ok"
        assert cons.violation(dq).max() <= 1e-9


def test_config_checks_the_solver():
    with pytest.raises(ValueError, match="solver must be one of"):
        controllers.make("dirigid", solver="osqp")
    with pytest.raises(ValueError, match="zero_start"):
        controllers.make("dirigid", zero_start="sometimes")
    assert controllers.make("dirigid").config.solver == "gauss_newton"


def test_lower_bounds_only_skip_solves_that_would_stop_the_iteration(monkeypatch):
    # Each Gauss-Newton run of the controller twice, without and with the lower bounds: the bounds
    # prove convergence in place of a solve, so the iterates are the same (to Clarabel's dependence
    # on the solves before, 1e-11), in fewer solves. The Python loop (the compiled one takes its
    # iterates: tests/test_gn_kernels.py).
    from controllers import dirigid_nlp

    real, runs = dirigid_nlp.gauss_newton, []

    def both(residual, solve, x0, feasible, **kwargs):
        plain = real(residual, solve, x0, feasible, **{**kwargs, "lower_bound": None, "refit_bound": None})
        bounded = real(residual, solve, x0, feasible, **kwargs)
        runs.append((plain, bounded))
        return bounded

    monkeypatch.setattr(dirigid_nlp, "gauss_newton", both)
    for domain, task in (("rope", "wrapping_cylinder"), ("cloth", "passing_single_pole")):
        scene, states = _states(domain, task)
        for overrides in ({}, {"stretching": "cone"}):
            ctrl = controllers.make("dirigid", compiled_loop=False, **overrides)
            ctrl.reset(scene)
            for obs in states:
                ctrl(obs)
    assert runs and all(p.status == b.status and np.abs(p.x - b.x).max() <= 1e-9 for p, b in runs)
    assert sum(b.iterations for _, b in runs) < sum(p.iterations for p, _ in runs)


def test_lagrangian_bound_without_multipliers_is_the_unconstrained_minimum():
    from controllers import dual_bounds

    rng = np.random.default_rng(5)
    n = 12
    m = rng.normal(size=(30, n))
    p, q = m.T @ m / 30, rng.normal(size=n)
    none = np.zeros(0)
    args = (np.zeros((0, n)), none, none, np.zeros((0, n)), none, none, np.zeros(2), np.zeros(2), np.ones(6), 1.0, 0.5)
    value = dual_bounds.lagrangian_bound(p, q, *args)
    assert value == pytest.approx(-0.5 * q @ np.linalg.solve(p, q), rel=1e-10)
    assert dual_bounds.lagrangian_bound(p - 10.0 * np.eye(n), q, *args) == -np.inf  # not definite: no bound
