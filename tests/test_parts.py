"""The public scene-building helpers, and the README's own-scene example built with them."""

from __future__ import annotations

import pathlib
import re
import warnings

import numpy as np
import pytest

from dirigid_suite import ObjectSpec, parts
from dirigid_suite.geometry import ObstacleSet
from dirigid_suite.transforms import quat_to_rot

README = pathlib.Path(__file__).resolve().parents[1] / "README.md"


@pytest.mark.parametrize("axis", [(0, 0, 1), (0, 0, -1), (1, 0, 0), (0, 1, 0), (1, 2, 3), (-1, 0.5, -2)])
def test_quat_z_onto_lays_the_local_z_axis_along_the_direction(axis):
    q = np.array(parts.quat_z_onto(axis))
    assert np.isclose(np.linalg.norm(q), 1.0)
    a = np.asarray(axis, float)
    np.testing.assert_allclose(quat_to_rot(q)[:, 2], a / np.linalg.norm(a), atol=1e-12)


def test_quat_z_onto_refuses_a_zero_axis():
    with pytest.raises(ValueError, match="nonzero 3-vector"):
        parts.quat_z_onto((0, 0, 0))


def test_a_cylinder_along_an_axis_has_its_surface_where_expected():
    cyl = parts.cylinder("c", (0.0, 0.0, 1.0), 0.05, 0.4, axis=(1.0, 1.0, 0.0))
    along = np.array([1.0, 1.0, 0.0]) / np.sqrt(2)
    across = np.array([0.0, 0.0, 1.0])
    sdf = ObstacleSet([cyl]).signed_distance
    assert np.isclose(float(sdf(np.array([0, 0, 1.0]) + 0.15 * along + 0.08 * across)[0]), 0.03)
    assert np.isclose(float(sdf(np.array([0, 0, 1.0]) + 0.25 * along)[0]), 0.05)  # beyond the end cap


def test_grasps_hold_the_named_vertices():
    rope = ObjectSpec("rope", size=(0.5,), count=(26,), center=(0.0, 0.0, 0.73), axis=(0.0, 1.0, 0.0))
    assert parts.rope_end_gripper("a", rope, 0).grasped == (0, 1)
    assert parts.rope_end_gripper("b", rope, 1).grasped == (24, 25)
    cloth = ObjectSpec("cloth", size=(0.3, 0.3), count=(13, 13), center=(0.0, 0.0, 0.5))
    corner = parts.cloth_corner_gripper("c", cloth, (-0.15, -0.15))
    assert 0 in corner.grasped and np.allclose(corner.pos, (-0.135, -0.135, 0.5))
    with pytest.raises(ValueError, match="no vertex within"):
        parts.grasp_within(cloth, (1.0, 1.0, 0.5), 0.01)


def test_the_readme_scene_example_builds_and_runs():
    text = README.read_text()
    section = text[text.index("### Your own scene"):]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    namespace: dict = {}
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the example must not be a scene that warns
        exec(compile(code, "README.md", "exec"), namespace)
    env = namespace["env"]
    ts = env.reset()
    assert ts.observation["points"].shape == (26, 3)
    assert env.task.scene.spec.name == "mine.rope_past_a_post"


def test_a_few_quaternions_take_the_loop_with_the_general_paths_numbers():
    rng = np.random.default_rng(0)
    for count in range(1, 9):
        q = rng.normal(size=(count, 4)) * rng.uniform(0.5, 2.0)  # not normalised: both normalise
        few, general = quat_to_rot(q), quat_to_rot(q[None])[0]  # (N, 4) loop vs (1, N, 4) NumPy
        np.testing.assert_allclose(few, general, rtol=0, atol=1e-15)
        np.testing.assert_allclose(few @ few.transpose(0, 2, 1), np.broadcast_to(np.eye(3), few.shape), atol=1e-14)
