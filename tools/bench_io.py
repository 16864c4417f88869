"""What every benchmark script records beside its numbers, and how it writes them."""

from __future__ import annotations

import json
import os
import pathlib


def machine_state() -> dict:
    """The conditions a timing was taken under (BLAS threads, load, cores)."""
    return {"openblas_threads": os.environ.get("OPENBLAS_NUM_THREADS"),
            "load_average_1_5_15min": list(os.getloadavg()), "cpu_count": os.cpu_count()}


def write_results(out: pathlib.Path, name: str, config: dict, results: dict, table: str) -> None:
    """Write ``out/name`` ({"config": config + machine state, "tasks": results}) and print ``table``."""
    path = out / name
    path.write_text(json.dumps({"config": {**config, **machine_state()}, "tasks": results}, indent=1))
    print(table)
    print(f"wrote {path}")
