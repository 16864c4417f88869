"""The controller registry: decorator registration, lookup by name, and entry-point plugins.

A controller is a class with a frozen config dataclass ``Config``; ``make(name, **overrides)``
builds ``Config(**overrides)`` (checking names and types) and the controller from it. Third-party
packages register controllers through the entry-point group ``dirigid.controllers``: each entry
point names a module (imported, so that its ``@register`` decorators run) or a controller class.
"""

from __future__ import annotations

import dataclasses
import importlib.metadata
import types
import typing
from collections.abc import Callable

ENTRY_POINT_GROUP = "dirigid.controllers"

_REGISTRY: dict[str, type] = {}
_BUILTIN_MODULES = (
    "controllers.zero",
    "controllers.scripted",
    "controllers.benchmark",
    "controllers.dirigid_nlp",
    "controllers.dirigid_pgd",
)
_loaded = False


def register(name: str) -> Callable[[type], type]:
    """Class decorator: make the controller class available as ``name``.

    The class must define ``Config``, a frozen dataclass of its parameters, and accept
    ``config=Config()`` in its constructor.
    """

    def decorate(cls: type) -> type:
        config = getattr(cls, "Config", None)
        if config is None or not dataclasses.is_dataclass(config):
            raise TypeError(f"controller {name!r}: {cls.__name__}.Config must be a dataclass")
        if not config.__dataclass_params__.frozen:
            raise TypeError(f"controller {name!r}: {cls.__name__}.Config must be frozen")
        if name in _REGISTRY and _REGISTRY[name] is not cls:
            raise ValueError(f"a controller named {name!r} is already registered ({_REGISTRY[name]})")
        cls.name = name
        _REGISTRY[name] = cls
        return cls

    return decorate


def _load() -> None:
    global _loaded
    if _loaded:
        return
    for module in _BUILTIN_MODULES:
        importlib.import_module(module)
    _loaded = True  # the built-ins are in; a broken plugin raises below, on every call, until fixed
    load_plugins()


def load_plugins() -> tuple[str, ...]:
    """Import the controllers that installed packages declare in the ``dirigid.controllers``
    entry-point group; returns their names. Called on first use; call again after installing one.

    An entry point may name a module (its ``@register`` decorators run on import) or a class
    (registered under the entry point's name).
    """
    names = []
    for ep in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP):
        try:
            obj = ep.load()
        except Exception as exc:  # name the plugin that broke, not just the import error
            raise ImportError(f"controller plugin {ep.name!r} ({ep.value}) failed to load: {exc}") from exc
        if isinstance(obj, type) and _REGISTRY.get(ep.name) is not obj:
            register(ep.name)(obj)  # raises on a name already taken by another controller
        names.append(ep.name)
    return tuple(names)


def available() -> tuple[str, ...]:
    """Names of every registered controller (built-in and plugins), sorted."""
    _load()
    return tuple(sorted(_REGISTRY))


def get(name: str) -> type:
    """The controller class registered as ``name``."""
    _load()
    if name not in _REGISTRY:
        raise ValueError(f"unknown controller {name!r}; available: {list(available())}")
    return _REGISTRY[name]


def _coerce(owner: str, field: str, expected, value):
    """``value`` if it fits the annotation ``expected`` (ints accepted as floats, lists as tuples)."""
    options = typing.get_args(expected) if typing.get_origin(expected) in (typing.Union, types.UnionType) \
        else (expected,)
    for option in options:
        origin = typing.get_origin(option) or option
        if origin is typing.Literal:
            if value in typing.get_args(option):
                return value
        elif option is type(None):
            if value is None:
                return value
        elif isinstance(value, bool):  # bool is an int subclass: accept it only where bool is asked
            if origin is bool:
                return value
        elif origin is float and isinstance(value, (int, float)):
            return float(value)
        elif origin is tuple and isinstance(value, (tuple, list)):
            return tuple(value)
        elif isinstance(origin, type) and isinstance(value, origin):
            return value
    names = " | ".join(getattr(o, "__name__", str(o)) for o in options)
    raise ValueError(f"{owner}.{field} must be {names}, got {value!r} ({type(value).__name__})")


def make_config(name: str, **overrides):
    """The config of controller ``name`` with ``overrides`` applied (names and types checked)."""
    cls = get(name)
    config_cls = cls.Config
    fields = {f.name: f for f in dataclasses.fields(config_cls)}
    unknown = sorted(set(overrides) - set(fields))
    if unknown:
        raise ValueError(f"controller {name!r} has no option(s) {unknown}; valid: {sorted(fields)}")
    hints = typing.get_type_hints(config_cls)
    checked = {k: _coerce(config_cls.__name__, k, hints[k], v) for k, v in overrides.items()}
    return config_cls(**checked)


def make(name: str, **overrides):
    """A new controller ``name`` whose config is ``Config(**overrides)``.

    >>> ctrl = make("zero")
    >>> ctrl.reset(env.task.scene); action = ctrl(ts.observation)   # doctest: +SKIP
    """
    return get(name)(make_config(name, **overrides))
