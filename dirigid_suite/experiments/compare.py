"""``dirigid compare``: controllers x tasks x seeds episodes, one CSV row each, and their summaries.

``compare`` runs controllers x tasks x seeds episodes in worker processes and appends one CSV row per
episode as it ends (an interrupted comparison keeps what finished), then plots the headline numbers.

Task ids are ``"domain.task"`` (e.g. ``"rope.wrapping_cylinder"``).
"""

from __future__ import annotations

import concurrent.futures
import csv
import dataclasses
import multiprocessing
import pathlib
import sys
import traceback
from collections.abc import Iterable, Sequence

import numpy as np

from dirigid_suite.experiments import progress
from dirigid_suite.experiments.compare_plots import plot_compare

RESULT_FIELDS = (
    "task", "controller", "seed", "gripper", "max_steps", "steps", "final_task_error", "max_stretch_ratio",
    "max_edge_strain", "max_penetration", "mean_solve_time_ms", "mean_model_evals", "torn", "unstable",
    "success", "wall_time_s", "error",
)


def task_ids(tag: str | None = None) -> tuple[str, ...]:
    """Every registered task id, or those tagged ``tag`` (e.g. ``"control"``, ``"model_accuracy"``)."""
    import dirigid_suite

    tasks = dirigid_suite.ALL_TASKS if tag is None else dirigid_suite.TASKS_BY_TAG.get(tag, ())
    return tuple(f"{d}.{t}" for d, t in tasks)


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
    from dirigid_suite.recording import record_episode
    from dirigid_suite.rollout import run_episode

    row = {"task": ep.task, "controller": ep.controller, "seed": ep.seed, "gripper": ep.gripper,
           "max_steps": "" if ep.steps is None else ep.steps, "error": ""}
    try:
        domain, task = split_task(ep.task)
        env = dirigid_suite.load(domain, task, task_kwargs={"random": ep.seed, "gripper": ep.gripper})
        ctrl = controllers.make(ep.controller)
        if ep.rrd:
            result = record_episode(ep.rrd, env, ctrl, steps=ep.steps, seed=ep.seed)
        else:
            result = run_episode(env, ctrl, steps=ep.steps, seed=ep.seed)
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


def _start_results(csv_path: pathlib.Path, resume: bool, gripper: str, steps: int | None) -> dict:
    """Start ``csv_path`` (a header) or, with ``resume``, keep its rows that did not fail; returns
    the rows that count as done, by ``(task, controller, seed)``.

    Only rows of the same kind of episode (gripper mode, step limit) count as done; rows that failed
    are dropped from the file, their episodes run again.
    """
    if not (resume and csv_path.exists()):
        with open(csv_path, "w", newline="") as f:
            csv.DictWriter(f, RESULT_FIELDS).writeheader()
        return {}
    previous = read_results(csv_path)

    def same_kind(r: dict) -> bool:
        limit = None if r["max_steps"] in ("", None) else int(r["max_steps"])
        return r["gripper"] == gripper and limit == (None if steps is None else int(steps))

    with open(csv_path, "w", newline="") as f:
        writer = csv.DictWriter(f, RESULT_FIELDS)
        writer.writeheader()
        for r in previous:
            if not r["error"]:
                writer.writerow({k: r.get(k, "") for k in RESULT_FIELDS})
    return {(r["task"], r["controller"], int(r["seed"])): r for r in previous if same_kind(r) and not r["error"]}


def _run_jobs(jobs: Sequence[Episode], workers: int, finished) -> None:
    """:func:`run_one` of every job, ``finished(row)`` as each ends (in this process when ``workers``
    is 1 or there is one job, else in ``workers`` spawned processes)."""
    if workers <= 1 or len(jobs) <= 1:
        for job in jobs:
            finished(run_one(job))
        return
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


def _status(row: dict) -> str:
    """One episode's row in a few words (the progress bar's postfix)."""
    head = f"{row['task']} {row['controller']} seed {row['seed']}"
    if row["error"]:
        return f"{head}: error: {row['error']}"
    return (f"{head}: task error {row['final_task_error']:.4g}, max gamma {row['max_stretch_ratio']:.4g}, "
            f"solve {row['mean_solve_time_ms']:.1f} ms")


def compare(controllers: Sequence[str], tasks: Sequence[str], seeds: Sequence[int], steps: int | None = None,
            workers: int = 1, out="compare", record: bool = False, resume: bool = False,
            gripper: str = "floating") -> list[dict]:
    """Run every (task, controller, seed) episode and collect one row each (``RESULT_FIELDS``).

    Rows are appended to ``out/results.csv`` as episodes end, so an interrupted comparison keeps
    what finished; ``resume`` keeps an existing file and skips the episodes it holds. ``workers > 1``
    runs episodes in that many spawned processes. Per-step metrics go to ``out/series/*.npz`` and,
    with ``record``, Rerun recordings to ``out/rrd/*.rrd``. Ends with the plots of :func:`plot_compare`.
    """
    check_controllers(controllers)
    for t in tasks:
        split_task(t)
    out = pathlib.Path(out)
    (out / "series").mkdir(parents=True, exist_ok=True)
    if record:
        (out / "rrd").mkdir(exist_ok=True)
    csv_path = out / "results.csv"
    done = _start_results(csv_path, resume, gripper, steps)
    jobs = [
        Episode(t, c, int(s), steps, gripper,
                rrd=str(out / "rrd" / f"{_slug(t, c, s)}.rrd") if record else None,
                series=str(out / "series" / f"{_slug(t, c, s)}.npz"))
        for t, c, s in episodes(controllers, tasks, seeds) if (t, c, int(s)) not in done
    ]
    rows = list(done.values())
    if done:
        progress.note(f"{len(done)} episodes already in {csv_path} (--resume); "
                      + (f"running the other {len(jobs)}" if jobs else "nothing to run"))

    with progress.bar(len(jobs), "compare", unit="episode") as bar:
        def finished(row: dict) -> None:
            with open(csv_path, "a", newline="") as f:  # reopened per row: on disk as soon as it is known
                csv.DictWriter(f, RESULT_FIELDS).writerow({k: row.get(k, "") for k in RESULT_FIELDS})
            rows.append(row)
            if row["error"]:
                progress.note(_status(row))
            bar.set_postfix_str(_status(row))
            bar.update()

        _run_jobs(jobs, workers, finished)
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
