"""Experiments behind ``dirigid compare``, ``dirigid bench`` and ``dirigid reproduce``.

``compare`` runs controllers x tasks x seeds episodes in worker processes and appends one CSV row per
episode as it ends (an interrupted comparison keeps what finished), then plots the headline numbers.
``reproduce`` runs the paper's experiments that this package can run and writes ``REPORT.md``
setting the measured numbers beside the paper's, and saying plainly what was skipped.

Task ids are ``"domain.task"`` (e.g. ``"rope.wrapping_cylinder"``).
"""

from __future__ import annotations

import concurrent.futures
import csv
import dataclasses
import multiprocessing
import os
import pathlib
import platform
import sys
import time
import traceback
from collections.abc import Callable, Iterable, Sequence

import numpy as np

RESULT_FIELDS = (
    "task", "controller", "seed", "gripper", "max_steps", "steps", "final_task_error", "max_stretch_ratio",
    "max_edge_strain", "max_penetration", "mean_solve_time_ms", "mean_model_evals", "torn", "unstable",
    "success", "wall_time_s", "error",
)


def task_ids(tag: str | None = None) -> tuple[str, ...]:
    """Every registered task id, or those tagged ``tag`` (e.g. ``"control"``, ``"model_accuracy"``)."""
    import dirigid_suite

    if tag is None:
        return tuple(f"{d}.{t}" for d, t in dirigid_suite.ALL_TASKS)
    return tuple(f"{d}.{t}" for d in dirigid_suite.TASKS_BY_DOMAIN
                 for t in getattr(dirigid_suite, d).SUITE.tagged(tag))


def split_task(task_id: str) -> tuple[str, str]:
    """``"rope.pull_turn"`` -> ``("rope", "pull_turn")``; ``ValueError`` naming the valid ids."""
    valid = task_ids()
    if task_id not in valid:
        raise ValueError(f"unknown task {task_id!r}; valid: {', '.join(valid)}")
    domain, task = task_id.split(".", 1)
    return domain, task


def check_controllers(names: Iterable[str]) -> None:
    """``ValueError`` naming the registered controllers if any of ``names`` is not one."""
    import controllers

    valid = controllers.available()
    unknown = [n for n in names if n not in valid]
    if unknown:
        raise ValueError(f"unknown controller(s) {', '.join(unknown)}; valid: {', '.join(valid)}")


# -- one episode (runs in a worker process) -----------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class Episode:
    """One episode of a comparison; plain data so that it pickles into a spawned worker.

    ``steps=None`` runs the task's time limit; ``rrd`` / ``series`` are output paths (optional) for a
    Rerun recording and an ``.npz`` of the per-step metrics.
    """

    task: str
    controller: str
    seed: int
    steps: int | None = None
    gripper: str = "floating"
    rrd: str | None = None
    series: str | None = None


def run_one(ep: Episode) -> dict:
    """Run ``ep`` and return its CSV row; a failure is a row with ``error`` set, never an exception."""
    import controllers
    import dirigid_suite
    from dirigid_suite.rollout import run_episode

    row = {"task": ep.task, "controller": ep.controller, "seed": ep.seed, "gripper": ep.gripper,
           "max_steps": "" if ep.steps is None else ep.steps, "error": ""}
    try:
        domain, task = split_task(ep.task)
        env = dirigid_suite.load(domain, task, task_kwargs={"random": ep.seed, "gripper": ep.gripper})
        result = run_episode(env, controllers.make(ep.controller), steps=ep.steps, rrd_path=ep.rrd,
                             seed=ep.seed)
    except Exception as exc:  # one failed episode must not end the comparison
        row["error"] = f"{type(exc).__name__}: {exc}".replace("\n", " ")[:300]
        traceback.print_exc(file=sys.stderr)
        return row
    row.update(result.final())
    evals = result.metrics["model_evals"]
    row["mean_model_evals"] = float(np.mean(evals)) if len(evals) else float("nan")
    if ep.series is not None:
        np.savez_compressed(ep.series, dt=env.task.scene.dt, **result.metrics)
    return row


# -- compare ------------------------------------------------------------------------------------------


def episodes(controllers: Sequence[str], tasks: Sequence[str], seeds: Sequence[int]) -> list[tuple]:
    """``(task, controller, seed)`` for every combination, tasks outermost."""
    return [(t, c, s) for t in tasks for c in controllers for s in seeds]


def _slug(task: str, controller: str, seed: int) -> str:
    return f"{task}__{controller}__seed{seed}"


def read_results(path) -> list[dict]:
    """Rows of a ``results.csv`` (numbers as floats where they parse)."""
    rows = []
    with open(path, newline="") as f:
        for raw in csv.DictReader(f):
            row = {}
            for k, v in raw.items():
                try:
                    row[k] = float(v) if k not in ("task", "controller", "gripper", "error") else v
                except ValueError:
                    row[k] = v
            rows.append(row)
    return rows


def compare(controllers: Sequence[str], tasks: Sequence[str], seeds: Sequence[int], steps: int | None = None,
            workers: int = 1, out="compare", record: bool = False, resume: bool = False,
            gripper: str = "floating", log: Callable[[str], None] | None = None) -> list[dict]:
    """Run every (task, controller, seed) episode and collect one row each (``RESULT_FIELDS``).

    Rows are appended to ``out/results.csv`` as episodes end, so an interrupted comparison keeps
    what finished; ``resume`` keeps an existing file and skips the episodes it holds. ``workers > 1``
    runs episodes in that many spawned processes. Per-step metrics go to ``out/series/*.npz`` and,
    with ``record``, Rerun recordings to ``out/rrd/*.rrd``. Ends with the plots of :func:`plot_compare`.
    """
    check_controllers(controllers)
    for t in tasks:
        split_task(t)
    log = log or (lambda msg: print(msg, file=sys.stderr))
    out = pathlib.Path(out)
    (out / "series").mkdir(parents=True, exist_ok=True)
    if record:
        (out / "rrd").mkdir(exist_ok=True)
    csv_path = out / "results.csv"
    done = {}
    if resume and csv_path.exists():
        done = {(r["task"], r["controller"], int(r["seed"])): r for r in read_results(csv_path) if not r["error"]}
    else:
        with open(csv_path, "w", newline="") as f:
            csv.DictWriter(f, RESULT_FIELDS).writeheader()
    jobs = [
        Episode(t, c, int(s), steps, gripper,
                rrd=str(out / "rrd" / f"{_slug(t, c, s)}.rrd") if record else None,
                series=str(out / "series" / f"{_slug(t, c, s)}.npz"))
        for t, c, s in episodes(controllers, tasks, seeds) if (t, c, int(s)) not in done
    ]
    rows = list(done.values())
    started = time.perf_counter()

    def finished(row: dict) -> None:
        with open(csv_path, "a", newline="") as f:  # reopened per row: on disk as soon as it is known
            csv.DictWriter(f, RESULT_FIELDS).writerow({k: row.get(k, "") for k in RESULT_FIELDS})
        rows.append(row)
        status = f"error: {row['error']}" if row["error"] else (
            f"task error {row['final_task_error']:.4g}, max gamma {row['max_stretch_ratio']:.4g}, "
            f"solve {row['mean_solve_time_ms']:.1f} ms")
        log(f"[{len(rows)}/{len(jobs) + len(done)}] {row['task']} {row['controller']} seed {row['seed']}: "
            f"{status}  ({time.perf_counter() - started:.0f} s)")

    if workers <= 1 or len(jobs) <= 1:
        for job in jobs:
            finished(run_one(job))
    else:
        # spawn: a clean interpreter per worker (MuJoCo and BLAS threads do not survive fork well).
        context = multiprocessing.get_context("spawn")
        with concurrent.futures.ProcessPoolExecutor(max_workers=workers, mp_context=context) as pool:
            futures = [pool.submit(run_one, job) for job in jobs]
            try:
                for future in concurrent.futures.as_completed(futures):
                    finished(future.result())
            except BaseException:
                for future in futures:
                    future.cancel()
                raise
    order = {key: i for i, key in enumerate(episodes(controllers, tasks, [int(s) for s in seeds]))}
    rows.sort(key=lambda r: order.get((r["task"], r["controller"], int(r["seed"])), len(order)))
    plot_compare(rows, out)
    return rows


def summarise(rows: Sequence[dict], metrics: Sequence[str]) -> list[dict]:
    """Mean of ``metrics`` over seeds per (task, controller), failed episodes left out."""
    groups: dict[tuple, list[dict]] = {}
    for r in rows:
        if not r.get("error"):
            groups.setdefault((r["task"], r["controller"]), []).append(r)
    return [{"task": t, "controller": c, "episodes": len(g),
             **{m: float(np.mean([float(r[m]) for r in g])) for m in metrics}} for (t, c), g in groups.items()]


def markdown_table(rows: Sequence[dict], columns: Sequence[str], fmt: str = ".4g") -> str:
    """A markdown table of ``rows`` (floats formatted with ``fmt``)."""

    def cell(v):
        return format(v, fmt) if isinstance(v, float) else str(v)

    lines = ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    lines += ["| " + " | ".join(cell(r.get(c, "")) for c in columns) + " |" for r in rows]
    return "\n".join(lines)


def _figure(width: float = 8.0, height: float = 4.0):
    # The object-oriented API without pyplot: no global state, no GUI backend (Agg canvas).
    from matplotlib.figure import Figure

    return Figure(figsize=(width, height), layout="constrained")


def plot_bars(rows: Sequence[dict], metric: str, path, ylabel: str, line: float | None = None,
              bottom: float | None = None) -> None:
    """Grouped bars of ``metric`` (mean over seeds; dots: single seeds) per task and controller."""
    ok = [r for r in rows if not r.get("error")]
    tasks = list(dict.fromkeys(r["task"] for r in ok))
    ctrls = list(dict.fromkeys(r["controller"] for r in ok))
    fig = _figure(max(6.0, 1.6 * len(tasks) * max(len(ctrls), 1) / 2 + 2), 4.0)
    ax = fig.add_subplot()
    width = 0.8 / max(len(ctrls), 1)
    for j, c in enumerate(ctrls):
        for i, t in enumerate(tasks):
            vals = [float(r[metric]) for r in ok if r["task"] == t and r["controller"] == c]
            if not vals:
                continue
            x = i + (j - (len(ctrls) - 1) / 2) * width
            ax.bar(x, np.mean(vals), width * 0.9, color=f"C{j}", label=c if i == 0 else None)
            ax.plot([x] * len(vals), vals, "k.", ms=4)
    if line is not None:
        ax.axhline(line, color="k", lw=0.8, ls="--")
    if bottom is not None:
        ax.set_ylim(bottom=bottom)
    ax.set_xticks(range(len(tasks)), tasks, rotation=15, ha="right", fontsize=8)
    ax.set_ylabel(ylabel)
    if ctrls:
        ax.legend(fontsize=8)
    fig.savefig(path, dpi=110)


def plot_compare(rows: Sequence[dict], out) -> list[pathlib.Path]:
    """``final_task_error.png`` and ``max_stretch_ratio.png`` in ``out``."""
    out = pathlib.Path(out)
    paths = [out / "final_task_error.png", out / "max_stretch_ratio.png"]
    plot_bars(rows, "final_task_error", paths[0], "final task error [m]")
    plot_bars(rows, "max_stretch_ratio", paths[1], "max stretching ratio gamma", line=1.0, bottom=0.95)
    return paths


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

# Table I of the paper: mean time of one controller call [ms] (i7-8700K), benchmark (BM) and the
# paper's method (NM, its projected-gradient optimiser). Table II, bottom row: model evaluations per
# call of NM.
PAPER_TABLE_I_MS = {
    "rope.wrapping_cylinder": (5.5, 34.2), "rope.matching_zig_path": (5.4, 83.4),
    "cloth.passing_single_pole": (15.3, 236.3), "cloth.covering_two_cylinders": (3.7, 100.8),
}
PAPER_EVALS = {"rope.wrapping_cylinder": 50.72, "rope.matching_zig_path": 143.5,
               "cloth.passing_single_pole": 83.81, "cloth.covering_two_cylinders": 63.32}
# Fig. 4 / 5 are qualitative: the new model's error is lower while pulling, comparable while turning.
PAPER_MODEL_ACCURACY = {"pull": "lower", "turn": "comparable", "pull back": "lower"}
REPRODUCE_CONTROLLERS = ("benchmark", "dirigid", "dirigid_pgd")
QUICK_STEPS = 60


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
    "task_performance": "Paper: both controllers reach about the same configurations (the zig path stops in "
                        "a local minimum, the two cylinders get covered).",
    "bench_controllers": "Paper (i7-8700K): benchmark 5.5, 5.4, 15.3, 3.7 ms per call; new method 34.2, 83.4, "
                         "236.3, 100.8 ms (34-236 ms) with 50.7, 143.5, 83.8, 63.3 model evaluations per call.",
}
PAPER_PARTS = (  # (section title, function and table names in dirigid_suite.paper_experiments)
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
