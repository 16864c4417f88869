"""``dirigid reproduce``: the paper's experiments that this package can run, into ``REPORT.md``.

In order: model accuracy (Fig. 4, 5), then the controller experiments of
:data:`~dirigid_suite.experiments.report.PAPER_PARTS` (held taut, Fig. 7, Fig. 8/9, Table I) or, when
``tasks`` restricts the run, a plain :func:`~dirigid_suite.experiments.compare.compare` on the
control tasks among them. The report sets the measured numbers beside the paper's and says plainly
what was skipped or failed.
"""

from __future__ import annotations

import os
import pathlib
import platform
import time
from collections.abc import Sequence

from dirigid_suite.experiments import progress
from dirigid_suite.experiments.compare import compare, split_task, task_ids
from dirigid_suite.experiments.paper_numbers import MACHINE, TABLE_I_MS
from dirigid_suite.experiments.report import (
    PAPER_PARTS,
    controller_sections,
    guarded,
    model_accuracy_section,
    paper_section,
)

REPRODUCE_CONTROLLERS = ("benchmark", "dirigid", "dirigid_pgd")
# Steps of each compared episode of a shortened ``--tasks`` run (``--quick`` without ``--steps``).
COMPARE_QUICK_STEPS = 60


def comparison(out: pathlib.Path, tasks: Sequence[str], steps: int | None, quick: bool, workers: int,
               seed: int) -> tuple[list[str], list[str], list[str]]:
    """The controllers of :data:`REPRODUCE_CONTROLLERS` compared on the control tasks among ``tasks``
    (into ``out/compare``): report lines, failures and what was skipped."""
    import controllers

    control_tasks = [t for t in TABLE_I_MS if t in tasks]
    if not control_tasks:
        return [], [], []
    ctrls = [c for c in REPRODUCE_CONTROLLERS if c in controllers.available()]
    if "benchmark" not in ctrls or len(ctrls) < 2:
        return [], [], ["Controller comparison (Tables I, II; Fig. 7-9): needs `benchmark` and `dirigid` or "
                        f"`dirigid_pgd`; registered: {', '.join(controllers.available())}."]
    skipped = ["The paper's controller experiments ran as a plain comparison (`--tasks` was given): no runs past "
               "a tear, no s_s or step-bound variants, timing on each controller's own states."]
    ctrl_steps = steps if steps is not None else (COMPARE_QUICK_STEPS if quick else None)
    rows = compare(ctrls, control_tasks, [seed], steps=ctrl_steps, workers=workers, out=out / "compare")
    failed = ["Some controller episodes failed (listed above)."] if any(r.get("error") for r in rows) else []
    missing = [c for c in REPRODUCE_CONTROLLERS if c not in ctrls]
    if missing:
        skipped.append(f"Controllers not registered: {', '.join(missing)}.")
    return controller_sections(rows, ctrls, ctrl_steps), failed, skipped


def _head(seconds: float, shortened: bool, seed: int) -> list[str]:
    import mujoco

    return ["# dirigid: reproduction of Ruan, McConachie and Berenson (IROS 2018)", "",
            f"Written by `dirigid reproduce` in {seconds:.0f} s: {'quick' if shortened else 'full'} run, seed {seed}; "
            f"{platform.machine()}, {os.cpu_count()} CPUs, Python {platform.python_version()}, "
            f"MuJoCo {mujoco.__version__}. Times depend on the machine (the paper: {MACHINE} 3.7 GHz).", ""]


def reproduce(out="reproduce", quick: bool = False, steps: int | None = None, workers: int = 1, seed: int = 0,
              tasks: Sequence[str] | None = None) -> tuple[pathlib.Path, list[str]]:
    """Run the paper's experiments available here and write ``out/REPORT.md``.

    Model accuracy runs full length (it takes seconds) unless ``steps`` caps it. ``quick`` (or
    ``steps``) runs the controller experiments on a few steps: the paper parts' quick mode, or
    ``steps`` / :data:`COMPARE_QUICK_STEPS` steps per compared episode.

    Returns:
        The report's path and the list of parts that failed (empty when all ran or were skipped).
    """
    for t in tasks or ():
        split_task(t)
    out = pathlib.Path(out)
    out.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    shortened = quick or steps is not None
    model_tasks = [t for t in task_ids("model_accuracy") if tasks is None or t in tasks]
    parts = PAPER_PARTS if tasks is None else ()
    body, skipped, failed = [], [], []
    with progress.bar(bool(model_tasks) + len(parts) + (tasks is not None), "reproduce", unit="part") as bar:
        if model_tasks:
            bar.set_postfix_str("model accuracy")
            lines, fails = guarded("Model accuracy (Fig. 4, 5)",
                                   lambda: model_accuracy_section(out, model_tasks, steps, seed))
            body, failed = body + lines, failed + fails
            bar.update()
        for part in parts:
            bar.set_postfix_str(f"{part.name} ({'quick' if shortened else 'full'})")
            lines, fails = guarded(part.title, lambda part=part: paper_section(part, out, shortened, seed))
            body, failed = body + lines, failed + fails
            bar.update()
        if tasks is not None:
            bar.set_postfix_str("comparison")
            lines, fails, skips = comparison(out, tasks, steps, quick, workers, seed)
            body, failed, skipped = body + lines, failed + fails, skipped + skips
            bar.update()
    skipped.append("Physical-robot experiments (Fig. 10, 11) and the Bullet timings of Table II (top rows): "
                   "not reproducible in simulation here.")
    if tasks is not None:
        skipped.append(f"Tasks left out (`--tasks`): {', '.join(t for t in task_ids() if t not in tasks)}.")
    if shortened:
        skipped.append("Shortened run (`--quick` / `--steps`): the controller experiments run a few steps "
                       "(timings on a few states), so their numbers are not comparable with the paper's"
                       + (", and the model-accuracy runs miss later phases." if steps is not None else "."))
    tail = ["## Skipped or not comparable", ""] + [f"- {s}" for s in skipped]
    if failed:
        tail += ["", "## Failed", ""] + [f"- {f}" for f in failed]
    report = out / "REPORT.md"
    report.write_text("\n".join(_head(time.perf_counter() - started, shortened, seed) + body + tail) + "\n")
    return report, failed
