"""The recorded configuration of a rollout (``config``) and the recording id derived from it."""

from __future__ import annotations

import hashlib
import json
import uuid

import numpy as np

from dirigid_suite.json_values import jsonable

ARROW_SCALE = 20.0  # displacement arrows are drawn this many times their length
_NAMESPACE = uuid.UUID("7b1f3c2e-5d0a-4e8b-9a61-2f4c8d9e0b17")


def random_digest(task) -> str:
    """Hash of the task's random state before reset: equal seeds give equal digests."""
    random = getattr(task, "random", None)
    if random is None:
        return ""
    name, keys, pos, has_gauss, cached = random.get_state()
    h = hashlib.sha256(f"{name}|{pos}|{has_gauss}|{cached!r}".encode())
    h.update(np.ascontiguousarray(keys).tobytes())
    return h.hexdigest()


def resolved_config(env, controller=None, config: dict | None = None) -> dict:
    """The configuration of a rollout, as JSON-ready data (recorded as ``config``)."""
    scene = env.task.scene
    out = {
        "task": scene.spec.name,
        "task_config": jsonable(env.task.config),
        "d_max": scene.d_max,
        "dt": scene.dt,
        "gamma_s": scene.gamma_s,
        "tear_strain": scene.tear_strain,
        "num_points": scene.num_points,
        "grippers": [g.name for g in scene.spec.grippers],
        "controller": None if controller is None else getattr(controller, "name", type(controller).__name__),
        "controller_config": None if controller is None else jsonable(getattr(controller, "config", None)),
        "arrow_scale": ARROW_SCALE,
    }
    out.update(jsonable(config or {}))
    return out


def recording_id(resolved: dict, random_digest: str = "") -> str:
    """Deterministic recording id of a rollout (a UUID5 of its configuration and random state)."""
    key = json.dumps(resolved, sort_keys=True) + "|" + random_digest
    return str(uuid.uuid5(_NAMESPACE, key))

