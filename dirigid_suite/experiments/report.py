"""The sections of ``REPORT.md`` written by ``dirigid reproduce``, with the paper's numbers beside them
(:mod:`dirigid_suite.experiments.paper_numbers`)."""

from __future__ import annotations

import dataclasses
import pathlib
import sys
import traceback
from collections.abc import Callable, Sequence

from dirigid_suite.experiments import hold_taut
from dirigid_suite.experiments.compare import summarise
from dirigid_suite.experiments.model_accuracy import COMPARABLE, NO_PHASE, model_accuracy, ratio_text, verdict
from dirigid_suite.experiments.paper_numbers import (
    MACHINE,
    MODEL_ACCURACY,
    MODEL_EVALS,
    STRETCHING_NOTE,
    TABLE_I_MS,
    TABLE_I_NOTE,
    TASK_PERFORMANCE_NOTE,
)
from dirigid_suite.experiments.stretching import stretching, stretching_table
from dirigid_suite.experiments.task_performance import task_performance, task_performance_table
from dirigid_suite.experiments.timing import bench_controllers, bench_table


def guarded(title: str, make_lines: Callable[[], list[str]]) -> tuple[list[str], list[str]]:
    """``(make_lines(), [])``, or ``([], [why it failed])`` with the traceback on stderr: the report
    says what failed instead of losing the other parts."""
    try:
        return make_lines(), []
    except Exception as exc:
        traceback.print_exc(file=sys.stderr)
        return [], [f"{title} failed: {type(exc).__name__}: {exc}"]


# -- model accuracy (Fig. 4, 5) -----------------------------------------------------------------------


def model_accuracy_section(out: pathlib.Path, tasks: Sequence[str], steps: int | None, seed: int) -> list[str]:
    """Fig. 4 / 5 run into ``out`` (:func:`~dirigid_suite.experiments.model_accuracy.model_accuracy`):
    the report section, per-phase RMS error of both models beside the paper's verdict."""
    data = model_accuracy(out, tasks, steps, seed)
    lines = ["## Model accuracy (paper Fig. 4 and 5)", "",
             "RMS over points of |predicted - simulated displacement| per step, mean over each phase of the",
             f"scripted pull / turn / pull back (`scripted` controller, seed {seed}). The paper's figures are",
             "qualitative: the directional-rigidity model is better while pulling and comparable while turning.",
             "", "| task | phase | steps | directional [mm] | diminishing [mm] | ratio | measured | paper |",
             "|---|---|---|---|---|---|---|---|"]
    figures = []
    for kind, rec in data["objects"].items():
        for phase, row in rec["phases"].items():
            ratio = row["ratio_directional_over_diminishing"]
            lines.append(f"| `{rec['task']}` | {'-' if phase == NO_PHASE else phase} | {row['steps']} | "
                         f"{1e3 * row['directional_mean_rms_m']:.3f} | {1e3 * row['diminishing_mean_rms_m']:.3f} | "
                         f"{ratio_text(ratio, 2)} | {verdict(ratio)} | {MODEL_ACCURACY.get(phase, '-')} |")
        figures.append(f"![{rec['task']}](model_accuracy_{kind}.png)")
    lines += ["", f"Ratio: directional / diminishing; measured: lower (< {1 / COMPARABLE:.2f}), comparable "
              f"(up to {COMPARABLE:g}x either way) or higher.", ""] + figures + [""]
    return lines


# -- a plain comparison (reproduce --tasks) -----------------------------------------------------------


def controller_sections(rows: list[dict], ctrls: Sequence[str], steps: int | None) -> list[str]:
    """One table of the compared episodes beside the paper's Table I times and Table II evaluations."""
    metrics = ("steps", "mean_solve_time_ms", "mean_model_evals", "max_stretch_ratio", "torn", "final_task_error")
    mean = {(r["task"], r["controller"]): r for r in summarise(rows, metrics)}
    limit = "each task's full time limit" if steps is None else f"at most {steps} steps per episode"
    lines = ["## Controllers (paper Table I, Table II evaluations, Fig. 7-9)", "",
             f"`dirigid compare` of {', '.join(ctrls)} on the control tasks, {limit}. Paper columns: Table I",
             f"({MACHINE}; BM for `benchmark`, the new method for the others) and Table II's evaluations.", "",
             "| task | controller | steps | solve ms | paper ms | model evals | paper evals | max gamma | torn | "
             "final task error |", "|" + "---|" * 10]
    for t in TABLE_I_MS:
        for c in ctrls:
            r = mean.get((t, c))
            if r is None:
                continue
            bm, nm = TABLE_I_MS[t]
            paper_ms, paper_evals = (bm, "-") if c == "benchmark" else (nm, f"{MODEL_EVALS[t]:.1f}")
            lines.append(f"| `{t}` | {c} | {r['steps']:.0f} | {r['mean_solve_time_ms']:.1f} | {paper_ms:.1f} | "
                         f"{r['mean_model_evals']:.1f} | {paper_evals} | {r['max_stretch_ratio']:.3f} | "
                         f"{r['torn']:.0f} | {r['final_task_error']:.4g} |")
    lines += ["", "![final task error](compare/final_task_error.png)",
              "![max stretching ratio](compare/max_stretch_ratio.png)", ""]
    failed = [r for r in rows if r.get("error")]
    lines += [f"- failed: `{r['task']}` `{r['controller']}` seed {r['seed']}: {r['error']}" for r in failed]
    return lines + [""]


# -- the paper's controller experiments (Fig. 7-9, Table I) -------------------------------------------


@dataclasses.dataclass(frozen=True)
class PaperPart:
    """One experiment of the report: ``run(out_dir, quick=, seed=) -> data`` writes ``json`` (and its
    figures) into ``out_dir`` (``name``: its folder), ``table(data)`` prints the result, ``note``
    says what to compare it with."""

    name: str
    title: str
    run: Callable[..., dict]
    table: Callable[[dict], str]
    note: str
    json: str


PAPER_PARTS = (
    PaperPart("hold_taut_experiment", "Held taut, grippers still (physical fidelity, beyond the paper)",
              hold_taut.hold_taut_experiment, hold_taut.hold_table, hold_taut.NOTE, "hold_taut.json"),
    PaperPart("stretching", "Stretching avoidance (paper Fig. 7)", stretching, stretching_table, STRETCHING_NOTE,
              "stretching.json"),
    PaperPart("task_performance", "Task performance (paper Fig. 8 and 9)", task_performance,
              task_performance_table, TASK_PERFORMANCE_NOTE, "task_performance.json"),
    PaperPart("bench_controllers", "Computation time per controller call (paper Table I, Table II evaluations)",
              bench_controllers, bench_table, TABLE_I_NOTE, "bench_controllers.json"),
)


def paper_section(part: PaperPart, out: pathlib.Path, quick: bool, seed: int) -> list[str]:
    """Run ``part`` into ``out/<name>``: its report section, measured table and figures."""
    folder = out / part.name
    text = part.table(part.run(folder, quick=quick, seed=seed))
    figures = [f"![{p.stem}]({part.name}/{p.name})" for p in sorted(folder.glob("*.png"))]
    return [f"## {part.title}", "", part.note, "", f"Measured (`{part.name}/{part.json}` has every number):",
            "", "```", text, "```", "", *figures, ""]
