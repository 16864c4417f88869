"""The sections of ``REPORT.md`` written by ``dirigid reproduce``, with the paper's numbers beside them."""

from __future__ import annotations

import pathlib
import sys
import traceback
from collections.abc import Sequence

from dirigid_suite.comparison import split_task, summarise
from dirigid_suite.comparison_plots import _figure
from dirigid_suite.paper_timing import PAPER_MODEL_EVALS, PAPER_TABLE_I_S

# Table I of the paper: mean time of one controller call [ms] (i7-8700K), benchmark (BM) and the
# paper's method (NM, its projected-gradient optimiser); Table II, bottom row: model evaluations per
# call of NM. One copy of the numbers, in paper_timing.
PAPER_TABLE_I_MS = {
    task: (round(1e3 * PAPER_TABLE_I_S["benchmark"][task], 6), round(1e3 * PAPER_TABLE_I_S["new_method"][task], 6))
    for task in PAPER_TABLE_I_S["benchmark"]
}
PAPER_EVALS = PAPER_MODEL_EVALS
# Fig. 4 / 5 are qualitative: the new model's error is lower while pulling, comparable while turning.
PAPER_MODEL_ACCURACY = {"pull": "lower", "turn": "comparable", "pull back": "lower"}

COMPARABLE = 1.25  # model errors within this factor of each other count as comparable


def _verdict(ratio: float) -> str:
    return "lower" if ratio < 1 / COMPARABLE else ("comparable" if ratio <= COMPARABLE else "higher")


def _model_accuracy(out: pathlib.Path, tasks: Sequence[str], steps: int | None, seed: int, log) -> list[str]:
    """Fig. 4 / 5: per-phase RMS error of both models on the pull-turn tasks; the report section."""
    import controllers
    import dirigid_suite
    from dirigid_suite import model_error

    lines = ["## Model accuracy (paper Fig. 4 and 5)", "",
             "RMS over points of |predicted - simulated displacement| per step, mean over each phase of the",
             f"scripted pull / turn / pull back (`scripted` controller, seed {seed}). The paper's figures are",
             "qualitative: the directional-rigidity model is better while pulling and comparable while turning.",
             "", "| task | phase | steps | directional [mm] | diminishing [mm] | ratio | measured | paper |",
             "|---|---|---|---|---|---|---|---|"]
    figures = []
    for task_id in tasks:
        domain, task = split_task(task_id)
        log(f"model accuracy: {task_id}")
        env = dirigid_suite.load(domain, task, task_kwargs={"random": seed})
        trace = model_error.model_errors(env, controllers.make("scripted"),
                                         model_error.paper_models(env.task.scene), steps=steps)
        for phase, row in trace.phase_means().items():
            ratio = row["directional"] / row["diminishing"] if row["diminishing"] > 0 else float("nan")
            lines.append(f"| `{task_id}` | {phase or '-'} | {row['steps']} | {1e3 * row['directional']:.3f} | "
                         f"{1e3 * row['diminishing']:.3f} | {ratio:.2f} | {_verdict(ratio)} | "
                         f"{PAPER_MODEL_ACCURACY.get(phase, '-')} |")
        fig = _figure(8.0, 3.6)
        ax = fig.add_subplot()
        for j, (name, err) in enumerate(trace.errors.items()):
            ax.plot(trace.times, 1e3 * err, color=f"C{j}", label=name)
        ax.set_xlabel("time [s]")
        ax.set_ylabel("RMS error [mm]")
        ax.set_title(task_id, fontsize=9)
        ax.legend(fontsize=8)
        fig.savefig(out / f"model_accuracy_{domain}.png", dpi=110)
        figures.append(f"![{task_id}](model_accuracy_{domain}.png)")
    lines += ["", f"Ratio: directional / diminishing; measured: lower (< {1 / COMPARABLE:.2f}), comparable "
              f"(up to {COMPARABLE:g}x either way) or higher.", ""] + figures + [""]
    return lines


def _controller_sections(rows: list[dict], ctrls: Sequence[str], steps: int | None) -> list[str]:
    """One table of the compared episodes beside the paper's Table I times and Table II evaluations."""
    metrics = ("steps", "mean_solve_time_ms", "mean_model_evals", "max_stretch_ratio", "torn", "final_task_error")
    mean = {(r["task"], r["controller"]): r for r in summarise(rows, metrics)}
    limit = "each task's full time limit" if steps is None else f"at most {steps} steps per episode"
    lines = ["## Controllers (paper Table I, Table II evaluations, Fig. 7-9)", "",
             f"`dirigid compare` of {', '.join(ctrls)} on the control tasks, {limit}. Paper columns: Table I",
             "(i7-8700K; BM for `benchmark`, the new method for the others) and Table II's evaluations.", "",
             "| task | controller | steps | solve ms | paper ms | model evals | paper evals | max gamma | torn | "
             "final task error |", "|" + "---|" * 10]
    for t in PAPER_TABLE_I_MS:
        for c in ctrls:
            r = mean.get((t, c))
            if r is None:
                continue
            bm, nm = PAPER_TABLE_I_MS[t]
            paper_ms, paper_evals = (bm, "-") if c == "benchmark" else (nm, f"{PAPER_EVALS[t]:.1f}")
            lines.append(f"| `{t}` | {c} | {r['steps']:.0f} | {r['mean_solve_time_ms']:.1f} | {paper_ms:.1f} | "
                         f"{r['mean_model_evals']:.1f} | {paper_evals} | {r['max_stretch_ratio']:.3f} | "
                         f"{r['torn']:.0f} | {r['final_task_error']:.4g} |")
    lines += ["", "![final task error](compare/final_task_error.png)",
              "![max stretching ratio](compare/max_stretch_ratio.png)", ""]
    failed = [r for r in rows if r.get("error")]
    lines += [f"- failed: `{r['task']}` `{r['controller']}` seed {r['seed']}: {r['error']}" for r in failed]
    return lines + [""]


PAPER_NOTES = {
    "stretching": "Paper: the benchmark's gamma keeps growing past gamma_s (rope 1.1, cloth 1.1667; the cloth "
                  "tears after about 2 s) while the new controller's (s_s = 0.4) stays near it; on the cloth "
                  "s_s = 0.4, 0.6 and 0.8 all level off before a tear.",
    "hold_taut_experiment": "Not in the paper: the object is driven taut against the obstacle, then held "
                            "still for 100 steps. Goal: gamma's range <= 0.01, 95th-percentile vertex speed "
                            "over the last 50 steps <= 0.02 m/s, no tear.",
    "task_performance": "Paper: both controllers reach about the same configurations (the zig path stops in "
                        "a local minimum, the two cylinders get covered).",
    "bench_controllers": "Paper (i7-8700K): benchmark 5.5, 5.4, 15.3, 3.7 ms per call; new method 34.2, 83.4, "
                         "236.3, 100.8 ms (34-236 ms) with 50.7, 143.5, 83.8, 63.3 model evaluations per call.",
}
PAPER_PARTS = (  # (section title, function and table names in dirigid_suite.paper_experiments)
    ("Held taut, grippers still (physical fidelity, beyond the paper)", "hold_taut_experiment", "hold_table"),
    ("Stretching avoidance (paper Fig. 7)", "stretching", "stretching_table"),
    ("Task performance (paper Fig. 8 and 9)", "task_performance", "task_performance_table"),
    ("Computation time per controller call (paper Table I, Table II evaluations)", "bench_controllers",
     "bench_table"),
)


def _paper_sections(out: pathlib.Path, quick: bool, seed: int, log) -> tuple[list[str], list[str]]:
    """Fig. 7-9 and Table I through ``dirigid_suite.paper_experiments``: report lines and failures."""
    from dirigid_suite import paper_experiments

    lines, failed = [], []
    for title, name, table in PAPER_PARTS:
        log(f"{name} ({'quick' if quick else 'full'})")
        try:
            data = getattr(paper_experiments, name)(out / name, quick=quick, seed=seed)
            text = getattr(paper_experiments, table)(data)
        except Exception as exc:  # the report says what failed instead of losing the other parts
            failed.append(f"{title} failed: {type(exc).__name__}: {exc}")
            traceback.print_exc(file=sys.stderr)
            continue
        figures = [f"![{p.stem}]({name}/{p.name})" for p in sorted((out / name).glob("*.png"))]
        lines += [f"## {title}", "", PAPER_NOTES[name], "", f"Measured (`{name}/{name}.json` has every number):",
                  "", "```", text, "```", "", *figures, ""]
    return lines, failed
