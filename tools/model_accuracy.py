"""Model accuracy on the pull-turn tasks (the paper's Fig. 4 and 5).

Runs ``rope.pull_turn`` and ``cloth.pull_turn`` with the scripted controller and scores, at every
step, the directional-rigidity model (with obstacle projection) and the diminishing-rigidity
benchmark against the simulated displacement (RMS over points: ``model_error``).

    python tools/model_accuracy.py --out results/model_accuracy [--steps N] [--seed S]

Writes ``model_accuracy.json`` (per object and phase: mean RMS error of each model and their ratio,
plus the per-step series) and ``model_accuracy_rope.png``, ``model_accuracy_cloth.png``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import pathlib
import sys
import time

import numpy as np

import controllers
import dirigid_suite
from dirigid_suite.model_error import ModelErrorTrace, model_errors, paper_models

OBJECTS = ("rope", "cloth")
MODELS = ("directional", "diminishing")
LABELS = {
    "directional": "directional rigidity (new model)",
    "diminishing": "diminishing rigidity (benchmark)",
}
COLORS = {"directional": "tab:blue", "diminishing": "tab:red"}
PHASE_COLORS = ("#f2f2f2", "#dde8f4", "#f4e6d8", "#e3f0dc")


class Progress:
    """A one-line progress display on stderr (redrawn in place on a terminal, sparse otherwise)."""

    def __init__(self, name: str, total: int, stream=sys.stderr):
        self.name, self.total, self.stream = name, total, stream
        self.tty = stream.isatty()
        self.started = None  # at the first step, so that the reset does not count in the rate

    def __call__(self, done: int) -> None:
        if self.started is None:
            self.started = time.perf_counter() - 1e-9
        every = 10 if self.tty else max(self.total // 5, 1)
        if done % every and done != self.total:
            return
        rate = (done - 1) / max(time.perf_counter() - self.started, 1e-9)
        end = "" if self.tty else "\n"
        self.stream.write(f"\r{self.name}: {done}/{self.total} steps ({rate:.0f} steps/s){end}")
        self.stream.flush()

    def close(self) -> None:
        if self.tty:
            self.stream.write("\n")


def run_object(kind: str, seed: int, steps: int | None) -> tuple[ModelErrorTrace, dict]:
    """Score both models on ``<kind>.pull_turn``; returns the trace and the models' parameters."""
    env = dirigid_suite.load(kind, "pull_turn", task_kwargs={"random": seed})
    entries = paper_models(env.task.scene)
    total = env.task.time_limit_steps if steps is None else min(steps, env.task.time_limit_steps)
    progress = Progress(f"{kind}.pull_turn", total)
    trace = model_errors(env, controllers.make("scripted"), entries, steps=total, on_step=progress)
    progress.close()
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
        out[label or "(none)"] = {
            "steps": row["steps"],
            "first_step": int(idx[0]),
            "last_step": int(idx[-1]),
            "start_s": float(idx[0] * trace.dt),
            "end_s": float((idx[-1] + 1) * trace.dt),
            **{f"{m}_mean_rms_m": row[m] for m in MODELS},
            "ratio_directional_over_diminishing": row["directional"] / row["diminishing"],
            "simulated_mean_rms_m": row["simulated_rms"],
            "requested_command_norm": float(np.mean(req[idx])),
            "executed_command_norm": float(np.mean(exe[idx])),
        }
    return out


def object_record(trace: ModelErrorTrace, params: dict) -> dict:
    """The JSON record of one object: summary per phase and overall, and the per-step series."""
    overall = {f"{m}_mean_rms_m": float(np.mean(trace.errors[m])) for m in MODELS}
    overall["ratio_directional_over_diminishing"] = (
        overall["directional_mean_rms_m"] / overall["diminishing_mean_rms_m"]
    )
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
            "time_s": trace.times.tolist(),
            "phase": list(trace.phases),
            **{f"{m}_rms_m": trace.errors[m].tolist() for m in MODELS},
            "simulated_rms_m": trace.simulated_rms.tolist(),
            "stretch_ratio": trace.stretch_ratio.tolist(),
            "max_penetration_m": trace.max_penetration.tolist(),
        },
    }


def plot_trace(trace: ModelErrorTrace, path: pathlib.Path) -> None:
    """Error vs time for both models, phases shaded and labelled (the manner of Fig. 4/5)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(9, 4.4), layout="constrained")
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
    plt.close(fig)


def summary_table(records: dict) -> str:
    """One row per object and phase: mean RMS errors [mm] and the ratio directional / diminishing."""
    head = f"{'object':<7} {'phase':<10} {'steps':>5} {'directional':>12} {'diminishing':>12} " \
           f"{'ratio':>6} {'sim. motion':>12} {'exec/req':>8}"
    lines = ["mean RMS prediction error per step [mm]; ratio = directional / diminishing; sim. motion: RMS "
             "simulated displacement; exec/req: executed / requested command norm (clipped to d_max)",
             head, "-" * len(head)]
    for kind, rec in records.items():
        rows = list(rec["phases"].items()) + [("all", {**rec["overall"], "steps": rec["steps"]})]
        for label, row in rows:
            sim = row.get("simulated_mean_rms_m")
            sim_text = f"{1e3 * sim:12.3f}" if sim is not None else f"{'':>12}"
            if "requested_command_norm" in row and row["requested_command_norm"] > 0:
                sim_text += f" {row['executed_command_norm'] / row['requested_command_norm']:8.2f}"
            errs = " ".join(f"{1e3 * row[f'{m}_mean_rms_m']:12.3f}" for m in MODELS)
            ratio = row["ratio_directional_over_diminishing"]
            lines.append(f"{kind:<7} {label:<10} {row['steps']:>5} {errs} {ratio:6.3f} {sim_text}")
    return "\n".join(lines)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", required=True, type=pathlib.Path, help="output folder (created)")
    parser.add_argument("--steps", type=int, default=None, help="steps per object (default: the task's)")
    parser.add_argument("--seed", type=int, default=0, help="task seed (initial perturbation)")
    parser.add_argument("--objects", nargs="+", choices=OBJECTS, default=list(OBJECTS))
    return parser


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    if args.steps is not None and args.steps < 1:
        raise SystemExit("--steps must be >= 1")
    args.out.mkdir(parents=True, exist_ok=True)
    records = {}
    for kind in args.objects:
        trace, params = run_object(kind, args.seed, args.steps)
        records[kind] = object_record(trace, params)
        plot_trace(trace, args.out / f"model_accuracy_{kind}.png")
    result = {
        "seed": args.seed,
        "controller": "scripted",
        "error": "per step, RMS over points of |predicted - simulated displacement| [m]",
        "objects": records,
    }
    (args.out / "model_accuracy.json").write_text(json.dumps(result, indent=1))
    print(summary_table(records))
    print(f"wrote {args.out / 'model_accuracy.json'} and {len(records)} plot(s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
