"""The step set shared by the task's clipping and every controller (dirigid_suite.step_bound)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import minimize

from dirigid_suite.step_bound import StepBound

BOUND = StepBound(d_max=0.01, rotation_weight=0.05, max_rotation=0.03)


def _random_commands(rng, n=200):
    scale = np.r_[np.full(3, 0.02), np.full(3, 0.08)]
    return rng.normal(size=(n, 12)) * np.tile(scale, 2)


def test_weighted_norm_is_the_authors():
    dq = np.array([0.003, 0.004, 0.0, 0.0, 0.0, 0.1])
    assert BOUND.norms(dq)[0] == pytest.approx(np.sqrt(0.005**2 + (0.1 / 20) ** 2))


def test_clip_lands_in_the_set_and_keeps_what_is_inside():
    rng = np.random.default_rng(0)
    for dq in _random_commands(rng):
        clipped = BOUND.clip(dq)
        assert BOUND.contains(clipped, tol=1e-15)
        if BOUND.contains(dq, tol=0.0):
            np.testing.assert_array_equal(clipped, dq)


def test_project_is_the_nearest_point_in_the_weighted_metric():
    rng = np.random.default_rng(1)
    scale = np.tile(BOUND.scale, 2)
    for dq in _random_commands(rng, 40):
        x = BOUND.project(dq)
        assert BOUND.contains(x, tol=1e-12)
        cons = [{"type": "ineq", "fun": lambda z, g=g: BOUND.d_max**2 - np.sum((scale * z)[6 * g:6 * g + 6] ** 2)}
                for g in range(2)]
        cons += [{"type": "ineq", "fun": lambda z, g=g: BOUND.max_rotation**2 - np.sum(z[6 * g + 3:6 * g + 6] ** 2)}
                 for g in range(2)]
        ref = minimize(lambda z, dq=dq: np.sum((scale * (z - dq)) ** 2), np.zeros(12), constraints=cons,
                       method="SLSQP", options={"ftol": 1e-16, "maxiter": 500})
        assert np.sum((scale * (x - dq)) ** 2) <= ref.fun + 1e-12


def test_bad_bounds_are_refused():
    for bad in ({"d_max": 0.0}, {"d_max": 0.01, "rotation_weight": -1.0}, {"d_max": 0.01, "max_rotation": np.inf}):
        with pytest.raises(ValueError, match="must be positive and finite"):
            StepBound(**bad)
