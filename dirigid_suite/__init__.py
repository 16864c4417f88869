"""dirigid_suite: dm-control tasks of rope and cloth manipulation with obstacles.

>>> import dirigid_suite
>>> env = dirigid_suite.load("rope", "wrapping_cylinder", task_kwargs={"random": 0})
>>> ts = env.reset()
>>> ts.observation["points"].shape
(30, 3)

The public names below are loaded on first use (PEP 562), so that the NumPy-only modules
(``transforms``, ``geometry``, ``metrics``, ``step_bound``, ``spec``, ``scene``) import without MuJoCo:
``import controllers`` needs them and nothing of the simulator.
"""

from __future__ import annotations

import importlib

# Headless by default: the OpenGL backend is chosen before anything imports MuJoCo or dm_control
# (the one deliberate import-time effect of the package: an environment variable, and a MUJOCO_GL
# the user set is kept).
from dirigid_suite.headless import choose_gl_backend

choose_gl_backend()

# public name -> module that defines it
_PUBLIC = {
    "ALL_TASKS": "dirigid_suite.registry",
    "TASKS_BY_DOMAIN": "dirigid_suite.registry",
    "TASKS_BY_TAG": "dirigid_suite.registry",
    "CONTROL": "dirigid_suite.registry",
    "STRETCHING": "dirigid_suite.registry",
    "TASK_PERFORMANCE": "dirigid_suite.registry",
    "MODEL_ACCURACY": "dirigid_suite.registry",
    "load": "dirigid_suite.registry",
    "scene_spec": "dirigid_suite.registry",
    "load_scene": "dirigid_suite.loading",
    "SceneWarning": "dirigid_suite.spec_checks",
    "TaskConfig": "dirigid_suite.task",
    "cache_dir": "dirigid_suite.desired_motion",
    "clear_cache": "dirigid_suite.desired_motion",
    "Scene": "dirigid_suite.scene",
    "register_environments": "dirigid_suite.gymnasium_env",
    "to_gymnasium": "dirigid_suite.gymnasium_env",
    "Obstacle": "dirigid_suite.geometry",
    "ArmBase": "dirigid_suite.spec",
    "ArmLayout": "dirigid_suite.spec",
    "Bounds": "dirigid_suite.spec",
    "GoalSpec": "dirigid_suite.spec",
    "GripperSpec": "dirigid_suite.spec",
    "ObjectSpec": "dirigid_suite.spec",
    "SceneSpec": "dirigid_suite.spec",
    "ScriptSegment": "dirigid_suite.spec",
}

__all__ = sorted(_PUBLIC)


def __getattr__(name: str):
    module = _PUBLIC.get(name)
    if module is None:
        raise AttributeError(f"module 'dirigid_suite' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value  # later lookups skip __getattr__
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_PUBLIC))
