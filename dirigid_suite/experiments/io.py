"""How the experiments write their results: strict JSON, and the machine a timing was taken on.

:func:`write_json` is the one JSON writer of the experiments and the ``tools/`` scripts: NumPy arrays
and scalars, tuples and dataclasses become plain JSON types, and non-finite floats become ``null``
(strict JSON readers refuse ``NaN``), so that what is returned is exactly what a reader gets back.
"""

from __future__ import annotations

import json
import os
import pathlib
import platform

from dirigid_suite.json_values import jsonable


def write_json(data, path) -> dict:
    """Write ``jsonable(data)`` to ``path`` (indented, a newline at the end) and return it."""
    data = jsonable(data)
    pathlib.Path(path).write_text(json.dumps(data, indent=1) + "\n")
    return data


def append_json_line(record, path) -> None:
    """Append ``jsonable(record)`` as one line to the JSON-lines file ``path`` (on disk at once: an
    interrupted study keeps every episode that ended)."""
    with pathlib.Path(path).open("a") as f:
        f.write(json.dumps(jsonable(record)) + "\n")


def machine_state() -> dict:
    """The conditions a timing was taken under: processor, cores, load, BLAS threads, Python."""
    return {"processor": platform.processor() or platform.machine(), "cpu_count": os.cpu_count(),
            "load_average_1_5_15min": list(os.getloadavg()), "python": platform.python_version(),
            "openblas_threads": os.environ.get("OPENBLAS_NUM_THREADS")}
