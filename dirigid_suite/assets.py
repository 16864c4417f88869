"""Locate the MJCF assets shipped with the distribution (``assets/mjcf`` at the project top level)."""

from __future__ import annotations

import functools
import importlib.util
import pathlib


@functools.cache
def root() -> pathlib.Path:
    """The ``assets/mjcf`` folder: installed as package data, or next to the package in a checkout."""
    spec = importlib.util.find_spec("dirigid_suite._assets")
    candidates = []
    if spec is not None and spec.submodule_search_locations:
        candidates += [pathlib.Path(p) / "mjcf" for p in spec.submodule_search_locations]
    candidates.append(pathlib.Path(__file__).resolve().parents[1] / "assets" / "mjcf")
    for c in candidates:
        if (c / "common" / "scene_base.xml").is_file():
            return c
    raise FileNotFoundError(f"dirigid MJCF assets not found; looked in {[str(c) for c in candidates]}")


def path(*parts: str) -> pathlib.Path:
    """Path of an asset file, e.g. ``path("grippers", "floating_gripper.xml")``."""
    p = root().joinpath(*parts)
    if not p.exists():
        raise FileNotFoundError(f"missing asset {p}")
    return p
