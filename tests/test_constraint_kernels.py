"""The compiled constraint excesses (controllers/constraint_kernels.py) against the NumPy formulas they
replaced: the same numbers to rounding, the same feasibility answers and the same active names."""

from __future__ import annotations

import math

import numpy as np
import pytest
from rollout_states import rollout_states

from controllers.constraints import ConstraintSet, build_constraints
from controllers.stretching_rows import StretchRowParams

CASES = (("rope", "wrapping_cylinder", None), ("cloth", "passing_single_pole", None),
         ("rope", "wrapping_cylinder", "iiwa"))


def _numpy_margins(cons: ConstraintSet, dq: np.ndarray) -> np.ndarray:
    """The excesses as NumPy expressions: step norms and rotations, einsum, a matmul, one cone at a time."""
    c = np.asarray(dq, float).reshape(cons.num_grippers, 6)
    parts = [cons.step.margins(c), cons.collision_rhs - np.einsum("gk,gk->g", cons.collision_normal, c[:, :3])]
    rows, rhs = cons._extra
    parts.append(rhs - rows @ c.ravel())
    parts.append(np.array([k.cos_half * math.sqrt(v @ v) - k.axis @ v
                           for k in cons.cones for v in (k.motion_map @ c[k.gripper],)], float))
    return np.concatenate(parts)


def _numpy_active(cons: ConstraintSet, dq: np.ndarray, tol: float) -> list[str]:
    m = _numpy_margins(cons, dq)
    g, links = cons.num_grippers, len(cons.link_rhs)
    kinds = () if cons.stretch is None else cons.stretch.kind
    names = [f"step{i}" for i in range(g)] + [f"rotation{i}" for i in range(g)] + [f"collision{i}" for i in range(g)]
    names += [f"link{r}" for r in range(links)] + [f"{k}{r}" for r, k in enumerate(kinds)]
    names += [f"cone{k.gripper}{k.other}" for k in cons.cones]
    return [n for n, v in zip(names, m, strict=True) if v >= -tol]


@pytest.mark.parametrize("domain,task,gripper", CASES)
def test_margins_feasibility_and_active_names_match_the_numpy_formulas(domain, task, gripper):
    scene, observations = rollout_states(domain, task, gripper=gripper)
    rng = np.random.default_rng(7)
    checked = cones = rows = 0
    for obs in observations:
        obs = dict(obs, stretch_ratio=np.float64(scene.gamma_s + 0.03))  # cones on
        for params in (None, StretchRowParams()):
            cons = build_constraints(scene, obs, 0.023, 0.4, stretching=params)
            cones, rows = cones + len(cons.cones), rows + len(cons._extra[1])
            for _ in range(40):
                dq = rng.normal(size=6 * scene.num_grippers) * scene.d_max * rng.uniform(0.01, 1.5)
                ref = _numpy_margins(cons, dq)
                got = cons.margins(dq)
                np.testing.assert_allclose(got, ref, rtol=0, atol=1e-15)
                assert cons.feasible(dq) == bool(ref.max() <= 1e-9)
                assert np.array_equal(cons.violation(dq), np.maximum(got, 0.0))
                assert list(cons.active(dq, tol=1e-3)) == _numpy_active(cons, dq, 1e-3)
                checked += 1
            assert cons.feasible(np.zeros(6 * scene.num_grippers)) == bool(
                _numpy_margins(cons, np.zeros(6 * scene.num_grippers)).max() <= 1e-9)
    assert checked and cones and rows  # cones and rows were exercised


def test_a_nan_command_is_never_feasible_and_a_negative_tolerance_never_holds():
    scene, observations = rollout_states("rope", "wrapping_cylinder")
    cons = build_constraints(scene, observations[0], 0.023, 0.4, stretching=StretchRowParams())
    zero = np.zeros(6 * scene.num_grippers)
    assert cons.feasible(zero)
    bad = zero.copy()
    bad[4] = np.nan
    assert not cons.feasible(bad)
    assert not cons.feasible(zero, tol=-1.0)
