"""The samples of timed controller calls and their statistics, shared by the replayed-state timing
(:mod:`dirigid_suite.experiments.timing`) and the own-loop timing
(:mod:`dirigid_suite.experiments.closed_loop_timing`)."""

from __future__ import annotations

import numpy as np

from dirigid_suite.experiments.paper_common import status_counts


def new_samples(labels) -> dict:
    """Per label, empty lists of ``wall_ms``, ``solve_ms``, ``model_evals``, ``iterations``, ``status``."""
    return {n: {"wall_ms": [], "solve_ms": [], "model_evals": [], "iterations": [], "status": []} for n in labels}


def add_call(samples: dict, wall_s: float, info) -> None:
    """Append one call to a label's ``samples``: its wall time [s] and the controller's ``last_info``."""
    samples["wall_ms"].append(1e3 * wall_s)
    samples["solve_ms"].append(1e3 * info.solve_time_s)
    samples["model_evals"].append(info.model_evals)
    samples["iterations"].append(info.iterations)
    samples["status"].append(info.status)


def summarize(s: dict, failures: int) -> dict:
    """Statistics of one controller's samples (times in ms)."""
    wall = np.asarray(s["wall_ms"])
    mean = float(wall.mean())
    return {
        "calls": len(wall), "mean_ms": mean, "median_ms": float(np.median(wall)),
        "p95_ms": float(np.percentile(wall, 95)), "max_ms": float(wall.max()),
        "p95_over_mean": float(np.percentile(wall, 95)) / mean,
        "mean_solve_time_ms": float(np.mean(s["solve_ms"])),
        "mean_model_evals": float(np.mean(s["model_evals"])),
        "mean_iterations": float(np.mean(s["iterations"])),
        "failures": int(failures),
        "status_counts": status_counts(s["status"]),
    }
