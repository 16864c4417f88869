"""Wall time of one sweep on the local process pool and on a local Ray runtime (``tools/sweep_backends.py``).

The same ``compare`` (controllers x tasks x seeds, ``steps`` each) runs in one process on the same
machine, alternately on the local pool of ``workers`` spawned processes (into ``out/local0``,
``out/local1`` ...) and as Ray tasks on a local runtime of ``workers`` CPUs started for each run
(``out/ray0`` ...). Ray's start (``ray.init``) and shutdown are timed apart from its sweep; the
pool's start (spawning and importing) is inside its time, as a user sees it. Every run's rows are
compared on every column but the wall-clock ones: the backends must give the same numbers.
"""

from __future__ import annotations

import pathlib
import time
from collections.abc import Sequence

from dirigid_suite.experiments import ray_backend
from dirigid_suite.experiments.compare import WALL_CLOCK_FIELDS, compare
from dirigid_suite.experiments.io import machine_state, write_json


def same_numbers(a: Sequence[dict], b: Sequence[dict]) -> bool:
    """Whether two comparisons' rows agree on every column but :data:`WALL_CLOCK_FIELDS`."""

    def episode(row: dict) -> dict:
        return {k: v for k, v in row.items() if k not in WALL_CLOCK_FIELDS}

    return [episode(r) for r in a] == [episode(r) for r in b]


def time_local(out, controllers, tasks, seeds, steps: int, workers: int) -> tuple[dict, list[dict]]:
    """One sweep on the local pool: ``({"backend", "wall_s"}, rows)``; ``wall_s`` [s] includes the
    pool's start (spawning the workers and their imports)."""
    start = time.perf_counter()
    rows = compare(controllers, tasks, seeds, steps=steps, workers=workers, out=out)
    return {"backend": "local", "wall_s": time.perf_counter() - start}, rows


def time_ray(out, controllers, tasks, seeds, steps: int, workers: int) -> tuple[dict, list[dict]]:
    """One sweep on a local Ray runtime of ``workers`` CPUs, started for it: ``({"backend", "wall_s",
    "startup_s", "sweep_s", "shutdown_s", "cpus"}, rows)``, times in seconds (``wall_s`` the three)."""
    start = time.perf_counter()
    with ray_backend.runtime(workers) as rt:
        started = time.perf_counter()
        rows = compare(controllers, tasks, seeds, steps=steps, workers=workers, out=out, backend="ray")
        swept = time.perf_counter()
    ended = time.perf_counter()
    return {"backend": "ray", "wall_s": ended - start, "startup_s": rt.startup_s, "sweep_s": swept - started,
            "shutdown_s": ended - swept, "cpus": rt.cpus}, rows


def sweep_backends(out, controllers: Sequence[str], tasks: Sequence[str], seeds: Sequence[int], steps: int,
                   workers: int = 2, repeats: int = 2) -> dict:
    """Time the sweep on both backends, alternately (local, Ray, local, Ray ...: a shared machine's
    load falls on both alike), ``repeats`` times each; writes and returns ``out/sweep_backends.json``.

    ``runs``: each run's times (:func:`time_local`, :func:`time_ray`); ``best``: each backend's
    fastest ``wall_s``; ``same_numbers``: whether every run's rows agree with the first one's.
    """
    out = pathlib.Path(out)
    runs, first, same, errors = [], None, True, 0
    for i in range(repeats):
        for backend, timed in (("local", time_local), ("ray", time_ray)):
            run, rows = timed(out / f"{backend}{i}", controllers, tasks, seeds, steps, workers)
            runs.append(run)
            first = rows if first is None else first
            same = same and same_numbers(first, rows)
            errors += sum(bool(r["error"]) for r in rows)
    best = {b: min(r["wall_s"] for r in runs if r["backend"] == b) for b in ("local", "ray")}
    data = {
        "sweep": {"controllers": list(controllers), "tasks": list(tasks), "seeds": list(seeds), "steps": steps,
                  "workers": workers, "episodes": len(first), "repeats": repeats},
        "runs": runs, "best": best, "errors": errors, "same_numbers": same, "machine": machine_state(),
    }
    return write_json(data, out / "sweep_backends.json")


def sweep_backends_table(data: dict) -> str:
    """The result of :func:`sweep_backends` in a few lines."""
    s = data["sweep"]
    lines = [f"sweep: {len(s['controllers'])} x {len(s['tasks'])} x {len(s['seeds'])} = {s['episodes']} episodes of "
             f"{s['steps']} steps ({', '.join(s['controllers'])} on {', '.join(s['tasks'])}, seeds "
             f"{','.join(map(str, s['seeds']))}), {s['workers']} workers, in the order run:"]
    for r in data["runs"]:
        if r["backend"] == "local":
            lines.append(f"  local pool:  {r['wall_s']:6.1f} s")
        else:
            lines.append(f"  Ray (local): {r['wall_s']:6.1f} s = start {r['startup_s']:.1f} + sweep {r['sweep_s']:.1f}"
                         f" + shutdown {r['shutdown_s']:.1f} ({r['cpus']:g} CPUs)")
    lines.append(f"best: local {data['best']['local']:.1f} s, Ray {data['best']['ray']:.1f} s; same numbers on all "
                 f"runs: {data['same_numbers']}; failed episodes: {data['errors']}")
    return "\n".join(lines)
