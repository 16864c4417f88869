"""``dirigid compare``: controller variants x tasks x seeds episodes, one CSV row each, and their summaries.

``compare`` runs variants x tasks x seeds episodes in worker processes (a local process pool, or Ray
tasks: :mod:`.ray_backend`) and appends one CSV row per episode as it ends (an interrupted comparison
keeps what finished), then plots the headline numbers. A variant is a controller with some of its
options (:mod:`.sweeps`): the controllers named run with their defaults, a parameter grid adds one
variant per combination of its values.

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

from dirigid_suite.experiments import progress, ray_backend, sweeps
from dirigid_suite.experiments.compare_plots import plot_compare

# The columns of results.csv; the options a grid sweeps get one column each after "variant"
# (result_fields). "options" holds all of a row's options as JSON: the resume key.
RESULT_FIELDS = (
    "task", "controller", "variant", "seed", "gripper", "max_steps", "steps", "final_task_error",
    "max_stretch_ratio", "max_edge_strain", "max_penetration", "mean_solve_time_ms", "mean_model_evals", "torn",
    "unstable", "success", "wall_time_s", "error", "options",
)
# Columns that differ between two runs of one episode (they measure the machine, not the episode).
WALL_CLOCK_FIELDS = ("mean_solve_time_ms", "wall_time_s")
TEXT_FIELDS = ("task", "controller", "variant", "gripper", "error", "options")
# What an existing results.csv needs for --resume (files from before grids lack "variant" and "options").
RESUME_FIELDS = ("task", "controller", "seed", "gripper", "max_steps", "error")
BACKENDS = ("local", "ray")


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


def result_fields(options: Sequence[str] = ()) -> tuple[str, ...]:
    """``RESULT_FIELDS`` with a column per swept option after ``"variant"``; ``ValueError`` if an
    option is named like one of them (its column would be ambiguous)."""
    clash = sorted(set(options) & set(RESULT_FIELDS))
    if clash:
        raise ValueError(f"cannot sweep option(s) {', '.join(clash)}: results.csv has columns of that name")
    at = RESULT_FIELDS.index("variant") + 1
    return RESULT_FIELDS[:at] + tuple(options) + RESULT_FIELDS[at:]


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
    Rerun recording and an ``.npz`` of the per-step metrics; ``options`` the controller's options,
    ``(name, value)`` pairs sorted by name (:attr:`.sweeps.Variant.options`).
    """

    task: str
    controller: str
    seed: int
    steps: int | None = None
    gripper: str = "floating"
    rrd: str | None = None
    series: str | None = None
    options: tuple[tuple[str, object], ...] = ()

    @property
    def variant(self) -> sweeps.Variant:
        return sweeps.Variant(self.controller, self.options)


def failed_row(ep: Episode, message: str) -> dict:
    """The row of an episode that failed with ``message`` (cut to one line of 300 characters)."""
    variant = ep.variant
    return {"task": ep.task, "controller": ep.controller, "variant": variant.label, **dict(ep.options),
            "seed": ep.seed, "gripper": ep.gripper, "max_steps": "" if ep.steps is None else ep.steps,
            "error": message.replace("\n", " ")[:300], "options": variant.key}


def run_one(ep: Episode) -> dict:
    """Run ``ep`` and return its CSV row; a failure is a row with ``error`` set, never an exception."""
    import controllers
    import dirigid_suite
    from dirigid_suite.recording import record_episode
    from dirigid_suite.rollout import run_episode

    row = failed_row(ep, "")
    try:
        domain, task = split_task(ep.task)
        env = dirigid_suite.load(domain, task, task_kwargs={"random": ep.seed, "gripper": ep.gripper})
        ctrl = controllers.make(ep.controller, **dict(ep.options))
        if ep.rrd:
            result = record_episode(ep.rrd, env, ctrl, steps=ep.steps, seed=ep.seed)
        else:
            result = run_episode(env, ctrl, steps=ep.steps, seed=ep.seed)
    except Exception as exc:  # one failed episode must not end the comparison
        traceback.print_exc(file=sys.stderr)
        return failed_row(ep, f"{type(exc).__name__}: {exc}")
    row.update(result.final())
    evals = result.metrics["model_evals"]
    row["mean_model_evals"] = float(np.mean(evals)) if len(evals) else float("nan")
    if ep.series is not None:
        np.savez_compressed(ep.series, dt=env.task.scene.dt, **result.metrics)
    return row


# -- compare ------------------------------------------------------------------------------------------


def episodes(controllers: Sequence, tasks: Sequence[str], seeds: Sequence[int]) -> list[tuple]:
    """``(task, controller, seed)`` for every combination, tasks outermost (``controllers`` may be
    names or :class:`~.sweeps.Variant` s)."""
    return [(t, c, s) for t in tasks for c in controllers for s in seeds]


def episode_key(task: str, variant: sweeps.Variant, seed: int) -> tuple[str, str, str, int]:
    """What identifies an episode in ``results.csv`` (with the gripper and step limit, see
    :func:`start_results`): task, controller, options (canonical JSON), seed."""
    return task, variant.controller, variant.key, int(seed)


def row_episode_key(row: dict) -> tuple[str, str, str, int]:
    """:func:`episode_key` of a results row (no options: a row from before grids, the defaults)."""
    return row["task"], row["controller"], sweeps.row_key(row), int(float(row["seed"]))


def _slug(task: str, variant: sweeps.Variant, seed: int) -> str:
    # File names: dirigid[k_g=2,s_s=0.4] -> dirigid-k_g=2-s_s=0.4 (quotes, spaces, slashes as "_").
    plain = variant.label.replace("[", "-").replace("]", "").replace(",", "-")
    label = "".join(ch if ch.isalnum() or ch in "._=-()" else "_" for ch in plain)
    return f"{task}__{label}__seed{seed}"


def parse_row(raw: dict) -> dict:
    """A ``results.csv`` row as text -> numbers as floats where they parse (the text columns kept)."""
    row = {}
    for k, v in raw.items():
        try:
            row[k] = float(v) if k not in TEXT_FIELDS else v
        except (TypeError, ValueError):
            row[k] = v
    return row


def read_results(path) -> list[dict]:
    """Rows of a ``results.csv`` (numbers as floats where they parse)."""
    with open(path, newline="") as f:
        return [parse_row(raw) for raw in csv.DictReader(f)]


def check_results_file(csv_path) -> None:
    """``ValueError`` if ``csv_path`` exists and is not a results file that ``--resume`` can continue
    (files from before grids are: they lack only the ``variant`` and ``options`` columns)."""
    if not pathlib.Path(csv_path).exists():
        return
    with open(csv_path, newline="") as f:
        header = csv.DictReader(f).fieldnames or ()
    missing = [c for c in RESUME_FIELDS if c not in header]
    if missing:
        raise ValueError(f"--resume: {csv_path} is not a results file of dirigid compare (no column "
                         f"{', '.join(missing)}); move it away or run without --resume")


def _read_for_resume(csv_path: pathlib.Path) -> list[dict]:
    """The rows of ``csv_path`` as text, the columns of a file from before grids filled in (variant:
    the controller, options: none); ``ValueError`` if it is not a results file of ``compare``."""
    check_results_file(csv_path)
    with open(csv_path, newline="") as f:
        rows = list(csv.DictReader(f))
    for r in rows:
        r["variant"] = r.get("variant") or r["controller"]
        r["options"] = r.get("options") or sweeps.options_json({})
    return rows


def start_results(csv_path: pathlib.Path, resume: bool, gripper: str, steps: int | None,
                  options: Sequence[str] = ()) -> tuple[dict, tuple[str, ...]]:
    """Start ``csv_path`` (a header) or, with ``resume``, keep its rows that did not fail.

    Returns the rows that count as done, by :func:`row_episode_key`, and the columns written: those
    of :func:`result_fields` for the swept ``options`` and for the options of the rows kept. Only rows
    of the same kind of episode (gripper mode, step limit) count as done; rows that failed are
    dropped from the file, their episodes run again.
    """
    if not (resume and csv_path.exists()):
        fields = result_fields(sorted(options))
        with open(csv_path, "w", newline="") as f:
            csv.DictWriter(f, fields).writeheader()
        return {}, fields
    kept = [r for r in _read_for_resume(csv_path) if not r["error"]]
    fields = result_fields(sorted({*options, *(k for r in kept for k in sweeps.row_options(r))}))

    def same_kind(r: dict) -> bool:
        limit = None if r["max_steps"] in ("", None) else int(float(r["max_steps"]))
        return r["gripper"] == gripper and limit == (None if steps is None else int(steps))

    # Rewritten from the text read (not the numbers parsed): integers stay integers.
    with open(csv_path, "w", newline="") as f:
        writer = csv.DictWriter(f, fields)
        writer.writeheader()
        for r in kept:
            writer.writerow({k: r.get(k, "") for k in fields} | _option_cells(r))
    return {row_episode_key(r): parse_row(r) for r in kept if same_kind(r)}, fields


def _option_cells(row: dict) -> dict:
    """A row's option columns, from its ``options`` JSON (tuples, read back as lists, as tuples)."""
    return {k: tuple(v) if isinstance(v, list) else v for k, v in sweeps.row_options(row).items()}


def _run_local(jobs: Sequence[Episode], workers: int, finished) -> None:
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


def _run_ray(jobs: Sequence[Episode], workers: int, finished, address: str | None,
             runtime_env: dict | None) -> None:
    """:func:`run_one` of every job as a Ray task (:mod:`.ray_backend`), ``finished(row)`` as each ends."""
    with ray_backend.runtime(workers, address, runtime_env) as rt:
        progress.note(f"Ray ({rt.where}): {rt.cpus:g} CPUs, ready in {rt.startup_s:.1f} s")
        ray_backend.run_jobs(rt, jobs, run_one, finished, failed_row, outputs=("rrd", "series"))


def _status(row: dict) -> str:
    """One episode's row in a few words (the progress bar's postfix)."""
    head = f"{row['task']} {sweeps.row_label(row)} seed {row['seed']}"
    if row["error"]:
        return f"{head}: error: {row['error']}"
    return (f"{head}: task error {row['final_task_error']:.4g}, max gamma {row['max_stretch_ratio']:.4g}, "
            f"solve {row['mean_solve_time_ms']:.1f} ms")


def check_backend(backend: str) -> None:
    """``ValueError`` for an unknown backend, :class:`~.ray_backend.BackendError` if it is Ray and
    Ray is not installed."""
    if backend not in BACKENDS:
        raise ValueError(f"unknown backend {backend!r}; valid: {', '.join(BACKENDS)}")
    if backend == "ray" and not ray_backend.available():
        raise ray_backend.BackendError(ray_backend.INSTALL_HINT)


def compare(controllers: Sequence[str], tasks: Sequence[str], seeds: Sequence[int], steps: int | None = None,
            workers: int = 1, out="compare", record: bool = False, resume: bool = False,
            gripper: str = "floating", grid: sweeps.Grid | None = None, backend: str = "local",
            address: str | None = None, runtime_env: dict | None = None) -> list[dict]:
    """Run every (task, variant, seed) episode and collect one row each (:func:`result_fields`).

    The variants are ``controllers`` with their defaults and, for ``grid`` (``{controller: {option:
    values}}``), one per combination of its values (:func:`.sweeps.variants`); everything is checked
    before any episode runs (``ValueError``). Rows are appended to ``out/results.csv`` as episodes
    end, so an interrupted comparison keeps what finished; ``resume`` keeps an existing file and
    skips the episodes it holds (same task, controller, options, seed, gripper and step limit).
    ``backend="local"`` runs episodes in this process or ``workers`` spawned ones; ``"ray"`` as Ray
    tasks, on a local runtime of ``workers`` CPUs or the cluster at ``address`` (``runtime_env``
    passed to ``ray.init``). Per-step metrics go to ``out/series/*.npz`` and, with ``record``,
    Rerun recordings to ``out/rrd/*.rrd``. Ends with the plots of :func:`plot_compare`.
    """
    check_controllers([*controllers, *(grid or {})])
    for t in tasks:
        split_task(t)
    check_backend(backend)
    variants = sweeps.variants(controllers, grid)
    if not variants:
        raise ValueError("no controller to run: name one in controllers or grid")
    result_fields(sweeps.option_names(variants))  # a clash fails here, before the CSV is touched
    seeds = [int(s) for s in seeds]
    out = pathlib.Path(out)
    (out / "series").mkdir(parents=True, exist_ok=True)
    if record:
        (out / "rrd").mkdir(exist_ok=True)
    csv_path = out / "results.csv"
    done, fields = start_results(csv_path, resume, gripper, steps, sweeps.option_names(variants))
    jobs = [
        Episode(t, v.controller, s, steps, gripper,
                rrd=str(out / "rrd" / f"{_slug(t, v, s)}.rrd") if record else None,
                series=str(out / "series" / f"{_slug(t, v, s)}.npz"), options=v.options)
        for t, v, s in episodes(variants, tasks, seeds) if episode_key(t, v, s) not in done
    ]
    rows = list(done.values())
    if done:
        progress.note(f"{len(done)} episodes already in {csv_path} (--resume); "
                      + (f"running the other {len(jobs)}" if jobs else "nothing to run"))

    with progress.bar(len(jobs), "compare", unit="episode") as bar:
        def finished(row: dict) -> None:
            with open(csv_path, "a", newline="") as f:  # reopened per row: on disk as soon as it is known
                csv.DictWriter(f, fields).writerow({k: row.get(k, "") for k in fields})
            rows.append(row)
            if row["error"]:
                progress.note(_status(row))
            bar.set_postfix_str(_status(row))
            bar.update()

        if backend == "ray" and jobs:
            _run_ray(jobs, workers, finished, address, runtime_env)
        else:
            _run_local(jobs, workers, finished)
    order = {episode_key(t, v, s): i for i, (t, v, s) in enumerate(episodes(variants, tasks, seeds))}
    rows.sort(key=lambda r: order.get(row_episode_key(r), len(order)))
    plot_compare(rows, out)
    return rows


def summarise(rows: Sequence[dict], metrics: Sequence[str]) -> list[dict]:
    """Mean of ``metrics`` over seeds per (task, variant), failed episodes left out; each summary
    names its ``controller`` and ``variant`` (:func:`.sweeps.row_label`: the controller's name when
    it ran with its defaults)."""
    groups: dict[tuple, list[dict]] = {}
    for r in rows:
        if not r.get("error"):
            groups.setdefault((r["task"], r["controller"], sweeps.row_label(r)), []).append(r)
    return [{"task": t, "controller": c, "variant": v, "episodes": len(g),
             **{m: float(np.mean([float(r[m]) for r in g])) for m in metrics}} for (t, c, v), g in groups.items()]


def markdown_table(rows: Sequence[dict], columns: Sequence[str], fmt: str = ".4g") -> str:
    """A markdown table of ``rows`` (floats formatted with ``fmt``)."""

    def cell(v):
        return format(v, fmt) if isinstance(v, float) else str(v)

    lines = ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    lines += ["| " + " | ".join(cell(r.get(c, "")) for c in columns) + " |" for r in rows]
    return "\n".join(lines)
