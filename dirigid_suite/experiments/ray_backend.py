"""Episodes as Ray tasks (``dirigid compare --backend ray``): on a local Ray runtime or a cluster.

Ray is an optional extra (``pip install -e ".[ray]"``); nothing here imports it before it is asked
for. One task per episode, of one CPU each; results come back as the tasks end, in the order they
end, so the caller can append each row to its CSV at once (as the local process pool does).

What is shipped to a worker: the job (a small frozen dataclass, pickled) and the function that runs
it, pickled *by reference* (module and name, as cloudpickle does for any importable module-level
function). So the package must be importable on every node: installed there (``pip install -e .``
on each machine), or shipped with a Ray ``runtime_env`` (e.g. ``{"working_dir": "."}`` from a
checkout; the simulator's own dependencies must be installed on the nodes either way).

What comes back: the row, the job's output files (per-step series, recordings) as bytes, and what
the episode wrote to stderr (a failed episode's traceback). A worker writes its files into a
temporary folder of its own node and returns them; the driver writes them where the job asked
(a node of a cluster cannot see the driver's output folder).
"""

from __future__ import annotations

import contextlib
import dataclasses
import importlib.util
import io
import logging
import os
import pathlib
import re
import sys
import tempfile
import time
from collections.abc import Callable, Sequence

INSTALL_HINT = '--backend ray needs Ray, an optional extra: pip install -e ".[ray]" (or pip install "ray>=2.10")'
NOT_IMPORTABLE_HINT = ("the package must be importable on every Ray node: pip install it there, or ship it with "
                       "--runtime-env")
# A task whose worker died (a node lost, out of memory) runs again this many times; an episode's own
# failure is a row, not an exception, and is never retried.
RETRIES = 1


class BackendError(RuntimeError):
    """Ray is missing, or cannot be started or reached (nothing has run)."""


def available() -> bool:
    """Whether Ray can be imported (without importing it: 0.3 s)."""
    return importlib.util.find_spec("ray") is not None


def import_ray():
    """The ``ray`` module; :class:`BackendError` saying how to install it when it is missing."""
    try:
        import ray
    except ImportError as exc:
        raise BackendError(INSTALL_HINT) from exc
    return ray


@dataclasses.dataclass
class Runtime:
    """The Ray runtime a sweep runs on: ``cpus`` it offers, ``startup_s`` spent starting or reaching it
    (0 when this process was already connected), ``where`` it is in words (for a progress line)."""

    ray: object
    cpus: float
    startup_s: float
    where: str


@contextlib.contextmanager
def runtime(workers: int | None = None, address: str | None = None, runtime_env: dict | None = None):
    """Ray inside the ``with`` block, as a :class:`Runtime`.

    A runtime this process already started (``ray.init`` by the caller, e.g. a test) is used as it
    is and left running; otherwise ``address`` is reached (``"auto"``: the cluster of this machine's
    ``ray start``; default: ``$RAY_ADDRESS``, as ``ray.init`` reads it) or, without one, a local
    runtime of ``workers`` CPUs is started, and shut down at the end. Ray's own start-up logs are
    kept off the terminal (warnings still show).
    """
    ray = import_ray()
    if ray.is_initialized():
        yield Runtime(ray, ray.cluster_resources().get("CPU", 0.0), 0.0, "already connected")
        return
    # Ray reads RAY_ADDRESS itself, but then refuses num_cpus (a cluster's CPUs are its own).
    address = address or os.environ.get("RAY_ADDRESS") or None
    start = time.perf_counter()
    try:
        ray.init(address=address, num_cpus=None if address else workers, runtime_env=runtime_env,
                 include_dashboard=False, logging_level=logging.WARNING,
                 # Workers' prints would come back prefixed with their pid; an episode's stderr comes
                 # back with its result instead (see run_shipped).
                 log_to_driver=False)
    except (ConnectionError, RuntimeError, ValueError) as exc:
        where = f" at {address}" if address else ""
        raise BackendError(f"cannot start or reach Ray{where}: {exc}".replace("\n", " ")) from exc
    try:
        yield Runtime(ray, ray.cluster_resources().get("CPU", 0.0), time.perf_counter() - start,
                      f"at {address}" if address else "local")
    finally:
        ray.shutdown()


def run_shipped(run: Callable, job, outputs: Sequence[str] = ()) -> tuple[dict, dict[str, bytes], str]:
    """On a worker: ``run(job)``, the job's ``outputs`` fields (output paths) moved into a temporary
    folder; returns ``(row, {path the job asked for: bytes}, what the episode wrote to stderr)``."""
    with tempfile.TemporaryDirectory(prefix="dirigid-") as tmp:
        asked = {name: getattr(job, name) for name in outputs if getattr(job, name)}
        here = {name: str(pathlib.Path(tmp) / f"{name}-{pathlib.Path(path).name}") for name, path in asked.items()}
        log = io.StringIO()
        with contextlib.redirect_stderr(log):
            row = run(dataclasses.replace(job, **here))
        files = {asked[name]: pathlib.Path(path).read_bytes() for name, path in here.items()
                 if pathlib.Path(path).exists()}
    return row, files, log.getvalue()


def task_failure(exc: Exception) -> str:
    """What went wrong with a task that could not run, in one line: the last error line of Ray's
    message (which is a whole traceback, coloured), and the fix when the package is not importable."""
    text = re.sub(r"\x1b\[[0-9;]*m", "", str(exc))
    lines = [line.strip() for line in text.splitlines() if line.strip()]
    errors = [line for line in lines if re.match(r"[\w.]+(Error|Exception|Exit)\b", line)]
    message = f"{type(exc).__name__}: {(errors or lines or [''])[-1]}"
    if "ModuleNotFoundError" in text or "No module named" in text:
        message += f" ({NOT_IMPORTABLE_HINT})"
    return message


def collect(ray, ref, job, failed: Callable) -> dict:
    """The row of the finished task ``ref``, its files written where ``job`` asked; a task that could
    not run (its worker died, the package is not importable there) is ``failed(job, message)``."""
    try:
        row, files, log = ray.get(ref)
    except Exception as exc:  # one lost task must not end the sweep: it becomes a failed row
        print(f"{job}: {exc}", file=sys.stderr)
        return failed(job, task_failure(exc))
    for path, data in files.items():
        pathlib.Path(path).write_bytes(data)
    if log:
        sys.stderr.write(log)
    return row


def run_jobs(rt: Runtime, jobs: Sequence, run: Callable, finished: Callable, failed: Callable,
             outputs: Sequence[str] = ()) -> None:
    """``run(job)`` of every job as a Ray task on ``rt`` (:func:`runtime`), ``finished(row)`` in this
    process as each ends.

    ``run`` must be a module-level function of an importable module (it is shipped by name) and
    return a row; ``failed(job, message)`` makes the row of a task that could not run. ``outputs``
    name the jobs' dataclass fields that are output paths (written here, from the bytes a task
    returns).
    """
    ray = rt.ray
    task = ray.remote(num_cpus=1, max_retries=RETRIES)(run_shipped)
    pending = {task.remote(run, job, tuple(outputs)): job for job in jobs}
    try:
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            for ref in ready:
                finished(collect(ray, ref, pending.pop(ref), failed))
    except BaseException:  # interrupted (Ctrl-C) or the caller failed: stop the tasks still queued
        for ref in pending:
            ray.cancel(ref, force=True)
        raise
