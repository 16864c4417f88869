"""Scene descriptions: validation of bad specs, a user's scene built from one, registered names and
arm layouts carried by the scene data."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from dm_control.utils import containers

import dirigid_suite
from dirigid_suite import cloth, rope
from dirigid_suite.arms.placement import arm_layout, default_layout
from dirigid_suite.geometry import Obstacle
from dirigid_suite.loading import scene
from dirigid_suite.spec import ArmBase, ArmLayout, Bounds, GoalSpec


def test_bad_specs_name_what_is_valid():
    with pytest.raises(ValueError, match=r"goal kind 'covr' is not one of"):
        GoalSpec("covr", targets=np.zeros((2, 3)))
    with pytest.raises(ValueError, match=r"\(T, 3\) target points, got shape \(4, 2\)"):
        GoalSpec("cover", targets=np.zeros((4, 2)))
    with pytest.raises(ValueError, match=r"style 'Table' is not one of \('obstacle', 'table'"):
        Obstacle("t", "box", (0, 0, 0), (1, 1, 1), style="Table")
    with pytest.raises(ValueError, match="a box needs 3 size values"):
        Obstacle("t", "box", (0, 0, 0), (1, 1))
    with pytest.raises(ValueError, match="low < high"):
        Bounds((0, 0, 1), (1, 1, 0))
    spec = rope.wrapping_cylinder()
    with pytest.raises(ValueError, match="gripper names must be unique"):
        spec.replace(grippers=(spec.grippers[0], dataclasses.replace(spec.grippers[1], name=spec.grippers[0].name)))
    with pytest.raises(ValueError, match="whole number of physics steps"):
        spec.replace(control_dt=0.0105)
    with pytest.raises(ValueError, match=r"outside 0\.\.29"):
        spec.replace(grippers=(dataclasses.replace(spec.grippers[0], grasped=(0, 30)), spec.grippers[1]))


def test_goal_copies_the_callers_targets():
    targets = np.zeros((3, 3))
    goal = GoalSpec("cover", targets=targets)
    assert targets.flags.writeable and not goal.targets.flags.writeable
    targets[:] = 1.0
    assert not goal.targets.any()


def test_a_rotated_gripper_moves_in_the_world_frame():
    """A gripper that starts turned 90 deg about z still moves along world +x for a +x command."""
    spec = rope.pull_turn()
    turned = dataclasses.replace(spec.grippers[0], quat=(np.sqrt(0.5), 0.0, 0.0, np.sqrt(0.5)))
    env = dirigid_suite.load_scene(spec.replace(grippers=(turned,)), random=0)
    ts = env.reset()
    start = ts.observation["gripper_pos"][0].copy()
    for _ in range(5):
        ts = env.step(np.array([0.002, 0.0, 0.0, 0.0, 0.0, 0.0]))
    body = env.physics.named.data.xpos["gripper0"]
    np.testing.assert_allclose(ts.observation["gripper_pos"][0] - start, [0.01, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(body - start, [0.01, 0.0, 0.0], atol=1e-6)


def test_scene_authoring_warns_about_what_cannot_work():
    spec = rope.wrapping_cylinder()
    far = np.array(spec.goal.targets, float)
    far[0] = (5.0, 5.0, 5.0)
    with pytest.warns(dirigid_suite.SceneWarning, match="1 of 168 targets lie outside the bounds"):
        dirigid_suite.load_scene(spec.replace(goal=dataclasses.replace(spec.goal, targets=far)))
    sunk = spec.replace(object=dataclasses.replace(spec.object, center=(0.06, 0.1575, 1.0)))  # in the cylinder
    with pytest.warns(dirigid_suite.SceneWarning, match="object points start inside an obstacle"):
        dirigid_suite.load_scene(sunk)


def test_a_gripper_leaving_the_bounds_is_reported_once_with_its_step():
    env = dirigid_suite.load("rope", "pull_turn", task_kwargs={"random": 0})
    env.reset()
    with pytest.warns(dirigid_suite.SceneWarning, match=r"left the bounds .* at step \d+") as record:
        for _ in range(40):
            env.step(np.array([0.0, 0.0, 0.01, 0.0, 0.0, 0.0]))
    assert sum("left the bounds" in str(w.message) for w in record) == 1


def test_a_registered_scene_is_named_after_its_function():
    for domain, module in (("rope", rope), ("cloth", cloth)):
        for task, make_spec in module.SCENES.items():
            assert make_spec is getattr(module, task) and make_spec.__name__ == task
            assert make_spec().name == f"{domain}.{task}" == dirigid_suite.scene_spec(domain, task).name
            assert module.SUITE[task].__doc__ == make_spec.__doc__


def test_a_scene_function_may_not_name_its_scene_itself():
    suite, scenes = containers.TaggedTasks(), {}

    @scene(suite, scenes, "control")
    def renamed():
        return rope.pull_turn().replace(name="rope.other")

    assert list(suite) == ["renamed"] and scenes["renamed"] is renamed
    with pytest.raises(ValueError, match="named after its function"):
        renamed()


def test_the_arm_layout_belongs_to_the_grippers_start_poses():
    spec = rope.wrapping_cylinder()
    layout = spec.arm_layout
    assert layout.start_poses == tuple((g.pos, g.quat) for g in spec.grippers)
    assert arm_layout(spec) is layout
    assert arm_layout(spec.replace(name="my.rope")) is layout  # a copy of the scene keeps its arms
    # Grippers that start elsewhere: the registered bases were not chosen for them.
    moved = spec.replace(grippers=tuple(dataclasses.replace(g, pos=np.add(g.pos, (0.0, 0.05, 0.0)))
                                        for g in spec.grippers))
    assert moved.arm_layout is layout and not layout.fits(moved.grippers)
    assert arm_layout(moved) == default_layout(moved)
    # A layout given with the new grippers is bound to them.
    rebound = moved.replace(arm_layout=ArmLayout(bases=layout.bases, hand_yaw=layout.hand_yaw))
    assert arm_layout(rebound).bases == layout.bases and rebound.arm_layout.fits(moved.grippers)
    with pytest.raises(ValueError, match="1 arm bases for 2 grippers"):
        spec.replace(arm_layout=ArmLayout(bases=(ArmBase((0.0, 0.0, 0.0)),)))
    with pytest.raises(ValueError, match="1 hand_yaw entries for 2 arm bases"):
        spec.replace(arm_layout=ArmLayout(bases=layout.bases, hand_yaw=(0.0,)))


def test_the_wrapping_success_threshold_is_reachable_by_a_rope_hugging_the_cylinder():
    """The threshold sits just above the error of the rope wrapped level against the cylinder."""
    from dirigid_suite.desired_motion import DesiredMotionGoal
    from dirigid_suite.materials import material_for

    spec = dirigid_suite.scene_spec("rope", "wrapping_cylinder")
    radius = material_for("rope", spec.object.material).radius
    goal = DesiredMotionGoal(spec.goal, spec.bounds, spec.obstacles, radius)
    cylinder = next(o for o in spec.obstacles if o.name == "cylinder")
    hug = cylinder.size[0] + radius
    n, length = spec.object.count[0], spec.object.size[0]
    angles = 3.4 + np.arange(n) * length / (n - 1) / hug
    points = np.stack([cylinder.pos[0] + hug * np.cos(angles), cylinder.pos[1] + hug * np.sin(angles),
                       np.full(n, 1.0)], axis=1)
    ideal = goal(points).task_error
    assert ideal < spec.goal.success_threshold < ideal + 0.05 * 0.025 * len(spec.goal.targets) + 0.01
