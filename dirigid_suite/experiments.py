"""Experiments behind ``dirigid compare``, ``dirigid bench`` and ``dirigid reproduce``.

``compare`` runs controllers x tasks x seeds episodes in worker processes and appends one CSV row per
episode as it ends (an interrupted comparison keeps what finished), then plots the headline numbers.
``reproduce`` runs the paper's experiments that this package can run and writes ``REPORT.md``
setting the measured numbers beside the paper's, and saying plainly what was skipped.

Task ids are ``"domain.task"`` (e.g. ``"rope.wrapping_cylinder"``).

``compare`` is :mod:`dirigid_suite.comparison` (its figures: :mod:`dirigid_suite.comparison_plots`) and
the report's sections are :mod:`dirigid_suite.reproduce_report`; this module runs ``bench`` and
``reproduce`` and is where the command line finds all three.
"""

from __future__ import annotations

import os
import pathlib
import platform
import sys
import time
import traceback
from collections.abc import Callable, Sequence

from dirigid_suite.comparison import (
    RESULT_FIELDS,
    Episode,
    check_controllers,
    compare,
    episodes,
    markdown_table,
    read_results,
    run_one,
    split_task,
    summarise,
    task_ids,
)
from dirigid_suite.comparison_plots import plot_bars, plot_compare
from dirigid_suite.reproduce_report import (
    COMPARABLE,
    PAPER_EVALS,
    PAPER_MODEL_ACCURACY,
    PAPER_NOTES,
    PAPER_PARTS,
    PAPER_TABLE_I_MS,
    _controller_sections,
    _model_accuracy,
    _paper_sections,
)

__all__ = [
    "COMPARABLE", "PAPER_EVALS", "PAPER_MODEL_ACCURACY", "PAPER_NOTES", "PAPER_PARTS", "PAPER_TABLE_I_MS",
    "QUICK_STEPS", "REPRODUCE_CONTROLLERS", "RESULT_FIELDS", "Episode", "bench", "check_controllers", "compare",
    "episodes", "markdown_table", "plot_bars", "plot_compare", "read_results", "reproduce", "run_one", "split_task",
    "summarise", "task_ids",
]


# -- bench --------------------------------------------------------------------------------------------


def bench(tasks: Sequence[str], steps: int = 100, seed: int = 0) -> list[dict]:
    """Wall time of ``steps`` control steps of each task with the ``zero`` controller.

    Returns rows with ``reset_s``, ``step_ms`` (controller + simulation + observation),
    ``steps_per_s`` and ``realtime_factor`` (control period / wall time per step).
    """
    import controllers
    import dirigid_suite

    rows = []
    for task_id in tasks:
        domain, task = split_task(task_id)
        env = dirigid_suite.load(domain, task, task_kwargs={"random": seed, "time_limit_steps": 10**9,
                                                            "terminate_on_tear": False})
        ctrl = controllers.make("zero")
        t0 = time.perf_counter()
        ts = env.reset()
        ctrl.reset(env.task.scene)
        t1 = time.perf_counter()
        for _ in range(steps):
            ts = env.step(ctrl(ts.observation))
        per_step = (time.perf_counter() - t1) / max(steps, 1)
        rows.append({"task": task_id, "points": env.task.scene.num_points, "steps": steps,
                     "reset_s": t1 - t0, "step_ms": 1e3 * per_step, "steps_per_s": 1.0 / per_step,
                     "realtime_factor": env.task.scene.dt / per_step})
    return rows


# -- reproduce ----------------------------------------------------------------------------------------

REPRODUCE_CONTROLLERS = ("benchmark", "dirigid", "dirigid_pgd")
QUICK_STEPS = 60


def _importable(module: str) -> bool:
    import importlib

    try:
        importlib.import_module(module)
    except ImportError:
        return False
    return True


def reproduce(out="reproduce", quick: bool = False, steps: int | None = None, workers: int = 1, seed: int = 0,
              tasks: Sequence[str] | None = None,
              log: Callable[[str], None] | None = None) -> tuple[pathlib.Path, list[str]]:
    """Run the paper's experiments available here and write ``out/REPORT.md``.

    In order: model accuracy (``dirigid_suite.model_error``, if importable; full length unless
    ``steps`` caps it, it takes seconds), then the controller experiments: the functions of
    ``dirigid_suite.paper_experiments`` (Fig. 7-9, Table I) if importable and ``tasks`` is not given,
    else a :func:`compare` of ``benchmark`` against ``dirigid`` / ``dirigid_pgd`` (if registered) on
    the control tasks. ``quick`` (or ``steps``) runs the controller experiments on a few steps:
    ``paper_experiments``' quick mode, or ``steps`` / ``QUICK_STEPS`` steps per compared episode.

    Returns:
        The report's path and the list of parts that failed (empty when all ran or were skipped).
    """
    import controllers

    log = log or (lambda msg: print(msg, file=sys.stderr))
    for t in tasks or ():
        split_task(t)
    model_tasks = [t for t in task_ids("model_accuracy") if tasks is None or t in tasks]
    control_tasks = [t for t in PAPER_TABLE_I_MS if tasks is None or t in tasks]
    out = pathlib.Path(out)
    out.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    body, skipped, failed = [], [], []
    if not _importable("dirigid_suite.model_error"):
        skipped.append("Model accuracy (Fig. 4, 5): `dirigid_suite.model_error` is not available.")
    elif model_tasks:
        try:
            body += _model_accuracy(out, model_tasks, steps, seed, log)
        except Exception as exc:  # the report says what failed instead of losing the other parts
            failed.append(f"Model accuracy (Fig. 4, 5) failed: {type(exc).__name__}: {exc}")
            traceback.print_exc(file=sys.stderr)
    ctrls = [c for c in REPRODUCE_CONTROLLERS if c in controllers.available()]
    shortened = quick or steps is not None
    if tasks is None and _importable("dirigid_suite.paper_experiments"):
        lines, fails = _paper_sections(out, shortened, seed, log)
        body, failed = body + lines, failed + fails
    elif control_tasks and "benchmark" in ctrls and len(ctrls) > 1:
        why = "`--tasks` was given" if tasks is not None else "`dirigid_suite.paper_experiments` is not available"
        skipped.append(f"The paper's controller experiments ran as a plain comparison ({why}): no runs past a "
                       "tear, no s_s or step-bound variants, timing on each controller's own states.")
        ctrl_steps = steps if steps is not None else (QUICK_STEPS if quick else None)
        rows = compare(ctrls, control_tasks, [seed], steps=ctrl_steps, workers=workers,
                       out=out / "compare", log=log)
        body += _controller_sections(rows, ctrls, ctrl_steps)
        if any(r.get("error") for r in rows):
            failed.append("Some controller episodes failed (listed above).")
        missing = [c for c in REPRODUCE_CONTROLLERS if c not in ctrls]
        if missing:
            skipped.append(f"Controllers not registered: {', '.join(missing)}.")
    elif control_tasks:
        skipped.append("Controller comparison (Tables I, II; Fig. 7-9): needs `benchmark` and `dirigid` or "
                       f"`dirigid_pgd`; registered: {', '.join(controllers.available())}.")
    skipped.append("Physical-robot experiments (Fig. 10, 11) and the Bullet timings of Table II (top rows): "
                   "not reproducible in simulation here.")
    if tasks is not None:
        skipped.append(f"Tasks left out (`--tasks`): {', '.join(t for t in task_ids() if t not in tasks)}.")
    if shortened:
        skipped.append("Shortened run (`--quick` / `--steps`): the controller experiments run a few steps "
                       "(timings on a few states), so their numbers are not comparable with the paper's"
                       + (", and the model-accuracy runs miss later phases." if steps is not None else "."))
    import mujoco

    head = ["# dirigid: reproduction of Ruan, McConachie and Berenson (IROS 2018)", "",
            f"Written by `dirigid reproduce` in {time.perf_counter() - started:.0f} s: "
            f"{'quick' if shortened else 'full'} run, seed {seed}; "
            f"{platform.machine()}, {os.cpu_count()} CPUs, Python {platform.python_version()}, "
            f"MuJoCo {mujoco.__version__}. Times depend on the machine (the paper: i7-8700K 3.7 GHz).", ""]
    tail = ["## Skipped or not comparable", ""] + [f"- {s}" for s in skipped]
    if failed:
        tail += ["", "## Failed", ""] + [f"- {f}" for f in failed]
    report = out / "REPORT.md"
    report.write_text("\n".join(head + body + tail) + "\n")
    return report, failed
