"""Shared pieces of the paper's controller experiments (Fig. 7, 8, 9 and Table I).

The task lists, the quick mode's step count, :class:`Variant` (a controller as run in an
experiment), :func:`load_task` and :func:`run_variant` (one watched, shown run), the small
summaries of a run and :func:`format_table`.

Step convention: ``metrics[k]`` of a run is the state after ``k + 1`` control steps, at time
``(k + 1) * dt``; "step n" counts control steps done.
"""

from __future__ import annotations

import dataclasses

import numpy as np

import controllers
import dirigid_suite
from dirigid_suite.experiments import progress
from dirigid_suite.experiments.instruments import Watched
from dirigid_suite.experiments.paper_numbers import TABLE_TASKS
from dirigid_suite.rollout import run_episode

STRETCH_TASKS = dirigid_suite.STRETCHING  # the registry's tagged subsets
PERF_TASKS = dirigid_suite.TASK_PERFORMANCE
# The column order of the paper's Tables I and II.
CONTROL_TASKS = tuple(tuple(task.split(".", 1)) for task in TABLE_TASKS)
# Steps of every run of the paper's experiments with ``quick=True``: a check that they run, not a result.
PAPER_QUICK_STEPS = 4


@dataclasses.dataclass(frozen=True)
class Variant:
    """A controller as run in an experiment: a label, a registry name and its overrides."""

    label: str
    controller: str
    overrides: tuple[tuple[str, float], ...] = ()
    color: str = "tab:blue"

    def make(self):
        return controllers.make(self.controller, **dict(self.overrides))

    def record(self) -> dict:
        return {"controller": self.controller, "overrides": dict(self.overrides)}


BENCHMARK = Variant("benchmark", "benchmark", (), "tab:red")


def load_task(domain: str, task: str, seed: int, d_max: float | None = None):
    """The task run past a tear (``terminate_on_tear=False``), at the task's step bound or ``d_max``."""
    kwargs = {"random": seed, "terminate_on_tear": False}
    if d_max is not None:
        kwargs["d_max"] = d_max
    return dirigid_suite.load(domain, task, task_kwargs=kwargs)


def run_variant(env, variant: Variant, steps: int, label: str, seed: int, on_reset=None):
    """``steps`` steps of ``variant`` on ``env``, a progress bar labelled ``label``; returns the
    :class:`~dirigid_suite.rollout.EpisodeResult` and the :class:`Watched` controller."""
    watched = Watched(variant.make(), on_reset=on_reset)
    with progress.steps(steps, label) as bar:
        result = run_episode(env, watched, steps=steps, seed=seed, observers=(bar,))
    return result, watched


def status_counts(statuses) -> dict[str, int]:
    """How often each controller status occurs in ``statuses``."""
    names, counts = np.unique(np.asarray(statuses, dtype=str), return_counts=True)
    return {str(k): int(v) for k, v in zip(names, counts, strict=True)}


def first_index(mask) -> int | None:
    """The index of the first true entry of the (T,) ``mask`` (None if there is none)."""
    idx = np.flatnonzero(mask)
    return int(idx[0]) if len(idx) else None


def format_table(rows) -> str:
    """Rows of cells as aligned text columns, a rule under the first (the header)."""
    widths = [max(len(str(r[i])) for r in rows) for i in range(len(rows[0]))]
    lines = ["  ".join(str(c).ljust(w) for c, w in zip(r, widths, strict=True)).rstrip() for r in rows]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)
