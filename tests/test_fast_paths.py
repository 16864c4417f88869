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
    import geometry_reference as prim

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


def _stacked_conic_rows(cons, tighten):
    """controllers.conic.conic_rows as it was first written: blocks stacked, then scaled."""
    import clarabel

    from controllers.conic import _step_rows

    d, n = cons.d_max, 6 * cons.num_grippers
    a_lin, b_lin = cons.linear_rows()
    blocks_a, blocks_b, cones = [-a_lin], [-(b_lin + tighten) / d], [clarabel.NonnegativeConeT(len(b_lin))]
    step_a, step_b, step_cones = _step_rows(cons.num_grippers, cons.step, tighten)
    blocks_a.append(step_a)
    blocks_b.append(step_b)
    cones += step_cones
    for k in cons.cones:
        m = np.zeros((3, n))
        m[:, 6 * k.gripper : 6 * k.gripper + 6] = k.motion_map
        blocks_a.append(np.vstack([-(k.axis @ m)[None], -k.cos_half * (1.0 + 1e-6) * m]))
        blocks_b.append(np.zeros(4))
        cones.append(clarabel.SecondOrderConeT(4))
    return d * np.vstack(blocks_a), d * np.concatenate(blocks_b), cones


@pytest.mark.parametrize("domain,task", TASKS)
def test_conic_rows_equal_the_stacked_blocks(domain, task):
    from controllers.conic import conic_rows

    for _, cons in _constraint_sets(domain, task):
        for tighten in (1e-9, 0.0):
            got, want = conic_rows(cons, tighten), _stacked_conic_rows(cons, tighten)
            for x, y in zip(got[:2], want[:2], strict=True):
                assert np.array_equal(x, y) and np.array_equal(np.signbit(x), np.signbit(y))
            assert [repr(c) for c in got[2]] == [repr(c) for c in want[2]]


def _gathered_lower_bound(bounds, points):
    """StackedBounds.lower_bound as first written: the round obstacles gathered by index."""
    local = bounds.rot_rows @ points.T
    local -= bounds.origin
    by_obstacle = local.reshape(bounds.count, 3, -1)
    if bounds.round.size:
        xy = by_obstacle[:, :2] if bounds.round.size == bounds.count else by_obstacle[bounds.round, :2]
        axial = np.sqrt(np.einsum("kcn,kcn->kn", xy, xy)) - bounds.radius
    excess = np.where(bounds.use_abs, np.abs(local), local) - bounds.ext
    bound = excess.reshape(bounds.count, 3, -1).max(axis=1)
    if bounds.round.size:
        bound[bounds.round] = np.maximum(bound[bounds.round], axial)
    return bound


def test_stacked_lower_bound_equals_the_gathered_formula():
    from dirigid_suite.geometry import Obstacle
    from dirigid_suite.geometry._groups import StackedBounds

    rng = np.random.default_rng(3)
    sizes = {"box": 3, "cylinder": 2, "capsule": 2, "sphere": 1, "halfspace": 0}
    for trial in range(300):
        obstacles = []
        for k in range(int(rng.integers(1, 5))):
            kind = str(rng.choice(list(sizes)))
            quat = rng.normal(size=4) if trial % 2 else np.array([1.0, 0.0, 0.0, 0.0])
            obstacles.append(Obstacle(f"o{k}", kind, tuple(rng.normal(size=3) * 0.3),
                                      tuple(rng.uniform(0.02, 0.3, sizes[kind])), tuple(quat / np.linalg.norm(quat))))
        bounds = StackedBounds(obstacles, float(rng.uniform(0.0, 0.01)), 1e-9)
        points = rng.normal(size=(int(rng.integers(1, 300)), 3)) * 0.4
        got, want = bounds.lower_bound(points)[0], _gathered_lower_bound(bounds, points)
        assert np.array_equal(got, want) and np.array_equal(np.signbit(got), np.signbit(want))



@pytest.mark.parametrize("domain,task", TASKS)
def test_stacked_cones_and_shared_caches_equal_the_sets_own(domain, task):
    # build_constraints stacks the cones' arrays once, and a relaxation keeps its parent's cached
    # rows where it did not change them: each equals what the set computes from its own fields,
    # and each cone's map is point_motion_map's.
    import dataclasses

    from controllers.motion import point_motion_map

    scene, observations = rollout_states(domain, task)
    cones = 0
    for obs in observations:
        obs = dict(obs, stretch_ratio=np.asarray(scene.gamma_s + 0.05))
        full = build_constraints(scene, obs, 0.023, 0.4, stretching=StretchRowParams())
        for k in full.cones:
            lever = obs["points"][k.point] - obs["gripper_pos"][k.gripper]
            ref = point_motion_map(lever)
            assert np.array_equal(k.motion_map, ref) and np.array_equal(np.signbit(k.motion_map), np.signbit(ref))
            assert np.array_equal(k.origin, obs["points"][k.point])
        cones += len(full.cones)
        for _, cons in full.relaxations():
            fresh = dataclasses.replace(cons)  # no cached arrays: built from the fields
            for mine, own in zip(cons.packed(), fresh.packed(), strict=True):
                assert mine.dtype == own.dtype and mine.shape == own.shape
                assert np.array_equal(mine, own) and np.array_equal(np.signbit(mine), np.signbit(own))
            assert all(np.array_equal(a, b) for a, b in zip(cons.linear_rows(), fresh.linear_rows(), strict=True))
    assert cones > 0
