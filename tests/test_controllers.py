"""Controllers: exact constraints on many states, objective quality, cone switching, episodes."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from rollout_states import rollout_states

import controllers
import dirigid_suite
from controllers.benchmark import stretching_correction
from controllers.conic import solve_qp
from controllers.constraints import build_constraints, circumscribed_pyramid, inscribed_pyramid
from controllers.models import DirectionalRigidity
from controllers.problem import Problem
from controllers.projection import outer_infeasible

L_C, S_S = 0.023, 0.4
OPTIMISERS = ("benchmark", "dirigid", "dirigid_pgd")


_states = rollout_states


def _variants(scene, obs: dict, rng: np.random.Generator):
    """The same state with the stretching cone on and off, obstacles near and far."""
    for cone_on in (False, True):
        for near in (False, True):
            o = dict(obs)
            o["stretch_ratio"] = np.float64(scene.gamma_s + (0.03 if cone_on else -0.05))
            if near:
                n = rng.normal(size=(scene.num_grippers, 3))
                o["gripper_obstacle_normal"] = n / np.linalg.norm(n, axis=1, keepdims=True)
                o["gripper_obstacle_distance"] = L_C + rng.uniform(-0.004, 0.004, scene.num_grippers)
            yield cone_on, near, o


CASES = [("rope", "wrapping_cylinder"), ("rope", "matching_zig_path"), ("cloth", "passing_single_pole")]


@pytest.mark.parametrize("case", CASES, ids=[f"{d}.{t}" for d, t in CASES])
def test_every_command_satisfies_the_exact_constraints(case):
    scene, states = _states(*case)
    rng = np.random.default_rng(4)
    for name in ("dirigid", "dirigid_pgd"):
        # One controller per variant, kept along the states: its warm start is the last command.
        ctrls = {}
        for obs in states:
            for cone_on, near, o in _variants(scene, obs, rng):
                if (cone_on, near) not in ctrls:
                    # The whole step bound on every state (the states' task errors are unrelated, so
                    # the trust region would shrink it; tests/test_step_trust.py covers that).
                    ctrls[cone_on, near] = controllers.make(name, trust_shrink=1.0)
                    ctrls[cone_on, near].reset(scene)
                ctrl = ctrls[cone_on, near]
                dq = ctrl(o)
                cons = build_constraints(scene, o, L_C, S_S)
                assert np.all(np.isfinite(dq))
                assert len(cons.cones) == (2 * cone_on if scene.num_grippers == 2 else 0)
                status = ctrl.last_info.status
                if status == "cones relaxed, stretching rows kept":
                    # The stretching rows as asked and the cones admit nothing together (the exact
                    # conic set: an outer polyhedron of it may not be empty): then the rows and the
                    # safety rows must hold.
                    full = build_constraints(scene, o, L_C, S_S, stretching=ctrl.config.stretch_params())
                    n = 6 * scene.num_grippers
                    assert solve_qp(np.eye(n), np.zeros(n), full)[1] == "infeasible"
                    cons = dataclasses.replace(full, cones=())
                elif "cones relaxed" in status:
                    # Only when no command satisfies everything: the safety rows must still hold.
                    assert outer_infeasible(cons)
                    cons = cons.without_cones()
                viol = cons.violation(dq)
                assert viol.max() <= 1e-9, f"{name} cone={cone_on} near={near}: violation {viol}"


def test_benchmark_stretching_correction_pulls_overstretched_edges_together():
    points = np.array([[0.0, 0, 0], [0.03, 0, 0], [0.05, 0, 0]])  # first edge 50% long, second at rest
    edges = np.array([[0, 1], [1, 2]])
    corr, weight = stretching_correction(points, edges, np.array([0.02, 0.02]), gamma_s=1.1)
    e = 0.01
    np.testing.assert_allclose(corr[0], 0.5 * e * (points[1] - points[0]))  # the authors' edge vector
    np.testing.assert_allclose(corr[1], -0.5 * e * (points[1] - points[0]))
    np.testing.assert_allclose(corr[2], 0.0)
    np.testing.assert_allclose(weight, [2000 * e, 2000 * e, 0.0])


def test_benchmark_backs_a_gripper_off_an_obstacle_it_touches():
    scene, states = _states("rope", "wrapping_cylinder")
    obs = dict(states[0])
    n = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    obs["gripper_obstacle_normal"] = n
    obs["gripper_obstacle_distance"] = np.array([0.004, 0.004])  # inside the severity-1 range
    obs["gripper_obstacle_point"] = obs["gripper_pos"].copy()
    ctrl = controllers.make("benchmark")
    ctrl.reset(scene)
    dq = ctrl(obs).reshape(-1, 6)
    for g in range(scene.num_grippers):
        # Full severity: the translation is straight away from the obstacle (the task's own motion
        # survives only in the null space: here the rotation), then the step bound clips the whole.
        dx = dq[g, :3]
        assert n[g] @ dx > 0.5 * scene.d_max and n[g] @ dx / np.linalg.norm(dx) > 0.999


@pytest.mark.parametrize("case", CASES, ids=[f"{d}.{t}" for d, t in CASES])
def test_benchmark_respects_the_step_bound(case):
    scene, states = _states(*case)
    ctrl = controllers.make("benchmark")
    ctrl.reset(scene)
    for obs in states:
        dq = ctrl(obs).reshape(-1, 6)
        assert scene.step_bound.contains(dq.ravel(), tol=1e-12)


def test_dirigid_objective_is_no_worse_than_pgd():
    rng = np.random.default_rng(9)
    ratios = []
    model = DirectionalRigidity()
    for case in CASES:
        scene, states = _states(*case)
        for obs in states:
            for _, _, o in _variants(scene, obs, rng):
                values = {}
                for name in ("dirigid", "dirigid_pgd"):
                    ctrl = controllers.make(name)
                    ctrl.reset(scene)
                    values[name] = Problem(scene, o, model).objective(ctrl(o))
                ratios.append((values["dirigid"] + 1e-12) / (values["dirigid_pgd"] + 1e-12))
    ratios = np.array(ratios)
    # "No worse" up to the solvers' own tolerance (relative 1e-4 of the objective).
    worse = ratios > 1.0 + 1e-4
    assert np.mean(~worse) >= 0.95, f"dirigid worse on {np.mean(worse):.0%}: {np.sort(ratios)[-5:]}"
    assert ratios.max() <= 1.05, f"worst ratio {ratios.max():.3f}"


def test_cone_is_on_exactly_above_gamma_s():
    scene, states = _states("rope", "wrapping_cylinder")
    obs = dict(states[-1])
    for gamma, expected in ((scene.gamma_s - 1e-9, 0), (scene.gamma_s, 0), (scene.gamma_s + 1e-9, 2)):
        obs["stretch_ratio"] = np.float64(gamma)
        cons = build_constraints(scene, obs, L_C, S_S)
        assert len(cons.cones) == expected and cons.stretching_active == bool(expected)


def test_cone_axis_points_from_the_grasp_toward_the_other_gripper():
    scene, states = _states("rope", "wrapping_cylinder")
    obs = dict(states[0])
    obs["stretch_ratio"] = np.float64(scene.gamma_s + 0.1)
    cons = build_constraints(scene, obs, L_C, S_S)
    p = obs["points"]
    left, right = cons.cones
    # Rope along +x: gripper 0 holds the -x end, so its cone opens toward +x along the rope.
    np.testing.assert_allclose(left.axis, (p[2] - p[1]) / np.linalg.norm(p[2] - p[1]))
    np.testing.assert_allclose(right.axis, (p[-3] - p[-2]) / np.linalg.norm(p[-3] - p[-2]))
    assert left.axis[0] > 0.9 and right.axis[0] < -0.9


def test_inscribed_pyramid_lies_inside_the_cone():
    rng = np.random.default_rng(0)
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    faces = inscribed_pyramid(axis, S_S, 8)
    v = rng.normal(size=(20000, 3))
    inside = np.all(v @ faces.T >= 0, axis=1)
    assert inside.sum() > 100
    vin = v[inside]
    assert np.all(vin @ axis >= S_S * np.linalg.norm(vin, axis=1) - 1e-12)
    # The circumscribed pyramid holds the whole cone (the tests' oracle for infeasible states).
    in_cone = v[v @ axis >= S_S * np.linalg.norm(v, axis=1)]
    assert len(in_cone) > 100 and np.all(in_cone @ circumscribed_pyramid(axis, S_S, 8).T >= -1e-12)


@pytest.mark.parametrize("task", dirigid_suite.ALL_TASKS, ids=[f"{d}.{t}" for d, t in dirigid_suite.ALL_TASKS])
def test_short_episode_of_every_controller(task):
    env = dirigid_suite.load(*task, task_kwargs={"random": 0})
    for name in controllers.available():
        ctrl = controllers.make(name)
        ts = env.reset()
        if name == "scripted" and not env.task.scene.script:
            with pytest.raises(ValueError, match="no script"):
                ctrl.reset(env.task.scene)
            continue
        ctrl.reset(env.task.scene)
        for _ in range(3):
            action = ctrl(ts.observation)
            assert action.shape == env.action_spec().shape and np.all(np.isfinite(action))
            ts = env.step(action)
        info = ctrl.last_info
        assert info.solve_time_s >= 0 and isinstance(info.status, str)


def test_scripted_replays_the_script():
    env = dirigid_suite.load("rope", "pull_turn", task_kwargs={"random": 0})
    ctrl = controllers.make("scripted")
    ts = env.reset()
    ctrl.reset(env.task.scene)
    first = env.task.scene.script[0]
    for _ in range(3):
        assert ctrl.phase == first.label
        np.testing.assert_array_equal(ctrl(ts.observation), first.dq)


def test_arm_mode_adds_a_collision_row_per_link_and_commands_keep_them():
    env = dirigid_suite.load("rope", "wrapping_cylinder", task_kwargs={"random": 0, "gripper": "iiwa"})
    scene = env.task.scene
    for name in ("dirigid", "dirigid_pgd"):
        ctrl = controllers.make(name)
        ts = env.reset()
        ctrl.reset(scene)
        for _ in range(4):
            obs = ts.observation
            dq = ctrl(obs)
            cons = build_constraints(scene, obs, L_C, S_S)
            num_links = obs["link_obstacle_distance"].shape[1]
            assert cons.link_rows.shape == (scene.num_grippers * num_links, 6 * scene.num_grippers)
            if "cones relaxed" in ctrl.last_info.status:
                assert outer_infeasible(cons)
                cons = cons.without_cones()
            assert cons.violation(dq).max() <= 1e-9, name
            # The same rows, written directly from the task's per-link data.
            for g in range(scene.num_grippers):
                motion = obs["link_command_jacobian"][g] @ dq[6 * g : 6 * g + 6]  # (L, 3)
                approach = np.einsum("lk,lk->l", obs["link_obstacle_normal"][g], motion)
                assert np.all(approach >= np.minimum(L_C - obs["link_obstacle_distance"][g], 0.0) - 1e-6)
            ts = env.step(dq)
