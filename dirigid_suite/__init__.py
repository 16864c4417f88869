"""dirigid_suite: dm-control tasks of rope and cloth manipulation with obstacles.

>>> import dirigid_suite
>>> env = dirigid_suite.load("rope", "wrapping_cylinder", task_kwargs={"random": 0})
>>> ts = env.reset()
>>> ts.observation["points"].shape
(30, 3)
"""

from __future__ import annotations

# Headless by default: the OpenGL backend is chosen before anything imports MuJoCo or dm_control
# (the one deliberate import-time effect of the package; a MUJOCO_GL the user set is kept).
from dirigid_suite.headless import choose_gl_backend

choose_gl_backend()

from dirigid_suite import cloth, rope  # noqa: E402
from dirigid_suite.desired_motion import cache_dir, clear_cache  # noqa: E402
from dirigid_suite.environment import Environment  # noqa: E402
from dirigid_suite.loading import load_scene  # noqa: E402
from dirigid_suite.scene import Scene  # noqa: E402
from dirigid_suite.spec import (  # noqa: E402
    Bounds,
    GoalSpec,
    GripperSpec,
    ObjectSpec,
    Obstacle,
    SceneSpec,
    ScriptSegment,
)
from dirigid_suite.task import TaskConfig  # noqa: E402

_DOMAINS = {"rope": rope, "cloth": cloth}

ALL_TASKS: tuple[tuple[str, str], ...] = tuple(
    (domain, task) for domain, module in _DOMAINS.items() for task in module.SUITE
)
TASKS_BY_DOMAIN: dict[str, tuple[str, ...]] = {d: tuple(m.SUITE) for d, m in _DOMAINS.items()}


def scene_spec(domain_name: str, task_name: str) -> SceneSpec:
    """The :class:`SceneSpec` of a registered task (without building it)."""
    if domain_name not in _DOMAINS or task_name not in _DOMAINS[domain_name].SCENES:
        raise ValueError(f"unknown task {domain_name}.{task_name}; valid: "
                         + ", ".join(f"{d}.{t}" for d, t in ALL_TASKS))
    return _DOMAINS[domain_name].SCENES[task_name]()


def load(domain_name: str, task_name: str, task_kwargs=None, environment_kwargs=None) -> Environment:
    """The environment of a registered task, dm_control style.

    Args:
        domain_name: ``"rope"`` or ``"cloth"``.
        task_name: a task of that domain (see :data:`ALL_TASKS`).
        task_kwargs: ``random`` (seed), ``gripper`` and the fields of :class:`TaskConfig`.
        environment_kwargs: reserved (must be empty).
    """
    if domain_name not in _DOMAINS:
        raise ValueError(f"unknown domain {domain_name!r}; valid domains: {sorted(_DOMAINS)}")
    suite = _DOMAINS[domain_name].SUITE
    if task_name not in suite:
        valid = [f"{domain_name}.{t}" for t in suite]
        raise ValueError(f"unknown task {domain_name}.{task_name!r}; valid tasks: {valid}")
    return suite[task_name](environment_kwargs=environment_kwargs, **(task_kwargs or {}))


__all__ = [
    "ALL_TASKS", "TASKS_BY_DOMAIN", "Bounds", "Environment", "GoalSpec", "GripperSpec", "ObjectSpec",
    "Obstacle", "Scene", "SceneSpec", "ScriptSegment", "TaskConfig", "cache_dir", "clear_cache", "load", "scene_spec",
    "load_scene",
]
