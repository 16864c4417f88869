"""Projection onto the exact feasible set (controllers/projection.py): the row shortcut gives the
set's nearest point, exactly where it answers, and never a worse one than the conic QP."""

from __future__ import annotations

import dataclasses

import numpy as np
from rollout_states import rollout_states

from controllers.conic import solve_qp
from controllers.constraints import build_constraints
from controllers.projection import _row_projection, project
from controllers.stretching_rows import StretchRowParams, StretchRows

PARAMS = StretchRowParams()


def _distance(cons, x, y):
    return float(np.linalg.norm(np.tile(cons.step.scale, cons.num_grippers) * (x - y)))


def _qp_projection(cons, y):
    metric = np.tile(cons.step.scale**2, cons.num_grippers)
    x, status = solve_qp(np.diag(metric), -metric * y, cons)
    assert status == "ok"
    return x


def test_one_row_asking_for_motion_is_projected_onto_in_closed_form():
    scene, observations = rollout_states("rope", "wrapping_cylinder")
    cons = build_constraints(scene, observations[2], 0.023, 0.4)
    n = 6 * scene.num_grippers
    row = np.zeros(n)
    row[0], row[4] = 1.0, 0.02  # x of the first gripper, and a little rotation about y
    need = 0.3 * scene.d_max
    cons = dataclasses.replace(cons, stretch=StretchRows(row[None], np.array([need]), ["path"]))
    x = project(np.zeros(n), cons)[0]
    # The nearest point of {a . x >= b} in the metric M is b M^-1 a / (a' M^-1 a) (plus the tightening).
    inv = 1.0 / np.tile(cons.step.scale**2, scene.num_grippers)
    expected = (need + 1e-9) / (row @ (inv * row)) * (inv * row)
    np.testing.assert_allclose(x, expected, rtol=1e-12, atol=1e-18)
    assert cons.feasible(x, tol=0.0) and _row_projection(np.zeros(n), cons) is not None
    assert _distance(cons, x, np.zeros(n)) <= _distance(cons, _qp_projection(cons, np.zeros(n)), np.zeros(n))


def _asking_sets(rng, trials: int, max_ask: int, ask_range: tuple, y_scale: float):
    """``(scene, cons, y)``: on the rope wrapping's and the pole's rollout states, stretched (the cones
    bind), sets where one to ``max_ask`` rows ask for motion (as a stretched path's does), each with
    a random point ``y`` up to ``y_scale`` step bounds away; ``trials`` per state."""
    for domain, task in (("rope", "wrapping_cylinder"), ("cloth", "passing_single_pole")):
        scene, observations = rollout_states(domain, task)
        for obs in observations[1:]:
            taut = dict(obs, stretch_ratio=np.float64(scene.gamma_s + 0.03))
            full = build_constraints(scene, taut, 0.023, 0.4, stretching=PARAMS)
            st = full.stretch
            for _ in range(trials):
                ask = rng.choice(len(st.rhs), size=rng.integers(1, min(max_ask, len(st.rhs)) + 1), replace=False)
                rhs = st.rhs.copy()
                rhs[ask] = rng.uniform(*ask_range, len(ask)) * scene.d_max * np.linalg.norm(st.rows[ask], axis=1)
                cons = dataclasses.replace(full, stretch=dataclasses.replace(st, rhs=rhs))
                yield scene, cons, rng.normal(size=6 * scene.num_grippers) * scene.d_max * rng.uniform(0.0, y_scale)


def test_the_row_shortcut_is_feasible_and_never_farther_than_the_conic_qp():
    used = 0
    for scene, cons, y in _asking_sets(np.random.default_rng(7), 6, 3, (0.05, 0.4), 0.3):
        x = _row_projection(y, cons)
        if x is None:
            continue
        used += 1
        assert cons.feasible(x, tol=1e-10)
        reference = _qp_projection(cons, y)
        assert _distance(cons, x, y) <= _distance(cons, reference, y) + 1e-12
        # The same point, to the QP's tolerance (in the metric: rotation counts w per rad).
        assert _distance(cons, x, reference) <= 1e-3 * scene.d_max
        np.testing.assert_array_equal(project(y, cons)[0], x)
    assert used >= 5  # the shortcut answered often enough to be tested


def test_no_motion_is_admitted_exactly_when_the_set_holds_it():
    scene, observations = rollout_states("rope", "wrapping_cylinder")
    rng = np.random.default_rng(4)
    seen = set()
    for obs in observations:
        for _ in range(6):
            o = dict(obs)
            o["stretch_ratio"] = np.float64(scene.gamma_s + rng.choice([-0.05, 0.03]))
            # Grippers inside or outside l_c (a collision row asking to back off, or not).
            o["gripper_obstacle_distance"] = 0.023 + rng.uniform(-0.004, 0.004, scene.num_grippers)
            cons = build_constraints(scene, o, 0.023, 0.4, stretching=PARAMS)
            zero = np.zeros(6 * scene.num_grippers)
            assert cons.admits_no_motion() == cons.feasible(zero)
            seen.add(cons.admits_no_motion())
    assert seen == {True, False}


def _numpy_row_projection(y, cons, tighten=1e-9, max_rows=4, max_active=3):
    """The row shortcut as NumPy calls (LAPACK's solve), the formula the compiled loop replaced."""
    import itertools

    a, b = cons.linear_rows()
    violated = np.flatnonzero(a @ y < b)
    if not 0 < len(violated) <= max_rows:
        return None
    inv_metric = 1.0 / np.tile(cons.step.scale**2, cons.num_grippers)
    for size in range(1, min(max_active, len(violated)) + 1):
        for subset in itertools.combinations(violated.tolist(), size):
            rows = a[list(subset)]
            scaled = rows * inv_metric
            try:
                lam = np.linalg.solve(rows @ scaled.T, b[list(subset)] + tighten - rows @ y)
            except np.linalg.LinAlgError:
                continue
            if (lam >= 0.0).all() and cons.feasible(y + scaled.T @ lam, tol=1e-10):
                return y + scaled.T @ lam
    return None


def test_the_compiled_row_shortcut_is_the_numpy_formula():
    # Random points against sets whose rows ask for motion (one to four violated): the same answer,
    # or none, as the NumPy formula, to rounding.
    answered = declined = 0
    for scene, cons, y in _asking_sets(np.random.default_rng(11), 12, 5, (0.02, 0.6), 0.5):
        mine, ref = _row_projection(y, cons), _numpy_row_projection(y, cons)
        assert (mine is None) == (ref is None)
        if ref is None:
            declined += 1
            continue
        answered += 1
        np.testing.assert_allclose(mine, ref, rtol=1e-12, atol=1e-15 * scene.d_max)
    assert answered >= 20 and declined >= 20
