"""Values as plain JSON types: the one conversion behind the experiments' JSON files and the recorded
configuration of a rollout (NumPy only)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np


def jsonable(value):
    """``value`` as plain JSON types: dataclasses and dicts as objects (keys as strings), tuples and
    arrays as lists, NumPy scalars as Python ones, NaN and infinities as ``None``, anything else as
    its ``repr``."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: jsonable(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return jsonable(value.tolist())
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if value is None or isinstance(value, (bool, int, str)):
        return value
    return repr(value)
