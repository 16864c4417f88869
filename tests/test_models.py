"""Tests of the deformation models: directional rigidity and diminishing rigidity."""

from __future__ import annotations

import numpy as np
import pytest

from controllers.models import (
    DiminishingRigidity,
    DirectionalRigidity,
    GraspGeometry,
    clear_topology_cache,
    grasp_topology,
)
from controllers.models.grasp_geometry import DIRECTION_EPS

SPACING = 0.02
MODELS = (DirectionalRigidity(), DiminishingRigidity())


# --------------------------------------------------------------------------------------------------
# Test objects, from plain NumPy.


def straight_rope(n: int = 40, spacing: float = SPACING, origin=(0.0, 0.0, 1.0)):
    """Points along +x and their rest arc length ``|i - j| * spacing``."""
    idx = np.arange(n)
    points = np.asarray(origin) + idx[:, None] * np.array([spacing, 0.0, 0.0])
    return points, np.abs(idx[:, None] - idx[None, :]) * spacing


def flat_cloth(nx: int = 8, ny: int = 6, spacing: float = SPACING, origin=(0.0, 0.0, 1.0)):
    """Row-major (``iy * nx + ix``) grid in the plane z = origin z; rest metric = flat distances."""
    ix, iy = np.meshgrid(np.arange(nx), np.arange(ny))
    flat = np.stack([ix.ravel(), iy.ravel()], axis=1) * spacing
    points = np.asarray(origin) + np.column_stack([flat, np.zeros(len(flat))])
    return points, np.linalg.norm(flat[:, None] - flat[None], axis=-1)


def random_rotations(rng, count: int) -> np.ndarray:
    q, _ = np.linalg.qr(rng.normal(size=(count, 3, 3)))
    return q * np.sign(np.linalg.det(q))[:, None, None]


def rope_state(rng, n: int = 40, noise: float = 0.005):
    """A perturbed 40-point rope held at both ends by two vertices each."""
    points, rest = straight_rope(n)
    points = points + rng.normal(scale=noise, size=points.shape)
    grasped = [np.array([0, 1]), np.array([n - 2, n - 1])]
    pos = np.stack([points[g].mean(axis=0) + rng.normal(scale=0.003, size=3) for g in grasped])
    return points, rest, grasped, pos, random_rotations(rng, 2)


def cloth_state(rng, nx: int = 8, ny: int = 6, noise: float = 0.003):
    """A perturbed cloth held by two grippers on two corners (a 2x2 patch each)."""
    points, rest = flat_cloth(nx, ny)
    points = points + rng.normal(scale=noise, size=points.shape)
    grasped = [np.array([0, 1, nx, nx + 1]), np.array([nx - 2, nx - 1, 2 * nx - 2, 2 * nx - 1])]
    pos = np.stack([points[g].mean(axis=0) for g in grasped])
    return points, rest, grasped, pos, random_rotations(rng, 2)


def rigid_motion(points, pos, dq_g):
    """Small-angle rigid displacement of ``points`` (K, 3) with a gripper at ``pos``."""
    return dq_g[:3] + np.cross(dq_g[3:], points - pos)


@pytest.fixture
def rng():
    return np.random.default_rng(7)


# --------------------------------------------------------------------------------------------------
# Grasped points and the per-state quantities.


@pytest.mark.parametrize("make_state", [rope_state, cloth_state])
def test_grasped_points_move_rigidly_directional(rng, make_state):
    points, rest, grasped, pos, rot = make_state(rng)
    model = DirectionalRigidity()
    for _ in range(5):
        dq = rng.normal(scale=[0.01, 0.01, 0.01, 0.1, 0.1, 0.1] * 2)
        dp = model.predict(points, rest, grasped, pos, rot, dq)
        for g, idx in enumerate(grasped):
            expected = rigid_motion(points[idx], pos[g], dq[6 * g : 6 * g + 6])
            np.testing.assert_allclose(dp[idx], expected, rtol=0, atol=1e-15)


@pytest.mark.parametrize("make_state", [rope_state, cloth_state])
def test_grasped_points_move_rigidly_diminishing(rng, make_state):
    # The benchmark does not normalise across grippers: a held point is rigid with its gripper while
    # the other gripper holds still, and feels exp(-k_t rho) of the other gripper's motion otherwise.
    points, rest, grasped, pos, rot = make_state(rng)
    model = DiminishingRigidity()
    for g, idx in enumerate(grasped):
        dq = np.zeros(12)
        dq[6 * g : 6 * g + 6] = rng.normal(scale=[0.01, 0.01, 0.01, 0.1, 0.1, 0.1])
        dp = model.predict(points, rest, grasped, pos, rot, dq)
        np.testing.assert_allclose(dp[idx], rigid_motion(points[idx], pos[g], dq[6 * g :][:6]), atol=1e-15)
    dq = rng.normal(scale=0.01, size=12)
    dp = model.predict(points, rest, grasped, pos, rot, dq)
    state = model.prepare(points, rest, grasped, pos, rot)
    i = grasped[0][0]
    leak = state.w_t[i, 1] * dq[6:9] + state.w_r[i, 1] * np.cross(dq[9:12], points[i] - pos[1])
    np.testing.assert_allclose(dp[i], rigid_motion(points[i], pos[0], dq[:6]) + leak, atol=1e-15)


def test_single_gripper_diminishing_is_rigid_at_the_grasp(rng):
    points, rest = straight_rope()
    grasped, pos = [np.array([0, 1])], points[:2].mean(axis=0, keepdims=True)
    dq = rng.normal(scale=0.01, size=6)
    dp = DiminishingRigidity().predict(points, rest, grasped, pos, np.eye(3)[None], dq)
    np.testing.assert_allclose(dp[:2], rigid_motion(points[:2], pos[0], dq), atol=1e-15)


@pytest.mark.parametrize("make_state", [rope_state, cloth_state])
def test_theta_is_a_partition_of_unity(rng, make_state):
    state = DirectionalRigidity().prepare(*make_state(rng))
    assert state.theta.shape == state.rho.shape
    np.testing.assert_allclose(state.theta.sum(axis=1), 1.0, atol=1e-14)
    assert np.all((state.theta >= 0) & (state.theta <= 1))
    # The nearer gripper has the larger influence (Eq. 8, property 2).
    nearer = np.argmin(state.rho, axis=1)
    unequal = np.abs(state.rho[:, 0] - state.rho[:, 1]) > 1e-12
    assert unequal.sum() > 10
    assert np.all(state.theta[unequal, nearer[unequal]] > 0.5)


def test_point_held_by_two_grippers_splits_evenly(rng):
    points, rest = straight_rope(10)
    grasped = [np.array([0, 4]), np.array([4, 9])]
    pos = points[[0, 9]] + 0.001
    state = DirectionalRigidity().prepare(points, rest, grasped, pos, random_rotations(rng, 2))
    np.testing.assert_array_equal(state.theta[4], [0.5, 0.5])
    np.testing.assert_array_equal(state.theta[0], [1.0, 0.0])
    dq = rng.normal(scale=0.01, size=12)
    dp = state.predict(dq)
    expected = 0.5 * (rigid_motion(points[4], pos[0], dq[:6]) + rigid_motion(points[4], pos[1], dq[6:]))
    np.testing.assert_allclose(dp[4], expected, atol=1e-15)


def test_closest_index_and_rho(rng):
    points, rest, grasped, pos, rot = rope_state(rng)
    geometry = GraspGeometry.compute(points, rest, grasped, pos, rot)
    n = len(points)
    assert np.all(geometry.closest[:, 0] == np.where(np.arange(n) <= 1, np.arange(n), 1))
    assert np.all(geometry.closest[:, 1] == np.where(np.arange(n) >= n - 2, np.arange(n), n - 2))
    np.testing.assert_allclose(geometry.rho[:, 0], np.maximum(np.arange(n) - 1, 0) * SPACING)
    np.testing.assert_allclose(geometry.d, points[geometry.closest] - points[:, None, :])
    np.testing.assert_allclose(geometry.r, points[:, None, :] - pos[None])


def alpha_of(state, dx_per_gripper):
    dq = np.zeros((len(dx_per_gripper), 6 * state.theta.shape[1]))
    dq[:, :3] = dx_per_gripper
    return state.alpha(dq)[:, :, 0]


def test_alpha_range_and_direction(rng):
    points, rest = straight_rope()
    state = DirectionalRigidity().prepare(points, rest, [np.array([0])], points[:1], np.eye(3)[None])
    far = np.arange(1, 40)
    d_dir = np.array([-1.0, 0.0, 0.0])  # d_i0 points from every point back to the grasped end
    # Along d: exactly 1 at every distance.
    np.testing.assert_allclose(alpha_of(state, [0.01 * d_dir])[0], 1.0, rtol=0, atol=1e-15)
    # Rotating dx away from d lowers alpha, and it stays in (0, 1].
    angles = np.linspace(0.0, np.pi, 13)
    dxs = 0.01 * np.stack([-np.cos(angles), np.sin(angles), np.zeros_like(angles)], axis=1)
    alpha = alpha_of(state, dxs)
    assert np.all((alpha > 0) & (alpha <= 1))
    assert np.all(np.diff(alpha[:, far], axis=0) < 0)
    # At a fixed angle, alpha falls with rho (Eq. 8, property 3).
    assert np.all(np.diff(alpha[6, far]) < 0)
    # The formula, at one point.
    i, k_g = 20, 4.0
    np.testing.assert_allclose(alpha[4, i], np.exp(k_g * rest[i, 0] * (np.cos(angles[4]) - 1.0)))


def test_alpha_is_one_without_direction(rng):
    points, rest, grasped, pos, rot = rope_state(rng)
    points[5] = points[1]  # coincides with its closest held point: d_i0 = 0
    state = DirectionalRigidity().prepare(points, rest, grasped, pos, rot)
    dq = np.zeros((1, 12))
    dq[0, 6:9] = 1e-10  # below 1e-9: no direction, alpha = 1 for gripper 1
    dq[0, :3] = [0.0, 0.01, 0.0]
    alpha = state.alpha(dq)[0]
    np.testing.assert_array_equal(alpha[:, 1], 1.0)
    assert alpha[5, 0] == 1.0
    assert np.all(alpha[10:30, 0] < 1.0)


def test_beta_and_w_r(rng):
    points, rest = straight_rope()
    grasp = [np.array([0])]
    model = DirectionalRigidity()
    taut = model.prepare(points, rest, grasp, points[:1], np.eye(3)[None])
    np.testing.assert_allclose(taut.beta, 1.0, rtol=0, atol=1e-12)
    # Fold the rope in the middle: points past the fold are closer to the grasp than their arc length.
    folded = points.copy()
    folded[20:, 0] = 2 * folded[19, 0] - folded[20:, 0]
    folded[20:, 2] += 0.01
    slack = model.prepare(folded, rest, grasp, points[:1], np.eye(3)[None])
    assert np.all((slack.beta >= 0) & (slack.beta <= 1))
    assert np.all(slack.beta[25:, 0] < 0.5)
    ratio = np.linalg.norm(folded[30] - folded[0]) / rest[30, 0]
    np.testing.assert_allclose(slack.beta[30, 0], ratio**model.k_D)
    # Stretched beyond the rest length, beta is clipped at 1.
    stretched = model.prepare(points * [1.2, 1, 1], rest, grasp, points[:1] * 1.2, np.eye(3)[None])
    np.testing.assert_array_equal(stretched.beta, 1.0)
    # w_r: in (0, 1], 1 at the grasp, decreasing with rho.
    w_r = taut.w_r[:, 0]
    assert w_r[0] == 1.0 and np.all((w_r > 0) & (w_r <= 1)) and np.all(np.diff(w_r) < 0)
    np.testing.assert_allclose(w_r, np.exp(-model.k_r * rest[:, 0]))


@pytest.mark.parametrize("make_state", [rope_state, cloth_state])
def test_state_factors_are_the_numpy_formulas_bit_for_bit(rng, make_state):
    """The compiled state factors (element-wise arithmetic only) are the NumPy expressions they
    replaced, bit for bit: the controllers' residual parameters are built from them."""
    model = DirectionalRigidity(k_g=3.0, k_D=7.0, k_r=15.0)
    state = model.prepare(*make_state(rng))
    geo, topo = state.geometry, state.geometry.topology
    num_p, num_g = geo.d_norm.shape
    ratio = geo.d_norm * topo.inv_rho
    ratio += topo.rigid_f
    beta = np.minimum(ratio, 1.0) ** 7.0
    defined = geo.d_norm >= DIRECTION_EPS
    d_unit = geo.d * (1.0 / np.where(defined, geo.d_norm, np.inf)).reshape(num_p, num_g, 1)
    lever = np.repeat(topo.theta_decay(15.0), 3, axis=1) * geo.r.reshape(num_p, 3 * num_g)
    np.testing.assert_array_equal(state.beta, beta)
    np.testing.assert_array_equal(state.d_unit, d_unit)
    np.testing.assert_array_equal(state.alpha_gain, defined * topo.scaled_rho(3.0))
    np.testing.assert_array_equal(state._trans_gain, topo.theta * beta)
    np.testing.assert_array_equal(state._lever.reshape(num_p, 3 * num_g), lever)


# --------------------------------------------------------------------------------------------------
# Directional behaviour: the point of the paper.


def test_taut_rope_pulled_along_axis_moves_rigidly_and_pushed_is_attenuated():
    points, rest = straight_rope()
    grasp, pos, rot = [np.array([0])], points[:1].copy(), np.eye(3)[None]
    pull = np.array([-0.01, 0.0, 0.0, 0.0, 0.0, 0.0])  # away from the rope, which extends along +x
    directional = DirectionalRigidity()
    dp_pull = directional.predict(points, rest, grasp, pos, rot, pull)
    np.testing.assert_allclose(dp_pull, np.broadcast_to(pull[:3], dp_pull.shape), rtol=0, atol=1e-12)
    dp_push = directional.predict(points, rest, grasp, pos, rot, -pull)
    far = rest[:, 0] >= 0.4
    assert np.all(np.linalg.norm(dp_push[far], axis=1) < 0.05 * 0.01)
    # The benchmark cannot tell the two apart.
    benchmark = DiminishingRigidity()
    mag_pull = np.linalg.norm(benchmark.predict(points, rest, grasp, pos, rot, pull), axis=1)
    mag_push = np.linalg.norm(benchmark.predict(points, rest, grasp, pos, rot, -pull), axis=1)
    np.testing.assert_allclose(mag_pull, mag_push, rtol=1e-14)
    assert mag_pull[-1] < 0.01 * 0.01  # and it attenuates the pull, which is wrong for a taut rope


def test_directional_formula_at_one_point(rng):
    points, rest, grasped, pos, rot = rope_state(rng)
    model = DirectionalRigidity(k_g=3.0, k_D=7.0, k_r=15.0)
    dq = rng.normal(scale=0.01, size=12)
    dp = model.predict(points, rest, grasped, pos, rot, dq)
    i = 13
    rho = np.array([rest[i, 1], rest[i, grasped[1][0]]])
    c = np.array([1, grasped[1][0]])
    x = rho.min() / rho
    theta = x / x.sum()
    expected = np.zeros(3)
    for g in range(2):
        d = points[c[g]] - points[i]
        dx, dth = dq[6 * g : 6 * g + 3], dq[6 * g + 3 : 6 * g + 6]
        cos = d @ dx / np.linalg.norm(d) / np.linalg.norm(dx)
        alpha = np.exp(3.0 * rho[g] * (cos - 1.0))
        beta = min(1.0, np.linalg.norm(d) / rho[g]) ** 7.0
        w_r = np.exp(-15.0 * rho[g])
        expected += theta[g] * (alpha * beta * dx + w_r * np.cross(dth, points[i] - pos[g]))
    np.testing.assert_allclose(dp[i], expected, rtol=1e-12, atol=1e-16)


def test_directional_is_nonlinear_in_dq(rng):
    state = DirectionalRigidity().prepare(*rope_state(rng))
    dq = np.array([0.01, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0.0])
    assert not np.allclose(state.predict(-dq), -state.predict(dq))


# --------------------------------------------------------------------------------------------------
# Diminishing rigidity: linear, with a Jacobian.


@pytest.mark.parametrize("make_state", [rope_state, cloth_state])
def test_diminishing_jacobian_matches_finite_differences(rng, make_state):
    args = make_state(rng)
    model = DiminishingRigidity.cloth()
    jac = model.jacobian(*args)
    num_p, num_g = len(args[0]), len(args[2])
    assert jac.shape == (3 * num_p, 6 * num_g)
    dq0, h = rng.normal(scale=0.01, size=6 * num_g), 1e-6
    fd = np.empty_like(jac)
    for k in range(6 * num_g):
        e = np.zeros(6 * num_g)
        e[k] = h
        fd[:, k] = (model.predict(*args, dq0 + e) - model.predict(*args, dq0 - e)).ravel() / (2 * h)
    np.testing.assert_allclose(jac, fd, rtol=1e-7, atol=1e-10)


def test_diminishing_is_linear_and_matches_its_formula(rng):
    args = rope_state(rng)
    model = DiminishingRigidity()
    u, v = rng.normal(scale=0.01, size=(2, 12))
    a, b = 0.7, -1.9
    np.testing.assert_allclose(
        model.predict(*args, a * u + b * v),
        a * model.predict(*args, u) + b * model.predict(*args, v),
        rtol=1e-12,
        atol=1e-16,
    )
    points, rest, _, pos, _ = args
    i, rho = 17, np.array([rest[17, 1], rest[17, 38]])
    expected = sum(
        np.exp(-9 * rho[g]) * u[6 * g : 6 * g + 3]
        + np.exp(-13 * rho[g]) * np.cross(u[6 * g + 3 : 6 * g + 6], points[i] - pos[g])
        for g in range(2)
    )
    prediction = DiminishingRigidity(k_t=9.0, k_r=13.0).predict(*args, u)
    np.testing.assert_allclose(prediction[i], expected, rtol=1e-12)


def test_diminishing_defaults():
    assert (DiminishingRigidity.rope().k_t, DiminishingRigidity.rope().k_r) == (10.0, 10.0)
    assert (DiminishingRigidity.cloth().k_t, DiminishingRigidity.cloth().k_r) == (14.0, 14.0)
    assert DiminishingRigidity.for_object("cloth") == DiminishingRigidity(14.0, 14.0)
    assert DirectionalRigidity() == DirectionalRigidity(k_g=4.0, k_D=10.0, k_r=20.0)
    with pytest.raises(ValueError):
        DiminishingRigidity.for_object("jelly")


# --------------------------------------------------------------------------------------------------
# Batches, zero commands, symmetry.


@pytest.mark.parametrize("model", MODELS, ids=lambda m: type(m).__name__)
@pytest.mark.parametrize("make_state", [rope_state, cloth_state])
def test_predict_batch_equals_predict(rng, model, make_state):
    args = make_state(rng)
    dqs = rng.normal(scale=0.01, size=(9, 12))
    dqs[3, :3] = 0.0  # a gripper that does not translate
    batch = model.predict_batch(*args, dqs)
    assert batch.shape == (9, len(args[0]), 3)
    for n, dq in enumerate(dqs):
        np.testing.assert_allclose(batch[n], model.predict(*args, dq), rtol=1e-13, atol=1e-17)
    state = model.prepare(*args)
    np.testing.assert_allclose(state.predict_batch(dqs), batch, rtol=1e-13, atol=1e-17)
    assert state.predict_batch(np.zeros((0, 12))).shape == (0, len(args[0]), 3)


@pytest.mark.parametrize("make_state", [rope_state, cloth_state])
def test_predict_points_is_the_batch_at_those_points(rng, make_state):
    """The scoring's shortcut: only the points asked for (any order, repeats, negative indices), the
    same numbers as the whole batch unprojected."""
    args = make_state(rng)
    state = DirectionalRigidity().prepare(*args)
    dqs = rng.normal(scale=0.01, size=(5, 12))
    dqs[2, 6:9] = 0.0
    index = np.array([7, 0, 7, -1, 3])
    np.testing.assert_array_equal(state.predict_points(dqs, index), state.predict_batch(dqs, project=False)[:, index])
    assert state.predict_points(dqs, np.zeros(0, int)).shape == (5, 0, 3)
    with pytest.raises(IndexError):
        state.predict_points(dqs, np.array([len(args[0])]))
    with pytest.raises(ValueError, match="integer"):
        state.predict_points(dqs, np.array([0.5]))


@pytest.mark.parametrize("model", MODELS, ids=lambda m: type(m).__name__)
def test_zero_command_gives_zero_motion(rng, model):
    dp = model.predict(*rope_state(rng), np.zeros(12))
    np.testing.assert_array_equal(dp, 0.0)


@pytest.mark.parametrize("model", MODELS, ids=lambda m: type(m).__name__)
@pytest.mark.parametrize("make_state", [rope_state, cloth_state])
def test_permuting_points_permutes_predictions(rng, model, make_state):
    points, rest, grasped, pos, rot = make_state(rng)
    perm = rng.permutation(len(points))
    inv = np.argsort(perm)  # new index of old point j is inv[j]
    dqs = rng.normal(scale=0.01, size=(4, 12))
    before = model.predict_batch(points, rest, grasped, pos, rot, dqs)
    after = model.predict_batch(
        points[perm], rest[np.ix_(perm, perm)], [inv[g] for g in grasped], pos, rot, dqs
    )
    np.testing.assert_allclose(after, before[:, perm], rtol=1e-12, atol=1e-17)


def test_topology_is_cached_by_identity(rng):
    points, rest, grasped, pos, rot = rope_state(rng)
    assert grasp_topology(rest, grasped) is grasp_topology(rest, [g.copy() for g in grasped])
    assert grasp_topology(rest.copy(), grasped) is not grasp_topology(rest, grasped)
    assert grasp_topology(rest, [grasped[0]]) is not grasp_topology(rest, grasped)
    # A rest metric edited in place is seen after clearing the cache.
    model, dq = DirectionalRigidity(), rng.normal(scale=0.01, size=12)
    before = model.predict(points, rest, grasped, pos, rot, dq)
    rest *= 2.0
    clear_topology_cache()
    after = model.predict(points, rest, grasped, pos, rot, dq)
    assert not np.allclose(before, after)
    np.testing.assert_allclose(after, model.predict(points, rest.copy(), grasped, pos, rot, dq))


def test_state_does_not_alias_inputs(rng):
    points, rest, grasped, pos, rot = rope_state(rng)
    state = DirectionalRigidity().prepare(points, rest, grasped, pos, rot)
    dq = rng.normal(scale=0.01, size=12)
    before = state.predict(dq)
    points += 1.0
    pos += 1.0
    np.testing.assert_array_equal(state.predict(dq), before)
    with pytest.raises(ValueError):
        state.theta[0, 0] = 0.5  # shared by every state of the scene


# --------------------------------------------------------------------------------------------------
# Bad inputs.


def _bad_inputs():
    points, rest = straight_rope(10)
    good = dict(
        points=points,
        rest_geodesic=rest,
        grasped=[np.array([0]), np.array([9])],
        gripper_pos=points[[0, 9]],
        gripper_rot=np.stack([np.eye(3)] * 2),
        dq=np.zeros(12),
    )
    asym = rest.copy()
    asym[0, 1] += 0.01
    nan_points = points.copy()
    nan_points[3, 1] = np.nan
    inf_rest = rest.copy()
    inf_rest[2, 5] = inf_rest[5, 2] = np.inf
    cases = {
        "points shape": dict(points=points[:, :2]),
        "points count": dict(points=points[:9]),
        "points nan": dict(points=nan_points),
        "rest not square": dict(rest_geodesic=rest[:, :9]),
        "rest wrong size": dict(rest_geodesic=rest[:9, :9]),
        "rest asymmetric": dict(rest_geodesic=asym),
        "rest inf": dict(rest_geodesic=inf_rest),
        "rest negative": dict(rest_geodesic=-rest),
        "grasp empty": dict(grasped=[np.array([0]), np.array([], dtype=int)]),
        "grasp none": dict(grasped=[], gripper_pos=np.zeros((0, 3)), gripper_rot=np.zeros((0, 3, 3)), dq=[]),
        "grasp out of range": dict(grasped=[np.array([0]), np.array([10])]),
        "grasp negative": dict(grasped=[np.array([-1]), np.array([9])]),
        "grasp float": dict(grasped=[np.array([0.0]), np.array([9.0])]),
        "grasp flat array": dict(grasped=np.array([0, 9])),
        "gripper_pos shape": dict(gripper_pos=points[[0]]),
        "gripper_pos inf": dict(gripper_pos=np.array([[0, 0, np.inf], [0, 0, 0]])),
        "gripper_rot shape": dict(gripper_rot=np.eye(3)),
        "gripper_rot nan": dict(gripper_rot=np.full((2, 3, 3), np.nan)),
        "dq shape": dict(dq=np.zeros(6)),
        "dq nan": dict(dq=np.r_[np.nan, np.zeros(11)]),
        "dq 2d": dict(dq=np.zeros((1, 12))),
    }
    return good, cases


_GOOD, _BAD = _bad_inputs()


@pytest.mark.parametrize("model", MODELS, ids=lambda m: type(m).__name__)
@pytest.mark.parametrize("case", sorted(_BAD))
def test_bad_inputs_raise(model, case):
    clear_topology_cache()
    kwargs = {**_GOOD, **_BAD[case]}
    with pytest.raises(ValueError):
        model.predict(**kwargs)


@pytest.mark.parametrize("model", MODELS, ids=lambda m: type(m).__name__)
def test_bad_batches_raise(model):
    g = {k: v for k, v in _GOOD.items() if k != "dq"}
    state = model.prepare(**g)
    for dqs in (np.zeros(12), np.zeros((3, 6)), np.full((2, 12), np.inf)):
        with pytest.raises(ValueError):
            model.predict_batch(**g, dqs=dqs)
        with pytest.raises(ValueError):
            state.predict_batch(dqs)


def test_shape_errors_name_expected_shapes():
    with pytest.raises(ValueError, match=r"\(P, 3\) = \(10, 3\)"):
        DirectionalRigidity().predict(**{**_GOOD, "points": np.zeros((4, 3))})
    with pytest.raises(ValueError, match=r"\(6G,\) = \(12,\)"):
        DirectionalRigidity().predict(**{**_GOOD, "dq": np.zeros(7)})
    with pytest.raises(ValueError, match=r"\(G, 3\) = \(2, 3\)"):
        DiminishingRigidity().predict(**{**_GOOD, "gripper_pos": np.zeros(3)})


@pytest.mark.parametrize(
    "make",
    [
        lambda: DirectionalRigidity(k_g=-1.0),
        lambda: DirectionalRigidity(k_D=-0.1),
        lambda: DirectionalRigidity(k_r=np.nan),
        lambda: DiminishingRigidity(k_t=-2.0),
        lambda: DiminishingRigidity(k_r=np.inf),
        lambda: DiminishingRigidity(k_t="stiff"),
    ],
)
def test_bad_parameters_raise(make):
    with pytest.raises(ValueError):
        make()


# --------------------------------------------------------------------------------------------------
# Obstacle projection (Eq. 9), directional rigidity only.

TABLE_Z, RADIUS = 0.7, 0.01
SURFACE_Z = TABLE_Z + RADIUS  # the table as the rope's centre line sees it
BOX_FACE_X = 0.3 - 0.1 - RADIUS  # the box's -x face, inflated


def obstacle_set():
    # Imported here so that only the obstacle tests depend on the task suite.
    from dirigid_suite.geometry import Obstacle, ObstacleSet

    c, s = np.cos(np.pi / 12), np.sin(np.pi / 12)  # the cylinder leans 30 degrees about x
    obstacles = [
        Obstacle("table", "halfspace", (0.0, 0.0, TABLE_Z)),
        Obstacle("box", "box", (0.3, 0.0, 0.9), (0.1, 0.1, 0.2)),
        Obstacle("cylinder", "cylinder", (-0.2, 0.1, 0.95), (0.05, 0.25), quat=(c, s, 0.0, 0.0)),
    ]
    return ObstacleSet(obstacles, inflate=RADIUS)


def rope_among_obstacles(rng, obstacles, n: int = 40):
    """Rope points scattered near the obstacles, outside them; a few lie on the table (contact)."""
    points = np.empty((0, 3))
    while len(points) < n:
        cand = rng.uniform([-0.35, -0.15, SURFACE_Z], [0.45, 0.25, 0.9], size=(4 * n, 3))
        cand[: n // 4, 2] = SURFACE_Z  # in contact with the table
        cand = cand[obstacles.signed_distance(cand)[0] >= 0.0]
        points = np.concatenate([points, cand])[:n]
    _, rest = straight_rope(n)
    grasped = [np.array([0, 1]), np.array([n - 2, n - 1])]
    pos = np.stack([points[g].mean(axis=0) for g in grasped])
    return points, rest, grasped, pos, random_rotations(rng, 2)


def big_commands(rng, count):
    return rng.normal(scale=[0.05, 0.05, 0.05, 0.5, 0.5, 0.5] * 2, size=(count, 12))


def test_no_prediction_ends_inside_an_obstacle(rng):
    obstacles = obstacle_set()
    args = rope_among_obstacles(rng, obstacles)
    model = DirectionalRigidity()
    state = model.prepare(*args, obstacles=obstacles)
    points = args[0]
    dqs = big_commands(rng, 300)
    free = state.predict_batch(dqs, project=False)
    projected = state.predict_batch(dqs)
    free_sd = obstacles.signed_distance((points + free).reshape(-1, 3))[0]
    assert np.mean(free_sd < 0) > 0.1  # without Eq. 9 many predictions end inside
    end_sd = obstacles.signed_distance((points + projected).reshape(-1, 3))[0]
    assert end_sd.min() >= -1e-9
    # Predictions that never touched an obstacle are left alone.
    lam, _, _ = obstacles.segment_entry(
        np.broadcast_to(points, free.shape).reshape(-1, 3), (points + free).reshape(-1, 3)
    )
    untouched = ~np.isfinite(lam)
    np.testing.assert_array_equal(projected.reshape(-1, 3)[untouched], free.reshape(-1, 3)[untouched])
    # And the no-obstacle model agrees with project=False.
    np.testing.assert_allclose(model.predict_batch(*args, dqs), free, rtol=0, atol=0)


def test_projection_matches_eq9_on_a_plane():
    obstacles = obstacle_set()
    from controllers.models import project_onto_obstacles

    points = np.array(
        [
            [0.0, 0.0, SURFACE_Z + 0.04],  # above the table, entering it halfway
            [0.0, 0.3, SURFACE_Z],  # in contact, pushed into the table
            [0.1, 0.3, SURFACE_Z],  # in contact, lifted off
            [-0.1, 0.3, SURFACE_Z - 0.003],  # penetrating, pushed further in
            [0.0, -0.3, SURFACE_Z + 0.05],  # free motion, far from everything
        ]
    )
    dps = np.array(
        [[0.03, 0.01, -0.08], [0.02, 0.0, -0.01], [0.02, 0.0, 0.01], [0.0, 0.02, -0.01], [0.01, 0.02, -0.01]]
    )
    out = project_onto_obstacles(points, dps, obstacles)
    expected = np.array(
        [[0.03, 0.01, -0.04], [0.02, 0.0, 0.0], [0.02, 0.0, 0.01], [0.0, 0.02, 0.0], [0.01, 0.02, -0.01]]
    )
    np.testing.assert_allclose(out, expected, rtol=0, atol=1e-12)


def test_projection_on_a_curved_surface_uses_the_entry_normal(rng):
    obstacles = obstacle_set()
    from controllers.models import project_onto_obstacles

    # Points beside the leaning cylinder, moving toward its axis.
    axis_point = np.array([-0.2, 0.1, 0.95])
    starts = axis_point + np.array([0.1, 0.0, 0.0]) + rng.normal(scale=0.01, size=(50, 3))
    dps = (axis_point - starts) * 1.5 + rng.normal(scale=0.01, size=(50, 3))
    lam, n, _ = obstacles.segment_entry(starts, starts + dps)
    entering = lam < 1
    assert entering.sum() > 40
    out = project_onto_obstacles(starts, dps, obstacles)
    sd = obstacles.signed_distance(starts + out)[0]
    assert sd.min() >= -1e-9
    tangential = dps - np.einsum("ij,ij->i", dps, n)[:, None] * n
    eq9 = lam[:, None] * dps + (1 - lam[:, None]) * tangential
    # Where the slide along the tangent plane enters nothing else, the result is Eq. 9 exactly.
    np.testing.assert_allclose(out[entering], eq9[entering], rtol=0, atol=1e-12)


def test_sliding_along_the_table_then_along_the_box():
    obstacles = obstacle_set()
    from controllers.models import project_onto_obstacles

    # In contact with the table, above it, and 3 mm into it: each is pushed down and toward the box,
    # slides along the table to the box's -x face, then along that face in y.
    points = np.array([[0.15, 0.0, SURFACE_Z], [0.15, 0.0, SURFACE_Z + 0.02], [0.15, 0.0, SURFACE_Z - 0.003]])
    dps = np.array([[0.1, 0.05, -0.01], [0.1, 0.05, -0.04], [0.1, 0.05, -0.01]])
    out = project_onto_obstacles(points, dps, obstacles)
    to_face = BOX_FACE_X - 0.15
    expected = [[to_face, 0.05, 0.0], [to_face, 0.05, -0.02], [to_face, 0.05, 0.0]]
    np.testing.assert_allclose(out, expected, rtol=0, atol=1e-9)
    assert obstacles.signed_distance(points[:2] + out[:2])[0].min() >= -1e-9


@pytest.mark.parametrize("model", MODELS, ids=lambda m: type(m).__name__)
def test_predict_batch_equals_predict_with_obstacles(rng, model):
    obstacles = obstacle_set()
    args = rope_among_obstacles(rng, obstacles)
    dqs = big_commands(rng, 12)
    batch = model.predict_batch(*args, dqs, obstacles=obstacles)
    for n, dq in enumerate(dqs):
        np.testing.assert_allclose(
            batch[n], model.predict(*args, dq, obstacles=obstacles), rtol=1e-13, atol=1e-15
        )


def test_benchmark_ignores_obstacles(rng):
    obstacles = obstacle_set()
    args = rope_among_obstacles(rng, obstacles)
    dqs = big_commands(rng, 5)
    model = DiminishingRigidity()
    np.testing.assert_array_equal(
        model.predict_batch(*args, dqs, obstacles=obstacles), model.predict_batch(*args, dqs)
    )


def test_state_project_and_obstacle_type(rng):
    obstacles = obstacle_set()
    args = rope_among_obstacles(rng, obstacles)
    model = DirectionalRigidity()
    dqs = big_commands(rng, 6)
    state = model.prepare(*args, obstacles=obstacles)
    free = state.predict_batch(dqs, project=False)
    np.testing.assert_array_equal(state.project(free), state.predict_batch(dqs))
    np.testing.assert_allclose(state.project(free[2]), state.predict(dqs[2]), rtol=1e-13, atol=1e-16)
    np.testing.assert_array_equal(model.prepare(*args).project(free), free)
    with pytest.raises(ValueError):
        state.project(free[:, :5])
    with pytest.raises(TypeError):
        model.prepare(*args, obstacles=list(obstacles.obstacles))


def test_diminishing_jacobian_matches_its_definition_point_by_point(rng):
    """J built independently: block (i, g) = [exp(-k_t rho) I, -exp(-k_r rho) [p_i - x_g]x]."""
    points, rho, grasped, pos, rot = rope_state(rng)
    model = DiminishingRigidity(k_t=7.0, k_r=12.0)
    jac = model.jacobian(points, rho, grasped, pos, rot)
    expected = np.zeros((3 * len(points), 6 * len(grasped)))
    for i, p in enumerate(points):
        for g, held in enumerate(grasped):
            rho_ig = rho[i, held].min()
            r = p - pos[g]
            skew = np.array([[0.0, -r[2], r[1]], [r[2], 0.0, -r[0]], [-r[1], r[0], 0.0]])
            expected[3 * i : 3 * i + 3, 6 * g : 6 * g + 3] = np.exp(-7.0 * rho_ig) * np.eye(3)
            expected[3 * i : 3 * i + 3, 6 * g + 3 : 6 * g + 6] = -np.exp(-12.0 * rho_ig) * skew
    np.testing.assert_allclose(jac, expected, atol=1e-14)


# --------------------------------------------------------------------------------------------------
# Distances shared with the caller (constraints, scoring): the same predictions.


def test_shared_distances_give_identical_predictions(rng):
    obstacles = obstacle_set()
    args = rope_among_obstacles(rng, obstacles)
    model = DirectionalRigidity()
    dqs = big_commands(rng, 20)
    own = model.prepare(*args, obstacles=obstacles)
    distances = obstacles.distances(args[0])
    distances.nearest()  # as a caller that needs the nearest obstacle would, first
    shared = model.prepare(*args, obstacles=obstacles, distances=distances)
    assert shared.distances is distances and own.distances is not None
    np.testing.assert_array_equal(shared.predict_batch(dqs), own.predict_batch(dqs))
    for dq in dqs[:5]:
        np.testing.assert_array_equal(shared.predict(dq), own.predict(dq))
        np.testing.assert_array_equal(model.predict(*args, dq, distances=distances), own.predict(dq))
    # The obstacle set may come with the distances alone.
    alone = model.prepare(*args, distances=distances)
    assert alone.obstacles is obstacles
    np.testing.assert_array_equal(alone.predict_batch(dqs), own.predict_batch(dqs))
    np.testing.assert_array_equal(model.predict_batch(*args, dqs, distances=distances), own.predict_batch(dqs))
    # The state's distances are the set's answers at its points.
    np.testing.assert_array_equal(own.distances.dist, obstacles.signed_distance(args[0])[0])
    assert model.prepare(*args).distances is None


def test_projection_with_shared_distances(rng):
    from controllers.models import project_onto_obstacles

    obstacles = obstacle_set()
    args = rope_among_obstacles(rng, obstacles)
    points = args[0]
    free = DirectionalRigidity().prepare(*args).predict_batch(big_commands(rng, 10))
    distances = obstacles.distances(points)
    projected = project_onto_obstacles(points, free, obstacles)
    np.testing.assert_array_equal(project_onto_obstacles(points, free, obstacles, distances), projected)
    # Only the weighted points of an objective: the distances of a subset.
    active = np.arange(0, len(points), 2)
    np.testing.assert_array_equal(
        project_onto_obstacles(points[active], free[:, active], obstacles, distances.take(active)),
        project_onto_obstacles(points[active], free[:, active], obstacles),
    )
    with pytest.raises(ValueError, match="other points"):
        project_onto_obstacles(points + 0.001, free, obstacles, distances)
    with pytest.raises(ValueError, match="another obstacle set"):
        project_onto_obstacles(points, free, obstacles.inflated(0.0), distances)


def test_shared_distances_must_match_the_state(rng):
    obstacles = obstacle_set()
    args = rope_among_obstacles(rng, obstacles)
    model = DirectionalRigidity()
    with pytest.raises(ValueError, match="other points"):
        model.prepare(*args, obstacles=obstacles, distances=obstacles.distances(args[0][::-1]))
    with pytest.raises(ValueError, match="another obstacle set"):
        model.prepare(*args, obstacles=obstacles.inflated(0.0), distances=obstacles.distances(args[0]))
    with pytest.raises(TypeError):
        model.prepare(*args, obstacles=obstacles, distances=obstacles.signed_distance(args[0]))
    # The one-command path checks the same, and equal numbers in other bytes (-0.0) still match.
    dq = big_commands(rng, 1)[0]
    with pytest.raises(ValueError, match="other points"):
        model.predict(*args, dq, distances=obstacles.distances(args[0][::-1]))
    points = args[0].copy()
    points[0, 0] = 0.0
    negated = points.copy()
    negated[0, 0] = -0.0
    moved = (points, *args[1:])
    np.testing.assert_array_equal(model.predict(*moved, dq, distances=obstacles.distances(negated)),
                                  model.prepare(*moved, obstacles=obstacles).predict(dq))


def test_one_prediction_is_the_prepared_state_s_bit_for_bit(rng):
    obstacles = obstacle_set()
    args = rope_among_obstacles(rng, obstacles)
    for model in (DirectionalRigidity(), DirectionalRigidity(k_g=7.0, k_D=3.0, k_r=11.0)):
        for dq in big_commands(rng, 5):
            for kwargs in ({}, {"obstacles": obstacles}, {"distances": obstacles.distances(args[0])}):
                np.testing.assert_array_equal(model.predict(*args, dq, **kwargs),
                                              model.prepare(*args, **kwargs).predict(dq))


@pytest.mark.parametrize("touching", [5, 40])
def test_projection_of_a_few_or_many_points_in_contact(rng, touching):
    """Eq. 9 from points just inside the table, pushed in or lifted off, the rest far away: the same
    as the set's own entry queries give (few touched points are queried apart, many all at once)."""
    from controllers.models import project_onto_obstacles

    obstacles = obstacle_set()
    points = np.column_stack([rng.uniform(-0.1, 0.1, 40), rng.uniform(-0.1, 0.1, 40), np.full(40, 2.0)])
    points[:touching, 2] = SURFACE_Z - 1e-4
    dps = rng.normal(scale=0.01, size=points.shape)
    out = project_onto_obstacles(points, dps, obstacles)
    lam, n, _ = obstacles.segment_entry(points, points + dps)
    inward = (lam < 1) & (np.einsum("ij,ij->i", n, dps) < 0)
    assert 0 < inward.sum() < touching or touching == 5
    tangential = dps - np.einsum("ij,ij->i", dps, n)[:, None] * n
    np.testing.assert_allclose(out[inward], tangential[inward], rtol=0, atol=1e-15)
    np.testing.assert_array_equal(out[~inward], dps[~inward])


def test_contact_predictions_agree_with_the_sets_own_entry(rng):
    """Points resting on the table (inside by a hair, on, or just above it): the single-command path
    that skips the exact entry where the motion leaves the surface gives Eq. 9 as the set computes it."""
    obstacles = obstacle_set()
    args = list(rope_among_obstacles(rng, obstacles))
    points = args[0].copy()
    points[:, 2] = SURFACE_Z + rng.choice([-1e-4, 0.0, 1e-4], size=len(points))
    points[:, 0] = rng.uniform(-0.1, 0.1, len(points))  # clear of the box and the cylinder
    args[0] = points
    state = DirectionalRigidity().prepare(*args, obstacles=obstacles)
    for dq in big_commands(rng, 20):
        free = state.predict(dq, project=False)
        lam, n, _ = obstacles.segment_entry(points, points + free)
        inward = np.einsum("ij,ij->i", n, free) < -1e-9 * np.linalg.norm(free, axis=1)
        moved = state.predict(dq)
        untouched = ~((lam < 1) & inward)
        np.testing.assert_array_equal(moved[untouched], free[untouched])
        # Projected points end on the surface, or (those already in it) no deeper than they started.
        start = np.minimum(obstacles.signed_distance(points)[0], 0.0)
        end = obstacles.signed_distance(points + moved)[0]
        assert np.all(end[~untouched] >= start[~untouched] - 1e-9)
