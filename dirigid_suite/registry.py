"""The registered tasks, dm_control style: domains, names, tagged subsets, and the environment of one.

As in ``dm_control.suite``, the task lists are ``(domain, task)`` pairs: :data:`ALL_TASKS`, and one
tuple per tag of the domains' ``SUITE`` (:data:`CONTROL`, :data:`STRETCHING`,
:data:`TASK_PERFORMANCE`, :data:`MODEL_ACCURACY`; :data:`TASKS_BY_TAG` maps each tag to its tuple).
"""

from __future__ import annotations

from dirigid_suite import cloth, rope
from dirigid_suite.spec import SceneSpec

_DOMAINS = {"rope": rope, "cloth": cloth}

DomainTask = tuple[str, str]  # (domain, task)


def _tasks(tag: str | None = None) -> tuple[DomainTask, ...]:
    """Every registered ``(domain, task)`` in registration order, or those tagged ``tag``."""
    return tuple((domain, task) for domain, module in _DOMAINS.items()
                 for task in (module.SUITE if tag is None else module.SUITE.tagged(tag)))


ALL_TASKS: tuple[DomainTask, ...] = _tasks()
TASKS_BY_DOMAIN: dict[str, tuple[str, ...]] = {d: tuple(m.SUITE) for d, m in _DOMAINS.items()}
TASKS_BY_TAG: dict[str, tuple[DomainTask, ...]] = {
    tag: _tasks(tag) for tag in dict.fromkeys(t for m in _DOMAINS.values() for t in m.SUITE.tags())
}
CONTROL = TASKS_BY_TAG["control"]  # the controller-comparison tasks (goal tasks)
STRETCHING = TASKS_BY_TAG["stretching"]  # the paper's stretching study (Fig. 7)
TASK_PERFORMANCE = TASKS_BY_TAG["task_performance"]  # the paper's task-performance study (Fig. 8, 9)
MODEL_ACCURACY = TASKS_BY_TAG["model_accuracy"]  # the scripted model-accuracy tasks (Fig. 4, 5)


def scene_spec(domain_name: str, task_name: str) -> SceneSpec:
    """The :class:`SceneSpec` of a registered task (without building it)."""
    if domain_name not in _DOMAINS or task_name not in _DOMAINS[domain_name].SCENES:
        raise ValueError(f"unknown task {domain_name}.{task_name}; valid: "
                         + ", ".join(f"{d}.{t}" for d, t in ALL_TASKS))
    return _DOMAINS[domain_name].SCENES[task_name]()


def load(domain_name: str, task_name: str, task_kwargs=None, environment_kwargs=None):
    """The environment of a registered task, dm_control style.

    Args:
        domain_name: ``"rope"`` or ``"cloth"``.
        task_name: a task of that domain (see :data:`ALL_TASKS`).
        task_kwargs: ``random`` (seed), ``gripper`` and the fields of :class:`TaskConfig`.
        environment_kwargs: ``flat_observation``, ``time_limit`` [s] (see
            :func:`dirigid_suite.load_scene`).
    """
    if domain_name not in _DOMAINS:
        raise ValueError(f"unknown domain {domain_name!r}; valid domains: {sorted(_DOMAINS)}")
    suite = _DOMAINS[domain_name].SUITE
    if task_name not in suite:
        valid = [f"{domain_name}.{t}" for t in suite]
        raise ValueError(f"unknown task {domain_name}.{task_name!r}; valid tasks: {valid}")
    return suite[task_name](environment_kwargs=environment_kwargs, **(task_kwargs or {}))
