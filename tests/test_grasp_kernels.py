"""The compiled grasp geometry (controllers/models/grasp_kernels.py) gives the numbers of the NumPy
formulas it replaced, bit for bit, whatever form the inputs come in; bad inputs keep their errors."""

from __future__ import annotations

import numpy as np
import pytest

from controllers.models.grasp_geometry import GraspGeometry, grasp_topology
from dirigid_suite.metrics import rest_geodesic


def _rope(num_p: int):
    rest = np.stack([np.linspace(0.0, 0.5, num_p), np.zeros(num_p), np.zeros(num_p)], axis=1)
    grasped = (np.array([0, 1]), np.array([num_p - 2, num_p - 1]))
    return rest_geodesic(rest, "rope"), grasped


def _numpy_geometry(points, gripper_pos, closest):
    """The formulas as NumPy wrote them: a gather, a broadcast subtraction and an einsum."""
    num_p, num_g = closest.shape
    flat = (closest[:, :, None] * 3 + np.arange(3)).ravel()
    d = points.reshape(-1).take(flat).reshape(num_p, num_g, 3)
    d -= points[:, None, :]
    return d, np.sqrt(np.einsum("pgk,pgk->pg", d, d)), points[:, None, :] - gripper_pos[None, :, :]


def _same_bits(x, y) -> bool:
    return x.shape == y.shape and np.array_equal(x, y) and np.array_equal(np.signbit(x), np.signbit(y))


@pytest.mark.parametrize("num_p", [3, 30, 273])
def test_grasp_geometry_is_the_numpy_formula_bit_for_bit(num_p):
    rho, grasped = _rope(num_p)
    closest = grasp_topology(rho, grasped).closest
    rng = np.random.default_rng(num_p)
    for trial in range(20):
        points = rng.normal(size=(num_p, 3)) * 10.0 ** rng.uniform(-4, 1, size=(num_p, 3))
        pos = rng.normal(size=(2, 3))
        rot = np.stack([np.eye(3)] * 2)
        if trial % 5 == 1:
            points[rng.integers(num_p)] = points[0]  # a zero |d|
        if trial % 5 == 2:  # a Fortran-order and a float32 input take the converting path
            points = np.asfortranarray(points)
            pos = pos.astype(np.float32)
        geo = GraspGeometry.compute(points, rho, grasped, pos, rot)
        d, d_norm, r = _numpy_geometry(np.ascontiguousarray(points, float), np.asarray(pos, float), closest)
        assert _same_bits(geo.d, d) and _same_bits(geo.d_norm, d_norm) and _same_bits(geo.r, r)
        assert _same_bits(geo.points, np.asarray(points, float))
        assert _same_bits(geo.gripper_pos, np.asarray(pos, float)) and _same_bits(geo.gripper_rot, rot)


def test_the_state_is_a_copy_and_bad_inputs_keep_their_errors():
    rho, grasped = _rope(10)
    points = np.zeros((10, 3))
    pos, rot = np.zeros((2, 3)), np.stack([np.eye(3)] * 2)
    geo = GraspGeometry.compute(points, rho, grasped, pos, rot)
    points[0, 0] = 1.0  # the caller reuses its buffer
    assert geo.points[0, 0] == 0.0
    for name, args in (
        ("points", (np.full((10, 3), np.nan), pos, rot)),
        ("gripper_pos", (points, np.array([[0.0, np.inf, 0.0], [0.0, 0.0, 0.0]]), rot)),
        ("gripper_rot", (points, pos, np.full((2, 3, 3), np.nan))),
        ("points", (np.zeros((9, 3)), pos, rot)),
        ("points", ("not numbers", pos, rot)),
    ):
        with pytest.raises(ValueError, match=name):
            GraspGeometry.compute(args[0], rho, grasped, args[1], args[2])
