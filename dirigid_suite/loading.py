"""Building environments: from a scene description, or from the registry by domain and task name."""

from __future__ import annotations

import dataclasses
import warnings

from dirigid_suite.environment import Environment
from dirigid_suite.materials import material_for
from dirigid_suite.mjcf_builder import build_physics
from dirigid_suite.scene_checks import scene_problems
from dirigid_suite.spec import SceneSpec
from dirigid_suite.task import DeformableTask, TaskConfig


class SceneWarning(UserWarning):
    """A scene that builds but may not mean what its author intended (targets out of reach, an object
    starting inside an obstacle, a gripper leaving the bounds)."""


_TASK_OPTIONS = tuple(f.name for f in dataclasses.fields(TaskConfig))


def load_scene(spec: SceneSpec, gripper: str = "floating", random=None, environment_kwargs=None,
               **task_kwargs) -> Environment:
    """An environment for a user's own scene (the same kind of environment as :func:`load`).

    Args:
        spec: the scene description.
        gripper: ``"floating"`` or ``"iiwa"``.
        random: seed (int) or ``numpy.random.RandomState`` for the episode randomisation.
        environment_kwargs: reserved for environment options (none yet); must be empty.
        **task_kwargs: fields of :class:`~dirigid_suite.task.TaskConfig`.
    """
    if not isinstance(spec, SceneSpec):
        raise TypeError(f"load_scene needs a SceneSpec, got {type(spec).__name__}")
    unknown = sorted(set(task_kwargs) - set(_TASK_OPTIONS))
    if unknown:
        raise ValueError(f"unknown task option(s) {unknown}; valid: {list(_TASK_OPTIONS)}")
    if environment_kwargs:
        raise ValueError(f"unknown environment option(s) {sorted(environment_kwargs)}; none are defined")
    config = TaskConfig(gripper=gripper, **task_kwargs)
    for problem in scene_problems(spec, material_for(spec.object.kind, spec.object.material).radius):
        warnings.warn(problem, SceneWarning, stacklevel=2)
    if config.gripper == "floating":
        physics = build_physics(spec)
    else:
        from dirigid_suite.arms.scene import build_arm_physics  # loaded on demand

        physics = build_arm_physics(spec)
    return Environment(physics, DeformableTask(spec, config, random=random))


def task_factory(suite, scenes: dict, name: str, tags: tuple[str, ...]):
    """Register in ``suite`` a dm_control-style factory ``name(random=None, environment_kwargs=None,
    **task_kwargs)`` building the scene ``scenes[name]()``."""

    def make(random=None, environment_kwargs=None, **task_kwargs):
        return load_scene(scenes[name](), random=random, environment_kwargs=environment_kwargs, **task_kwargs)

    make.__name__ = name
    make.__doc__ = scenes[name].__doc__
    return suite.add(*tags)(make)
