"""Building environments: from a scene description, and the decorator that registers a domain's scenes."""

from __future__ import annotations

import dataclasses
import functools
import math
import warnings
from collections.abc import Callable

from dm_control.rl import control
from dm_control.utils import containers

from dirigid_suite.materials import material_for
from dirigid_suite.mjcf_builder import build_physics
from dirigid_suite.spec import DEFAULT_SCENE_NAME, SceneSpec
from dirigid_suite.spec_checks import SceneWarning, scene_problems
from dirigid_suite.task import DeformableTask, TaskConfig

_TASK_OPTIONS = tuple(f.name for f in dataclasses.fields(TaskConfig))
#: ``environment_kwargs`` accepted (options of ``dm_control.rl.control.Environment``).
ENVIRONMENT_OPTIONS = ("flat_observation", "time_limit")
# dm_control options that the scene fixes: the control period and how it is stepped.
_FIXED_OPTIONS = ("control_timestep", "n_sub_steps", "legacy_step")


def time_limit_seconds(steps: int, period: float) -> float:
    """The ``time_limit`` [s] that makes ``dm_control.rl.control.Environment`` end an episode after
    exactly ``steps`` control steps of ``period`` seconds (``physics.timestep() * n_sub_steps``).

    dm_control ends the episode at the first step count ``>= time_limit / period``: ``steps *
    period`` may divide back to a hair above ``steps`` and so add a step; the limit is lowered by
    ulps until the quotient is at most ``steps`` (it stays above ``steps - 1``).
    """
    limit = steps * period
    while limit / period > steps:
        limit = math.nextafter(limit, 0.0)
    return limit


def _steps_of(time_limit, control_dt: float) -> int:
    """Control steps of an episode of ``time_limit`` seconds, counted as dm_control counts them (the
    first whole step at or past it; a quotient within 1e-9 of a whole number is that number)."""
    if isinstance(time_limit, bool) or not isinstance(time_limit, (int, float)) or not (
            math.isfinite(time_limit) and time_limit > 0):
        raise ValueError(f"time_limit must be a positive finite number of seconds, got {time_limit!r}")
    n = time_limit / control_dt
    return max(1, round(n) if abs(n - round(n)) < 1e-9 else math.ceil(n))


def _environment_options(spec: SceneSpec, environment_kwargs, task_kwargs: dict) -> dict:
    """The checked ``environment_kwargs`` (``time_limit`` moved into ``task_kwargs`` as steps)."""
    options = dict(environment_kwargs or {})
    fixed = sorted(set(options) & set(_FIXED_OPTIONS))
    if fixed:
        raise ValueError(f"environment option(s) {fixed} cannot be set: the control period is the scene's "
                         f"SceneSpec.control_dt ({spec.control_dt} s), stepped substep by substep by the task")
    unknown = sorted(set(options) - set(ENVIRONMENT_OPTIONS))
    if unknown:
        raise ValueError(f"unknown environment option(s) {unknown}; valid: {list(ENVIRONMENT_OPTIONS)}")
    if "time_limit" in options:
        if task_kwargs.get("time_limit_steps") is not None:
            raise ValueError("give the episode length once: environment_kwargs time_limit [s] or the task "
                             "option time_limit_steps")
        task_kwargs["time_limit_steps"] = _steps_of(options.pop("time_limit"), spec.control_dt)
    return options


def load_scene(spec: SceneSpec, gripper: str = "floating", random=None, environment_kwargs=None,
               **task_kwargs) -> control.Environment:
    """An environment for a user's own scene (the same kind of environment as :func:`load`).

    Args:
        spec: the scene description.
        gripper: ``"floating"`` or ``"iiwa"``.
        random: seed (int) or ``numpy.random.RandomState`` for the episode randomisation.
        environment_kwargs: options of ``dm_control.rl.control.Environment``: ``flat_observation``
            (one concatenated float vector instead of the dict; ``observation_spec()`` still
            describes the dict), ``time_limit`` [s] (the episode length, instead of the task option
            ``time_limit_steps``). The control period is always the scene's ``control_dt``.
        **task_kwargs: fields of :class:`~dirigid_suite.task.TaskConfig`.

    Returns:
        A ``dm_control.rl.control.Environment`` whose episodes end (truncated, discount 1) after
        exactly ``task.time_limit_steps`` steps, or earlier (terminated, discount 0) when the
        object tears or the simulation diverges.
    """
    if not isinstance(spec, SceneSpec):
        raise TypeError(f"load_scene needs a SceneSpec, got {type(spec).__name__}")
    unknown = sorted(set(task_kwargs) - set(_TASK_OPTIONS))
    if unknown:
        raise ValueError(f"unknown task option(s) {unknown}; valid: {list(_TASK_OPTIONS)}")
    env_options = _environment_options(spec, environment_kwargs, task_kwargs)
    config = TaskConfig(gripper=gripper, **task_kwargs)
    for problem in scene_problems(spec, material_for(spec.object.kind, spec.object.material).radius):
        warnings.warn(problem, SceneWarning, stacklevel=2)
    if config.gripper == "floating":
        physics = build_physics(spec)
    else:
        from dirigid_suite.arms.physics import build_arm_physics  # loaded on demand

        physics = build_arm_physics(spec)
    task = DeformableTask(spec, config, random=random)
    task.bind(physics)
    period = physics.timestep() * task.substeps  # as dm_control counts it: n_sub_steps physics steps
    return control.Environment(physics, task, time_limit=time_limit_seconds(task.time_limit_steps, period),
                               control_timestep=spec.control_dt, **env_options)


def scene(suite: containers.TaggedTasks, scenes: dict[str, Callable[[], SceneSpec]], *tags: str):
    """Register a domain's scene function as a task named after it, dm_control style.

    Decorates ``def wrapping_cylinder() -> SceneSpec`` in the domain module ``dirigid_suite.rope``:
    the returned function builds the spec named ``"rope.wrapping_cylinder"`` (the scene function
    leaves ``name`` unset), ``scenes["wrapping_cylinder"]`` is that function, and
    ``suite["wrapping_cylinder"]``, tagged ``tags``, is the environment factory
    ``(random=None, environment_kwargs=None, **task_kwargs)`` that :func:`dirigid_suite.load` calls.
    """

    def register(fn: Callable[[], SceneSpec]) -> Callable[[], SceneSpec]:
        name = f"{fn.__module__.rpartition('.')[2]}.{fn.__name__}"

        @functools.wraps(fn)
        def make_spec() -> SceneSpec:
            spec = fn()
            if spec.name != DEFAULT_SCENE_NAME:  # one name per task: the function's
                raise ValueError(f"{fn.__qualname__} names its scene {spec.name!r}; a registered scene is "
                                 f"named after its function ({name!r})")
            return dataclasses.replace(spec, name=name)

        def make(random=None, environment_kwargs=None, **task_kwargs) -> control.Environment:
            return load_scene(make_spec(), random=random, environment_kwargs=environment_kwargs, **task_kwargs)

        make.__name__ = make.__qualname__ = fn.__name__
        make.__doc__ = fn.__doc__
        suite.add(*tags)(make)
        scenes[fn.__name__] = make_spec
        return make_spec

    return register
