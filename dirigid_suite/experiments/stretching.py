"""Fig. 7 of the paper: stretching avoidance, the benchmark against the new controller.

:func:`stretching` runs ``rope.wrapping_cylinder`` and ``cloth.passing_single_pole`` (on the cloth
with ``s_s`` = 0.4, 0.6, 0.8) past a tear, at the task's step bound and at the authors'
``d_max = 0.002``; :func:`stretching_table` prints its result.
"""

from __future__ import annotations

import dataclasses
import pathlib

import numpy as np

from controllers.dirigid_pgd import PAPER_OPTIONS
from dirigid_suite.experiments import figures, progress
from dirigid_suite.experiments.instruments import Watched
from dirigid_suite.experiments.io import write_json
from dirigid_suite.experiments.paper_common import (
    BENCHMARK,
    PAPER_QUICK_STEPS,
    STRETCH_TASKS,
    Variant,
    first_index,
    format_table,
    load_task,
    run_variant,
    status_counts,
)

# The paper's controller: its cone only, at the paper's s_s.
PAPER_CONE_ONLY = (("s_s", 0.4), *PAPER_OPTIONS)
AUTHORS_D_MAX = 0.002  # the step bound of the authors' parameter files [m per control step]
STRETCH_VARIANTS = {
    # Fig. 7a: benchmark red, new method (s_s = 0.4) blue.
    # Beside the paper: the paper's cone-only controller (the default adds the stretching rows).
    "rope": (BENCHMARK, Variant("dirigid s_s=0.4", "dirigid", (("s_s", 0.4),), "tab:blue"),
             Variant("dirigid cone-only s_s=0.4", "dirigid", PAPER_CONE_ONLY,
                     "tab:green")),
    # Fig. 7b: benchmark purple; s_s = 0.4 blue, 0.6 red, 0.8 yellow.
    "cloth": (
        dataclasses.replace(BENCHMARK, color="tab:purple"),
        Variant("dirigid s_s=0.4", "dirigid", (("s_s", 0.4),), "tab:blue"),
        Variant("dirigid s_s=0.6", "dirigid", (("s_s", 0.6),), "tab:red"),
        Variant("dirigid s_s=0.8", "dirigid", (("s_s", 0.8),), "goldenrod"),
        Variant("dirigid cone-only s_s=0.4", "dirigid", PAPER_CONE_ONLY,
                     "tab:green"),
    ),
}


def stretch_record(result, watched: Watched, scene, variant: Variant) -> dict:
    """Headline numbers and series of one stretching run."""
    m, dt = result.metrics, scene.dt
    gamma, strain = m["stretch_ratio"], m["max_edge_strain"]
    torn_at = first_index(strain > scene.tear_strain)
    above = gamma > scene.gamma_s
    rec = {
        **variant.record(),
        "steps": result.steps,
        "max_stretch_ratio": float(gamma.max()),
        "final_stretch_ratio": float(gamma[-1]),
        "steps_above_gamma_s": int(above.sum()),
        "first_step_above_gamma_s": None if first_index(above) is None else first_index(above) + 1,
        "max_edge_strain": float(strain.max()),
        "torn": torn_at is not None,
        "first_torn_step": None if torn_at is None else torn_at + 1,
        "first_torn_time_s": None if torn_at is None else (torn_at + 1) * dt,
        "max_penetration_m": float(m["max_penetration"].max()),
        "final_task_error_m": float(m["task_error"][-1]),
        "mean_solve_time_ms": 1e3 * float(m["solve_time_s"].mean()),
        "solver_failures": int(watched.last_info.failures),
        "status_counts": status_counts(watched.statuses),
        "unstable": bool(result.unstable),
        "cone_first_active_step": None,
        "cone_active_steps": None,
        "cone_binding_steps": None,
        "max_stretch_ratio_after_cone": None,
    }
    if variant.controller.startswith("dirigid"):
        seen = np.asarray(watched.gamma_seen)
        on = seen > scene.gamma_s  # the cone enters the problem when the observed gamma exceeds gamma_s
        k = first_index(on)
        rec["cone_active_steps"] = int(on.sum())
        rec["cone_binding_steps"] = int(np.sum(watched.cone_binding))
        if k is not None:
            rec["cone_first_active_step"] = k  # steps done before the first call with a cone
            rec["max_stretch_ratio_after_cone"] = float(max(seen[k], gamma[k:].max()))
    rec["series"] = {"time_s": (np.arange(result.steps) + 1) * dt, "stretch_ratio": gamma,
                     "max_edge_strain": strain}
    return rec


def plot_stretching(task_rec: dict, variants, title: str, path: pathlib.Path) -> None:
    """Gamma (top) and largest edge strain (bottom) against time, thresholds drawn."""
    fig, (ax, ax2) = figures.subplots(8.5, 6.4, 2, 1, sharex=True, gridspec_kw={"height_ratios": (2.2, 1.0)})
    for v in variants:
        run = task_rec["runs"][v.label]
        s = run["series"]
        t = np.asarray(s["time_s"], float)
        ax.plot(t, s["stretch_ratio"], color=v.color, lw=1.3, label=v.label)
        ax2.plot(t, s["max_edge_strain"], color=v.color, lw=1.0)
        if run["torn"]:
            k = run["first_torn_step"] - 1
            ax.plot(t[k], s["stretch_ratio"][k], "x", color=v.color, ms=9, mew=2)
            ax2.plot(t[k], s["max_edge_strain"][k], "x", color=v.color, ms=9, mew=2)
    gs, tear = task_rec["gamma_s"], task_rec["tear_strain"]
    for a in (ax, ax2):
        a.axhline(tear, color="k", ls=":", lw=1.0, label=f"tear strain {tear:g} (edge strain)")
        a.grid(alpha=0.3)
    ax.axhline(gs, color="0.4", ls="--", lw=1.0, label=f"gamma_s = {gs:g}")
    ax.set_ylabel("stretching ratio gamma")
    ax2.set_ylabel("max edge strain")
    ax2.set_xlabel("time [s]")
    ax.set_title(title + "  (x: first tear)")
    ax.legend(loc="upper left", fontsize=8)
    fig.savefig(path, dpi=110)


# ``key -> (d_max override or None for the task's own, label, PNG suffix)``
STRETCH_CONFIGURATIONS = {
    "task_d_max": (None, "task step bound", ""),
    "authors_d_max_0.002": (AUTHORS_D_MAX, "authors' step bound", "_dmax0.002"),
}


def stretch_task(domain: str, task: str, key: str, d_max: float | None, seed: int, quick: bool, bar) -> dict:
    """Every variant of one task in configuration ``key`` (step bound ``d_max``, None: the task's),
    each run counted on ``bar``; the task's record without its figure."""
    name = f"{domain}.{task}"
    runs = {}
    for v in STRETCH_VARIANTS[domain]:
        label = f"[{key}] {name} {v.label}"
        bar.set_postfix_str(f"{label}: building")
        env = load_task(domain, task, seed, d_max)
        steps = PAPER_QUICK_STEPS if quick else env.task.time_limit_steps
        result, watched = run_variant(env, v, steps, label, seed)
        runs[v.label] = stretch_record(result, watched, env.task.scene, v)
        bar.update()
    scene = env.task.scene
    return {"gamma_s": scene.gamma_s, "tear_strain": scene.tear_strain, "d_max": scene.d_max, "dt_s": scene.dt,
            "steps": steps, "runs": runs}


def stretching(out_dir, quick: bool = False, seed: int = 0) -> dict:
    """Fig. 7: gamma against time for the benchmark and the new controller, torn or not; writes
    ``stretching.json`` and ``stretching_{rope,cloth}[_dmax0.002].png`` into ``out_dir``."""
    out = pathlib.Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    configs = {}
    runs = len(STRETCH_CONFIGURATIONS) * sum(len(STRETCH_VARIANTS[d]) for d, _ in STRETCH_TASKS)
    with progress.bar(runs, "stretching (Fig. 7)") as bar:
        for key, (d_max, label, suffix) in STRETCH_CONFIGURATIONS.items():
            tasks = {}
            for domain, task in STRETCH_TASKS:
                name = f"{domain}.{task}"
                tasks[name] = rec = stretch_task(domain, task, key, d_max, seed, quick, bar)
                png = out / f"stretching_{domain}{suffix}.png"
                plot_stretching(rec, STRETCH_VARIANTS[domain], f"{name}: {label} d_max = {rec['d_max']:g} m per step",
                                png)
                rec["png"] = png.name
            configs[key] = {"label": label, "d_max_override": d_max, "tasks": tasks}
    data = {
        "experiment": "stretching (paper Fig. 7)",
        "seed": seed,
        "quick": quick,
        "terminate_on_tear": False,
        "torn_definition": "largest edge length / rest length above the object's tear_strain",
        "cone_definition": "the dirigid stretching cone is in the problem when the observed gamma > gamma_s; "
                           "cone_first_active_step counts the steps done before the first such call",
        "configurations": configs,
    }
    return write_json(data, out / "stretching.json")


def stretching_table(data: dict) -> str:
    rows = [("configuration", "task", "controller", "max gamma", "steps>gs", "torn (step)", "max gamma after cone",
             "max strain", "max pen mm", "final err m", "solve ms", "fail")]
    for key, cfg in data["configurations"].items():
        for name, task in cfg["tasks"].items():
            for label, r in task["runs"].items():
                after = r["max_stretch_ratio_after_cone"]
                rows.append((
                    key, name, label, f"{r['max_stretch_ratio']:.4f}",
                    f"{r['steps_above_gamma_s']}/{r['steps']}",
                    f"yes ({r['first_torn_step']})" if r["torn"] else "no",
                    "-" if after is None else f"{after:.4f} (from {r['cone_first_active_step']})",
                    f"{r['max_edge_strain']:.4f}", f"{1e3 * r['max_penetration_m']:.1f}",
                    f"{r['final_task_error_m']:.3f}", f"{r['mean_solve_time_ms']:.1f}", str(r["solver_failures"]),
                ))
    return format_table(rows)
