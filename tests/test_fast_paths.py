"""Fast paths equal their reference formulas bit for bit (issue 11: the speed work may not change
any command, so each shortcut is checked against the plain computation it replaces)."""

from __future__ import annotations

import numpy as np
import pytest
from rollout_states import rollout_states

from controllers.constraints import build_constraints
from controllers.stretching_rows import StretchRowParams, _most_strained

TASKS = (("rope", "wrapping_cylinder"), ("cloth", "covering_two_cylinders"))


def _constraint_sets(domain: str, task: str):
    scene, observations = rollout_states(domain, task)
    for obs in observations:
        obs = dict(obs, stretch_ratio=np.asarray(scene.gamma_s + 0.05))  # cones on
        full = build_constraints(scene, obs, 0.023, 0.4, stretching=StretchRowParams())
        for _, cons in full.relaxations():
            yield scene, cons


@pytest.mark.parametrize("domain,task", TASKS)
def test_feasible_is_every_violation_within_tol(domain, task):
    rng = np.random.default_rng(0)
    for scene, cons in _constraint_sets(domain, task):
        for _ in range(40):
            dq = rng.normal(size=scene.action_size) * scene.d_max * 10 ** rng.uniform(-3, 0.3)
            for tol in (1e-9, 0.0, 1e-3, -1e-9):
                assert cons.feasible(dq, tol) == bool(np.all(cons.violation(dq) <= tol))
        # On the boundary of the step bound: the comparison must use the same numbers.
        dq = scene.step_bound.clip(rng.normal(size=scene.action_size))
        assert cons.feasible(dq) == bool(np.all(cons.violation(dq) <= 1e-9))


def test_most_strained_is_the_set_argpartition_picks():
    rng = np.random.default_rng(1)
    for trial in range(300):
        n = int(rng.choice([10, 3000, 41616]))
        strain = rng.uniform(0.5, 1.2, n)
        if trial % 3 == 1:  # ties, also at the cut
            strain = np.round(strain, 2)
        if trial % 7 == 2:
            strain[rng.integers(n, size=3)] = np.nan
        if trial % 5 == 3:
            strain[: n // 2] = 1.0  # a flat half: many pass any threshold
        count = int(rng.integers(1, 8))
        expected = np.sort(np.argpartition(strain, n - count)[-count:])
        assert np.array_equal(np.sort(_most_strained(strain, count)), expected)


def test_cylinder_distance_equals_the_stacked_box_formula():
    from dirigid_suite.geometry import _primitives as prim

    def stacked(p, size):  # the formula before _sd_box_core_2d: the two rows stacked
        rho = np.sqrt(p[0] * p[0] + p[1] * p[1])
        dist, direction = prim._sd_box_core(np.stack([rho - size[0], np.abs(p[2]) - size[1]]))
        normal = np.empty_like(p)
        normal[:2] = prim._unit_or(p[:2], rho, (1.0, 0.0)) * direction[0]
        normal[2] = np.copysign(direction[1], p[2])
        return dist, normal

    rng = np.random.default_rng(2)
    for trial in range(600):
        m = int(rng.integers(1, 60))
        p = rng.normal(size=(3, m)) * 0.1
        size = np.array([[0.05], [0.1]]) if trial % 2 else np.abs(rng.normal(size=(2, m))) * 0.1
        if trial % 3 == 0:  # on faces, rims and the axis: ties and zeros
            p[2] = size[1] + rng.choice([0.0, 1e-17, -1e-17], size=m)
            p[0] = np.round(size[0] * rng.choice([0.0, 1.0, 1.0000001], size=m), 3)
            p[1] = 0.0
        got, want = prim._sd_cylinder(p, size), stacked(p, size)
        for a, b in zip(got, want, strict=True):
            assert np.array_equal(a, b) and np.array_equal(np.signbit(a), np.signbit(b))


@pytest.mark.parametrize("domain,task", TASKS)
def test_point_parameters_equal_the_stacked_blocks(domain, task):
    from controllers.dirigid_residual import FAR, point_parameters
    from controllers.models import DirectionalRigidity
    from controllers.problem import Problem

    scene, observations = rollout_states(domain, task)
    for obs in observations:
        problem = Problem(scene, obs, DirectionalRigidity())
        st, d_max = problem.state, scene.d_max
        for index in (None, np.flatnonzero(problem.weight > 0), np.arange(0, scene.num_points, 3)):
            q, idx = point_parameters(problem, obs, scene, d_max, 3.0, index)
            theta = st.theta[idx]
            dist, normal = problem.distances.dist[idx], problem.distances.normal[idx]
            near = dist < 3.0 * d_max
            plane_n = np.where(near[:, None], normal, 0.0)
            plane_l = np.where(near, np.maximum(dist, 0.0), FAR)
            per_gripper = np.concatenate(
                [(theta * st.beta[idx])[..., None], st.alpha_gain[idx, :, None], (theta * st.w_r[idx])[..., None],
                 st.d_unit[idx], st.r[idx]], axis=2).reshape(len(idx), -1)
            want = np.hstack([per_gripper, plane_n, plane_l[:, None], problem.delta[idx], problem.weight[idx, None]])
            assert np.array_equal(q, want)
