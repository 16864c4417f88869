"""The Gymnasium interface (dirigid_suite/gymnasium_env.py): every registered task passes
``gymnasium.utils.env_checker.check_env``, and the spaces, seeding and episode ends mean what the
module docstring says.

The cloth tasks' ``check_env`` resets about eleven times (2.2-5.6 s of settling each: 27-86 s per
task, measured): they are left to CI's ``-m slow`` run; the rope tasks take 3-5 s each.
"""

from __future__ import annotations

import pathlib
import re
import subprocess
import sys
import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import dirigid_suite
from dirigid_suite import gymnasium_env
from dirigid_suite.gymnasium_env import env_id, register_environments, to_gymnasium

ROOT = pathlib.Path(__file__).resolve().parents[1]

# check_env warns about unbounded observation boxes: the float observations are unbounded on purpose
# (module docstring), and an environment built without gymnasium.make has no spec to remake it from.
UNBOUNDED = pytest.mark.filterwarnings("ignore:.*Box observation space m.* value is .*infinity")
NO_SPEC = pytest.mark.filterwarnings("ignore:.*Not able to test alternative render modes")


def _task_param(domain: str, task: str):
    marks = (pytest.mark.slow,) if domain == "cloth" else ()
    return pytest.param(domain, task, id=f"{domain}.{task}", marks=marks)


@pytest.fixture(scope="module", autouse=True)
def registered():
    return register_environments()


def _make(domain="rope", task="wrapping_cylinder", **kwargs):
    """The unwrapped environment of a registered id (gymnasium.make's wrappers left out)."""
    return gymnasium.make(env_id(domain, task), **kwargs).unwrapped


def _apart(obs) -> np.ndarray:
    """(12,) action moving two grippers straight apart at d_max = 0.01 m per step (no rotation)."""
    pos = obs["gripper_pos"]
    u = (pos[1] - pos[0]) / np.linalg.norm(pos[1] - pos[0])
    return np.r_[-0.01 * u, np.zeros(3), 0.01 * u, np.zeros(3)]


# -- registration ----------------------------------------------------------------------------------


def test_every_task_is_registered_once(registered):
    assert registered == tuple(f"dirigid/{d}-{t}-v0" for d, t in dirigid_suite.ALL_TASKS)
    for name, (domain, task) in zip(registered, dirigid_suite.ALL_TASKS, strict=True):
        spec = gymnasium.spec(name)
        assert spec.entry_point == gymnasium_env.ENTRY_POINT
        assert spec.kwargs == {"domain": domain, "task": task}
    with warnings.catch_warnings():  # a second registration would warn "Overriding environment"
        warnings.simplefilter("error")
        assert register_environments() == registered


@pytest.mark.parametrize(("domain", "task"), [_task_param(d, t) for d, t in dirigid_suite.ALL_TASKS])
@UNBOUNDED
def test_check_env_passes_for_every_task(domain, task):
    env = gymnasium.make(env_id(domain, task), render_mode="rgb_array")
    # check_env steps with actions it samples from the action space: seeded, the same actions every
    # run (unseeded, one draw took a gripper out of the task bounds, and the task warned, run by run).
    env.unwrapped.action_space.seed(0)
    check_env(env.unwrapped)  # also remakes it through env.spec: rendering and close checked
    env.close()


def test_make_passes_task_options_and_truncates_at_the_time_limit():
    env = _make(time_limit_steps=5, gripper="floating")
    assert env.task.time_limit_steps == 5
    env.reset(seed=0)
    ends = [env.step(np.zeros(12))[2:4] for _ in range(5)]
    assert ends == [(False, False)] * 4 + [(False, True)]  # (terminated, truncated)
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(12))


# -- seeding ---------------------------------------------------------------------------------------


def test_same_seed_same_episode_as_the_dm_environment():
    env = _make()
    first, _ = env.reset(seed=7)
    env.reset(seed=8)
    again, _ = env.reset(seed=7)
    dm = dirigid_suite.load("rope", "wrapping_cylinder", task_kwargs={"random": 7}).reset().observation
    for key in first:
        np.testing.assert_array_equal(first[key], again[key])
        np.testing.assert_array_equal(first[key], dm[key])
    other, _ = env.reset(seed=8)
    assert not np.array_equal(first["points"], other["points"])


# -- episode ends ----------------------------------------------------------------------------------


def test_a_tear_terminates_the_episode():
    env = _make()
    obs, info = env.reset(seed=0)
    assert not info["torn"]
    action = _apart(obs)
    for _ in range(40):
        obs, reward, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            break
    assert terminated and not truncated
    assert info["torn"] and bool(obs["torn"]) and info["discount"] == 0.0
    assert isinstance(reward, float)


@pytest.mark.parametrize("terminate_on_success", [True, False])
def test_success_terminates_unless_turned_off(monkeypatch, terminate_on_success):
    env = to_gymnasium(dirigid_suite.load("rope", "wrapping_cylinder", task_kwargs={"random": 0}),
                       terminate_on_success=terminate_on_success)
    env.reset(seed=0)
    monkeypatch.setattr(env.task, "success", lambda physics: True)  # the goal reached, as the task reports it
    _, _, terminated, truncated, info = env.step(np.zeros(12))
    assert info["success"] and terminated == terminate_on_success and not truncated


# -- the action bound ------------------------------------------------------------------------------


def _extremes(step_bound, rotation: float) -> np.ndarray:
    """(12, 6) the step set's farthest points along each axis: +-d_max translations, +-rotation."""
    out = []
    for k in range(6):
        for sign in (1.0, -1.0):
            a = np.zeros(6)
            a[k] = sign * (step_bound.d_max if k < 3 else rotation)
            out.append(a)
    return np.array(out)


@pytest.mark.parametrize(("domain", "task", "d_max"), [
    *((d, t, None) for d, t in dirigid_suite.ALL_TASKS),
    ("rope", "wrapping_cylinder", 0.001),  # d_max / w = 0.02 rad: the weighted ball caps rotation first
])
def test_the_box_is_the_bounding_box_of_the_step_set(domain, task, d_max):
    env = to_gymnasium(dirigid_suite.load(domain, task, task_kwargs={"random": 0, "d_max": d_max}))
    step = env.task.scene.step_bound
    g = env.task.scene.num_grippers
    rotation = min(step.max_rotation, step.d_max / step.rotation_weight)
    assert env.action_space.dtype == np.float64 and env.action_space.shape == (6 * g,)
    np.testing.assert_allclose(env.action_space.high, np.tile([step.d_max] * 3 + [rotation] * 3, g))
    for one in _extremes(step, rotation):
        action = np.tile(one, g)
        assert step.contains(action) and env.action_space.contains(action)  # executable, and in the box
    env.action_space.seed(0)
    for _ in range(20):  # anything in the box is clipped into the step set (which lies in the box)
        clipped = env.task.validate_action(env.action_space.sample())
        assert step.contains(clipped) and env.action_space.contains(clipped)


def test_an_action_in_the_box_is_executed_as_its_clip():
    env = _make()
    before, _ = env.reset(seed=0)
    corner = env.action_space.high  # in the box, outside the step set
    step = env.task.scene.step_bound
    clipped = step.clip(corner)
    assert not step.contains(corner) and step.contains(clipped)
    after = env.step(corner)[0]
    np.testing.assert_allclose(after["gripper_pos"] - before["gripper_pos"], clipped.reshape(2, 6)[:, :3],
                               atol=1e-9)
    dm = dirigid_suite.load("rope", "wrapping_cylinder", task_kwargs={"random": 0})
    dm.reset()
    # dm.step clips the clipped command again: equal up to rounding of the rescale (1 ulp).
    np.testing.assert_allclose(dm.step(clipped).observation["points"], after["points"], rtol=0, atol=1e-12)


# -- observations, rendering, to_gymnasium ---------------------------------------------------------


def test_observation_space_follows_the_spec():
    env = _make()
    spec = env.dm_env.observation_spec()
    assert set(env.observation_space.spaces) == set(spec)
    for key, box in env.observation_space.spaces.items():
        assert box.shape == spec[key].shape and box.dtype == spec[key].dtype
    assert env.observation_space["torn"].dtype == np.bool_ and env.observation_space["stretch_ratio"].shape == ()
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)


def test_render_returns_an_rgb_frame_headless():
    env = _make(render_mode="rgb_array", render_kwargs={"height": 60, "width": 80})
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (60, 80, 3) and frame.dtype == np.uint8
    assert frame.std() > 0  # a picture, not a blank buffer
    assert _make().render() is None  # render_mode=None renders nothing
    with pytest.raises(ValueError, match="render_mode"):
        _make(render_mode="human")


@UNBOUNDED
@NO_SPEC
def test_to_gymnasium_wraps_a_load_scene_environment():
    spec = dirigid_suite.scene_spec("rope", "matching_zig_path")
    env = to_gymnasium(dirigid_suite.load_scene(spec, random=0, time_limit_steps=3), render_mode="rgb_array")
    check_env(env)
    env.reset(seed=1)
    assert [env.step(np.zeros(12))[3] for _ in range(3)] == [False, False, True]


def test_a_flat_observation_environment_is_refused():
    dm = dirigid_suite.load("rope", "wrapping_cylinder", task_kwargs={"random": 0},
                            environment_kwargs={"flat_observation": True})
    with pytest.raises(ValueError, match="flat_observation"):
        to_gymnasium(dm).reset()


# -- the optional dependency and the README --------------------------------------------------------


def test_without_gymnasium_a_one_line_import_error():
    code = (
        "import sys\n"
        "sys.modules['gymnasium'] = None  # as if the extra were not installed\n"
        "from dirigid_suite import gymnasium_env\n"
        "for call in (lambda: gymnasium_env.to_gymnasium(None), gymnasium_env.register_environments):\n"
        "    try:\n"
        "        call()\n"
        "    except ImportError as exc:\n"
        "        print(exc)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], check=True, cwd=ROOT, capture_output=True, text=True).stdout
    lines = out.splitlines()
    assert len(lines) == 2 and lines[0] == lines[1] == gymnasium_env.INSTALL_HINT
    assert 'pip install -e ".[gymnasium]"' in lines[0]


def test_the_readme_random_policy_loop_runs():
    text = (ROOT / "README.md").read_text()
    blocks = [b for b in re.findall(r"```python\n(.*?)```", text, flags=re.S) if "gymnasium.make(" in b]
    assert len(blocks) == 1, "the README shows one Gymnasium loop"
    assert len(blocks[0].strip().splitlines()) <= 10
    exec(compile(blocks[0], "README.md", "exec"), {})
