"""Figures of a comparison (:mod:`dirigid_suite.experiments.figures`)."""

from __future__ import annotations

import pathlib
from collections.abc import Sequence

import numpy as np

from dirigid_suite.experiments import figures
from dirigid_suite.experiments.sweeps import row_label


def variant_color(j: int, count: int):
    """The colour of the ``j``-th of ``count`` variants: matplotlib's ten cycle colours, tab20 beyond
    ten (the cycle would repeat: a grid's variants must stay told apart)."""
    if count <= 10:
        return f"C{j}"
    from matplotlib import colormaps

    return colormaps["tab20"](j % 20)


def plot_bars(rows: Sequence[dict], metric: str, path, ylabel: str, line: float | None = None,
              bottom: float | None = None, task_lines: dict[str, float] | None = None,
              task_line_label: str = "") -> None:
    """Grouped bars of ``metric`` (mean over seeds; dots: single seeds) per task and controller
    variant (legend: :func:`~dirigid_suite.experiments.sweeps.row_label`, e.g. ``dirigid[s_s=0.6]``);
    ``line`` a dashed line across, ``task_lines`` a red one over each task's group."""
    ok = [r for r in rows if not r.get("error")]
    tasks = list(dict.fromkeys(r["task"] for r in ok))
    ctrls = list(dict.fromkeys(row_label(r) for r in ok))
    # Wider with more bars, up to a page: a large grid gets thinner bars rather than a 40-inch figure.
    fig = figures.figure(min(max(6.0, 1.6 * len(tasks) * max(len(ctrls), 1) / 2 + 2), 16.0), 4.0)
    ax = fig.add_subplot()
    width = 0.8 / max(len(ctrls), 1)
    for j, c in enumerate(ctrls):
        label = c  # on the variant's first bar (it may have no row on the first task)
        for i, t in enumerate(tasks):
            vals = [float(r[metric]) for r in ok if r["task"] == t and row_label(r) == c]
            if not vals:
                continue
            x = i + (j - (len(ctrls) - 1) / 2) * width
            ax.bar(x, np.mean(vals), width * 0.9, color=variant_color(j, len(ctrls)), label=label)
            label = None
            ax.plot([x] * len(vals), vals, "k.", ms=4)
    if line is not None:
        ax.axhline(line, color="k", lw=0.8, ls="--")
    for i, t in enumerate(tasks):
        if task_lines and t in task_lines:
            ax.hlines(task_lines[t], i - 0.45, i + 0.45, color="tab:red", lw=1.2,
                      label=task_line_label if i == 0 else None)
    if bottom is not None:
        ax.set_ylim(bottom=bottom)
    ax.set_xticks(range(len(tasks)), tasks, rotation=15, ha="right", fontsize=8)
    ax.set_ylabel(ylabel)
    if len(ctrls) > 6:  # a grid's long labels: beside the axes, not over the bars
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), ncol=1 + len(ctrls) // 16)
    elif ctrls:
        ax.legend(fontsize=8)
    fig.savefig(path, dpi=110)


def _gamma_s(rows: Sequence[dict]) -> dict[str, float]:
    """Each registered task's gamma_s (the stretching threshold the plot is read against)."""
    import dirigid_suite

    out = {}
    for task in dict.fromkeys(r["task"] for r in rows):
        domain, _, name = task.partition(".")
        try:
            out[task] = dirigid_suite.scene_spec(domain, name).gamma_s
        except ValueError:  # not a registered task
            continue
    return out


def plot_compare(rows: Sequence[dict], out) -> list[pathlib.Path]:
    """``final_task_error.png`` and ``max_stretch_ratio.png`` in ``out``."""
    out = pathlib.Path(out)
    paths = [out / "final_task_error.png", out / "max_stretch_ratio.png"]
    plot_bars(rows, "final_task_error", paths[0], "final task error [m]")
    plot_bars(rows, "max_stretch_ratio", paths[1], "max stretching ratio gamma", line=1.0, bottom=0.95,
              task_lines=_gamma_s(rows), task_line_label="gamma_s")
    return paths
