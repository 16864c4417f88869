"""Shared pieces of the paper's controller experiments (:mod:`dirigid_suite.paper_experiments`).

The task lists, the quick-mode step count, :class:`Variant` (a controller as run in an experiment),
progress and logging on stderr, JSON writing, the matplotlib backend, :class:`Watched` (a controller
wrapper recording what ``run_episode`` does not) and :func:`format_table`.

Step convention: ``metrics[k]`` of a run is the state after ``k + 1`` control steps, at time
``(k + 1) * dt``; "step n" counts control steps done.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import pathlib
import sys
import time

import numpy as np

import controllers
import dirigid_suite
from dirigid_suite.recording_config import _jsonable
from dirigid_suite.rollout import run_episode

STRETCH_TASKS = (("rope", "wrapping_cylinder"), ("cloth", "passing_single_pole"))
PERF_TASKS = (("rope", "matching_zig_path"), ("cloth", "covering_two_cylinders"))
# The column order of the paper's Tables I and II.
CONTROL_TASKS = (STRETCH_TASKS[0], PERF_TASKS[0], STRETCH_TASKS[1], PERF_TASKS[1])
QUICK_STEPS = 4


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


class Progress:
    """Steps done of one run on stderr: redrawn in place on a terminal, a few lines otherwise."""

    def __init__(self, label: str, total: int, stream=None):
        self.label, self.total = label, max(int(total), 1)
        self.stream = stream if stream is not None else sys.stderr
        self.tty = self.stream.isatty()
        self.started = None  # at the first step, so that the reset does not count in the rate

    def __call__(self, done: int) -> None:
        if self.started is None:
            self.started = time.perf_counter()
        every = 10 if self.tty else max(self.total // 4, 1)
        if done % every and done != self.total:
            return
        rate = (done - 1) / max(time.perf_counter() - self.started, 1e-9)
        self.stream.write(f"\r{self.label}: {done}/{self.total} steps ({rate:.1f} steps/s)"
                          + ("" if self.tty else "\n"))
        self.stream.flush()

    def close(self) -> None:
        if self.tty:
            self.stream.write("\n")


def _log(msg: str) -> None:
    sys.stderr.write(msg + "\n")
    sys.stderr.flush()


def _clean(x):
    """JSON-safe copy (:func:`~dirigid_suite.recording_config._jsonable`) with non-finite floats as
    ``None``, which strict JSON readers accept."""
    return _finite_or_none(_jsonable(x))


def _finite_or_none(x):
    if isinstance(x, dict):
        return {k: _finite_or_none(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_finite_or_none(v) for v in x]
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def _write_json(data: dict, path: pathlib.Path) -> dict:
    data = _clean(data)
    path.write_text(json.dumps(data, indent=1) + "\n")
    return data


def agg_figure(**kwargs):
    """A :class:`matplotlib.figure.Figure` on its own Agg canvas: it draws to files and to pixel
    buffers (``canvas.buffer_rgba()``) with no display and without touching pyplot's backend."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(**kwargs)
    FigureCanvasAgg(fig)
    return fig


class _Figures:
    """The few pyplot calls the figures use, on matplotlib's object API.

    Library code must not switch the process's plotting backend (``matplotlib.use``) under a user's
    notebook: a :class:`matplotlib.figure.Figure` renders to files without pyplot or a backend.
    """

    @staticmethod
    def subplots(*args, figsize=None, layout=None, **kwargs):
        fig = agg_figure(figsize=figsize, layout=layout)
        return fig, fig.subplots(*args, **kwargs)

    @staticmethod
    def figure(figsize=None, dpi=None):
        return agg_figure(figsize=figsize, dpi=dpi)

    @staticmethod
    def imsave(path, image) -> None:
        import matplotlib.image

        matplotlib.image.imsave(path, image)

    @staticmethod
    def close(fig) -> None:
        """Nothing to release: the figure is not registered with pyplot."""


def _pyplot() -> _Figures:
    return _Figures()


class Watched:
    """A controller wrapped to record, call by call, what ``run_episode`` does not: the stretch ratio
    it saw, whether a stretching cone was in its problem and whether one was binding, and its status.
    ``on_reset`` runs right after the episode's reset (the start frame is taken there)."""

    def __init__(self, inner, on_reset=None):
        self.inner, self.on_reset = inner, on_reset
        self.gamma_seen, self.cone_binding, self.statuses = [], [], []
        self.gamma_s = None  # the scene's, from reset()

    @property
    def name(self) -> str:
        return self.inner.name

    @property
    def last_info(self):
        return self.inner.last_info

    def reset(self, scene) -> None:
        self.inner.reset(scene)
        self.gamma_s = scene.gamma_s
        if self.on_reset is not None:
            self.on_reset()

    def __call__(self, observation: dict) -> np.ndarray:
        self.gamma_seen.append(float(observation["stretch_ratio"]))
        action = self.inner(observation)
        info = self.inner.last_info
        self.cone_binding.append(any(n.startswith("cone") for n in info.active_constraints))
        self.statuses.append(info.status)
        return action


def _load(domain: str, task: str, seed: int, d_max: float | None):
    kwargs = {"random": seed, "terminate_on_tear": False}
    if d_max is not None:
        kwargs["d_max"] = d_max
    return dirigid_suite.load(domain, task, task_kwargs=kwargs)


def _run(env, variant: Variant, steps: int, label: str, seed: int, on_reset=None):
    watched = Watched(variant.make(), on_reset=on_reset)
    progress = Progress(label, steps)
    result = run_episode(env, watched, steps=steps, on_step=progress, seed=seed)
    progress.close()
    return result, watched


def _status_counts(statuses) -> dict[str, int]:
    names, counts = np.unique(np.asarray(statuses, dtype=str), return_counts=True)
    return {str(k): int(v) for k, v in zip(names, counts, strict=True)}


def _first(mask) -> int | None:
    idx = np.flatnonzero(mask)
    return int(idx[0]) if len(idx) else None



def format_table(rows) -> str:
    widths = [max(len(str(r[i])) for r in rows) for i in range(len(rows[0]))]
    lines = ["  ".join(str(c).ljust(w) for c, w in zip(r, widths, strict=True)).rstrip() for r in rows]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)


def experiment_main(argv, doc: str, run, table, written: str) -> int:
    """The command line shared by the experiment scripts in ``tools/``.

    Parses ``--out DIR [--seed S] [--quick]``, runs ``run(out, quick=, seed=)``, prints
    ``table(result)`` and says what was ``written``.
    """
    parser = argparse.ArgumentParser(description=doc, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", required=True, help="output folder")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--quick", action="store_true", help=f"{QUICK_STEPS} steps per run (a smoke test)")
    args = parser.parse_args(argv)
    data = run(args.out, quick=args.quick, seed=args.seed)
    print(table(data))
    print(f"wrote {written} in {args.out}")
    return 0
