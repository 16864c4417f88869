"""Fig. 4 and 5 of the paper: model accuracy on the pull-turn tasks under the scripted command.

:func:`model_accuracy` runs ``rope.pull_turn`` and ``cloth.pull_turn`` with the ``scripted``
controller and scores, at every step, the directional-rigidity model (with obstacle projection) and
the diminishing-rigidity benchmark against the simulated displacement (RMS over points:
:mod:`dirigid_suite.experiments.model_error`). It writes ``model_accuracy.json`` (per object and
phase: mean RMS error of each model and their ratio, plus the per-step series) and
``model_accuracy_{rope,cloth}.png``; :func:`model_accuracy_table` prints it and :func:`verdict`
reads a ratio the way the paper's qualitative figures do.
"""

from __future__ import annotations

import dataclasses
import pathlib
from collections.abc import Sequence

import numpy as np

import controllers
import dirigid_suite
from dirigid_suite.experiments import figures, progress
from dirigid_suite.experiments.io import write_json
from dirigid_suite.experiments.model_error import ModelErrorTrace, model_errors, paper_models

MODEL_TASKS = ("rope.pull_turn", "cloth.pull_turn")
MODELS = ("directional", "diminishing")
LABELS = {
    "directional": "directional rigidity (new model)",
    "diminishing": "diminishing rigidity (benchmark)",
}
COLORS = {"directional": "tab:blue", "diminishing": "tab:red"}
PHASE_COLORS = ("#f2f2f2", "#dde8f4", "#f4e6d8", "#e3f0dc")
NO_PHASE = "(none)"  # the phase key of steps after the script (the controller has no phase label)
COMPARABLE = 1.25  # model errors within this factor of each other count as comparable


def verdict(ratio: float | None) -> str:
    """``"lower"``, ``"comparable"`` or ``"higher"`` for an error ratio directional / diminishing
    (``"-"`` when there is none)."""
    if ratio is None or not np.isfinite(ratio):
        return "-"
    return "lower" if ratio < 1 / COMPARABLE else ("comparable" if ratio <= COMPARABLE else "higher")


def _ratio(directional: float, diminishing: float) -> float:
    return directional / diminishing if diminishing > 0 else float("nan")


def ratio_text(ratio: float | None, digits: int, width: int = 0) -> str:
    """``ratio`` with ``digits`` decimals right-aligned in ``width`` (``"-"`` for None: JSON's NaN)."""
    return f"{'-':>{width}}" if ratio is None else f"{ratio:{width}.{digits}f}"


def run_task(task_id: str, seed: int, steps: int | None) -> tuple[ModelErrorTrace, dict]:
    """Score both models on ``task_id`` (``"domain.task"``); the trace and the models' parameters."""
    domain, task = task_id.split(".", 1)
    env = dirigid_suite.load(domain, task, task_kwargs={"random": seed})
    entries = paper_models(env.task.scene)
    total = env.task.time_limit_steps if steps is None else min(steps, env.task.time_limit_steps)
    with progress.steps(total, task_id) as bar:
        trace = model_errors(env, controllers.make("scripted"), entries, steps=total, observers=(bar,))
    params = {
        e.name: {"class": type(e.model).__name__, **dataclasses.asdict(e.model),
                 "obstacle_projection": e.obstacles is not None}
        for e in entries
    }
    return trace, params


def _norms(commands: np.ndarray) -> np.ndarray:
    """``(T, 6G)`` commands -> ``(T,)`` largest per-gripper 6-vector norm."""
    return np.linalg.norm(commands.reshape(len(commands), -1, 6), axis=2).max(axis=1)


def phase_summary(trace: ModelErrorTrace) -> dict:
    """Per phase: step range, times [s], mean RMS errors [m], ratio, and how much of the command ran."""
    means = trace.phase_means()
    labels = np.array(trace.phases, dtype=object)
    req, exe = _norms(trace.requested), _norms(trace.commands)
    out = {}
    for label, row in means.items():
        idx = np.flatnonzero(labels == label)
        out[label or NO_PHASE] = {
            "steps": row["steps"],
            "first_step": int(idx[0]),
            "last_step": int(idx[-1]),
            "start_s": float(idx[0] * trace.dt),
            "end_s": float((idx[-1] + 1) * trace.dt),
            **{f"{m}_mean_rms_m": row[m] for m in MODELS},
            "ratio_directional_over_diminishing": _ratio(row["directional"], row["diminishing"]),
            "simulated_mean_rms_m": row["simulated_rms"],
            "requested_command_norm": float(np.mean(req[idx])),
            "executed_command_norm": float(np.mean(exe[idx])),
        }
    return out


def object_record(trace: ModelErrorTrace, params: dict) -> dict:
    """The JSON record of one object: summary per phase and overall, and the per-step series."""
    overall = {f"{m}_mean_rms_m": float(np.mean(trace.errors[m])) for m in MODELS}
    overall["ratio_directional_over_diminishing"] = _ratio(overall["directional_mean_rms_m"],
                                                           overall["diminishing_mean_rms_m"])
    return {
        "task": trace.task,
        "dt_s": trace.dt,
        "steps": trace.steps,
        "models": params,
        "phases": phase_summary(trace),
        "overall": overall,
        "max_stretch_ratio": float(np.max(trace.stretch_ratio)),
        "max_penetration_m": float(np.max(trace.max_penetration)),
        "series": {
            "time_s": trace.times,
            "phase": list(trace.phases),
            **{f"{m}_rms_m": trace.errors[m] for m in MODELS},
            "simulated_rms_m": trace.simulated_rms,
            "stretch_ratio": trace.stretch_ratio,
            "max_penetration_m": trace.max_penetration,
        },
    }


def plot_trace(trace: ModelErrorTrace, path: pathlib.Path) -> None:
    """Error vs time for both models, phases shaded and labelled (the manner of Fig. 4/5)."""
    fig, ax = figures.subplots(9, 4.4)
    t = trace.times
    top = 1.15 * 1e3 * max(float(np.max(trace.errors[m])) for m in MODELS)
    for n, (label, start, stop) in enumerate(trace.phase_segments()):
        t0, t1 = start * trace.dt, stop * trace.dt
        ax.axvspan(t0, t1, color=PHASE_COLORS[n % len(PHASE_COLORS)], zorder=0)
        ax.text(0.5 * (t0 + t1), 0.97 * top, label or "(no phase)", ha="center", va="top", fontsize=10)
    ax.plot(t, 1e3 * trace.simulated_rms, color="0.55", lw=0.8, ls=":",
            label="simulated motion (error of a no-motion model)")
    for m in MODELS:
        ax.plot(t, 1e3 * trace.errors[m], color=COLORS[m], lw=1.1, label=LABELS[m])
    ax.set_xlim(0.0, float(t[-1]) if len(t) else 1.0)
    ax.set_ylim(0.0, top)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("RMS prediction error per step [mm]")
    ax.set_title(f"{trace.task}: RMS model prediction error (scripted gripper motion)")
    fig.legend(loc="outside lower center", ncol=3, fontsize=8, frameon=False)
    ax.grid(alpha=0.3)
    fig.savefig(path, dpi=130)


def model_accuracy(out_dir, tasks: Sequence[str] = MODEL_TASKS, steps: int | None = None, seed: int = 0) -> dict:
    """Fig. 4, 5: both models scored on each of ``tasks`` (``"domain.task"``, one per object kind;
    at most ``steps`` steps each, default the task's whole script); writes ``model_accuracy.json``
    and ``model_accuracy_<kind>.png`` into ``out_dir`` and returns what the JSON holds."""
    out = pathlib.Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    records = {}
    for task_id in progress.each(tasks, "model accuracy (Fig. 4, 5)", "task"):
        trace, params = run_task(task_id, seed, steps)
        records[trace.kind] = object_record(trace, params)
        plot_trace(trace, out / f"model_accuracy_{trace.kind}.png")
    data = {
        "seed": seed,
        "controller": "scripted",
        "error": "per step, RMS over points of |predicted - simulated displacement| [m]",
        "objects": records,
    }
    return write_json(data, out / "model_accuracy.json")


def model_accuracy_table(data: dict) -> str:
    """One row per object and phase: mean RMS errors [mm] and the ratio directional / diminishing."""
    head = f"{'object':<7} {'phase':<10} {'steps':>5} {'directional':>12} {'diminishing':>12} " \
           f"{'ratio':>6} {'sim. motion':>12} {'exec/req':>8}"
    lines = ["mean RMS prediction error per step [mm]; ratio = directional / diminishing; sim. motion: RMS "
             "simulated displacement; exec/req: executed / requested command norm (clipped to d_max)",
             head, "-" * len(head)]
    for kind, rec in data["objects"].items():
        rows = list(rec["phases"].items()) + [("all", {**rec["overall"], "steps": rec["steps"]})]
        for label, row in rows:
            sim = row.get("simulated_mean_rms_m")
            sim_text = f"{1e3 * sim:12.3f}" if sim is not None else f"{'':>12}"
            if "requested_command_norm" in row and row["requested_command_norm"] > 0:
                sim_text += f" {row['executed_command_norm'] / row['requested_command_norm']:8.2f}"
            errs = " ".join(f"{1e3 * row[f'{m}_mean_rms_m']:12.3f}" for m in MODELS)
            ratio = row["ratio_directional_over_diminishing"]
            lines.append(f"{kind:<7} {label:<10} {row['steps']:>5} {errs} {ratio_text(ratio, 3, 6)} {sim_text}")
    return "\n".join(lines)
