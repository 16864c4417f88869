"""Table I of the paper: time per controller call.

:func:`bench_controllers` times ``benchmark``, ``dirigid`` (with its variants) and ``dirigid_pgd`` on
the same recorded states of the four control tasks, interleaved call by call, beside the paper's
numbers (:mod:`dirigid_suite.experiments.paper_numbers`), and again each in its own closed loop
(:mod:`dirigid_suite.experiments.closed_loop_timing`); :func:`bench_table` prints its result.
"""

from __future__ import annotations

import pathlib
import time

import numpy as np

import controllers
import dirigid_suite
from controllers.dirigid_pgd import PAPER_OPTIONS
from dirigid_suite.experiments import figures, progress
from dirigid_suite.experiments.call_samples import add_call, new_samples, summarize
from dirigid_suite.experiments.closed_loop_timing import time_closed_loop
from dirigid_suite.experiments.io import machine_state, write_json
from dirigid_suite.experiments.paper_common import CONTROL_TASKS, format_table
from dirigid_suite.experiments.paper_numbers import MACHINE, MODEL_EVALS, TABLE_I_S
from dirigid_suite.rollout import run_episode

# Label -> (registered controller, config overrides).
BENCH_SPECS = {
    "benchmark": ("benchmark", {}),
    "benchmark_dense": ("benchmark", {"qp_backend": "dense"}),  # its step-set solve without Clarabel's setup
    "dirigid": ("dirigid", {}),
    "dirigid_ipopt": ("dirigid", {"solver": "ipopt"}),
    "dirigid_cone": ("dirigid", dict(PAPER_OPTIONS)),  # the paper's controller
    "dirigid_clarabel": ("dirigid", {"qp_backend": "clarabel"}),  # the subproblems' reference solver
    "dirigid_python_loop": ("dirigid", {"compiled_loop": False}),  # Gauss-Newton as a Python loop
    "dirigid_pgd": ("dirigid_pgd", {}),
}
BENCH_CONTROLLERS = tuple(BENCH_SPECS)
BENCH_STATES = 100
QUICK_BENCH_STATES = 5
QUICK_CLOSED_LOOP_STEPS = 5  # --quick; otherwise each task's full episode


def record_states(domain: str, task: str, n: int, seed: int) -> tuple:
    """The task's scene and ``n`` observations of a benchmark rollout: the state before each of its
    ``n`` steps, the reset state first."""
    env = dirigid_suite.load(domain, task, task_kwargs={"random": seed, "terminate_on_tear": False,
                                                          "time_limit_steps": 10**9})
    states = []
    with progress.steps(n, f"{domain}.{task}: recording {n} states of a benchmark rollout") as bar:
        run_episode(env, controllers.make("benchmark"), steps=n,
                    observers=(lambda before, action, after, info: states.append(before), bar))
    return env.task.scene, states


def _copy(obs: dict) -> dict:
    return {k: np.array(v, copy=True) for k, v in obs.items()}


def make_bench_controller(label: str):
    """The controller of :data:`BENCH_SPECS` ``label``."""
    name, overrides = BENCH_SPECS[label]
    return controllers.make(name, **overrides)


def time_controllers(scene, states, names=BENCH_CONTROLLERS) -> dict:
    """Per controller label: wall time [ms], iterations and model evaluations of each call on ``states``.

    Every controller first runs once over all the states, untimed, so that each solver size the timed
    pass meets is already built (IPOPT per point-slot and row count, Gauss-Newton's residual map per
    point count and conic problem per constraint structure); then, reset, it replays the states
    in order (each keeps its own warm start), the controllers' order rotated state by state.
    """
    ctrls = {}
    for name in names:
        c = make_bench_controller(name)
        c.reset(scene)
        for obs in states:
            c(_copy(obs))
        c.reset(scene)
        ctrls[name] = c
    samples = new_samples(names)
    for t, obs in enumerate(states):
        for j in range(len(names)):
            name = names[(j + t) % len(names)]
            c, arg = ctrls[name], _copy(obs)
            t0 = time.perf_counter()
            c(arg)
            add_call(samples[name], time.perf_counter() - t0, c.last_info)
    return {name: summarize(s, ctrls[name].last_info.failures) for name, s in samples.items()}


def plot_bench(tasks: dict, path: pathlib.Path) -> None:
    names = list(tasks)
    fig, ax = figures.subplots(9, 4.2)
    width = 0.8 / (len(BENCH_CONTROLLERS) + 2)
    x = np.arange(len(names))
    colors = {"benchmark": "tab:red", "benchmark_dense": "tab:pink", "dirigid": "tab:blue",
              "dirigid_ipopt": "tab:purple", "dirigid_cone": "tab:cyan", "dirigid_pgd": "tab:green",
              "dirigid_clarabel": "tab:olive", "dirigid_python_loop": "tab:gray"}
    for j, c in enumerate(BENCH_CONTROLLERS):
        mean = [tasks[n]["controllers"][c]["mean_ms"] for n in names]
        p95 = [tasks[n]["controllers"][c]["p95_ms"] for n in names]
        ax.bar(x + j * width, mean, width, color=colors.get(c, f"C{j % 10}"), label=f"{c} (bar: mean)")
        ax.plot(x + j * width, p95, "k_", ms=12, mew=1.5, label="p95" if j == 0 else None)
    k = len(BENCH_CONTROLLERS)
    for j, (key, color) in enumerate((("benchmark", "#f0b0b0"), ("new_method", "0.7"))):
        paper = [1e3 * TABLE_I_S[key][n] for n in names]
        ax.bar(x + (k + j) * width, paper, width, color=color, label=f"paper, {key.replace('_', ' ')} ({MACHINE})")
    ax.set_xticks(x + width * (k + 1) / 2, names, fontsize=8)
    ax.set_yscale("log")
    ax.set_ylabel("time per controller call [ms]")
    ax.set_title("controller time per call (Table I)")
    ax.grid(alpha=0.3, axis="y")
    ax.legend(fontsize=8)
    fig.savefig(path, dpi=110)


def bench_controllers(out_dir, quick: bool = False, seed: int = 0, states: int | None = None,
                      tasks: tuple[str, ...] | None = None, closed_loop_steps: int | None = None,
                      closed_loop_seeds: int = 1) -> dict:
    """Table I: time per call of the controllers of :data:`BENCH_CONTROLLERS` on the same recorded
    states of the control tasks (``tasks``: ``"domain.task"`` names, default all four), and in their
    own closed loops of ``closed_loop_steps`` steps (default: the task's episode;
    :data:`QUICK_CLOSED_LOOP_STEPS` with ``quick``) from ``closed_loop_seeds`` seeds (``seed`` on,
    calls pooled); writes ``bench_controllers.json`` and ``bench_controllers.png``."""
    out = pathlib.Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    n = states if states is not None else (QUICK_BENCH_STATES if quick else BENCH_STATES)
    if closed_loop_steps is None and quick:
        closed_loop_steps = QUICK_CLOSED_LOOP_STEPS
    selected = [(d, t) for d, t in CONTROL_TASKS if tasks is None or f"{d}.{t}" in tasks]
    if tasks is not None and len(selected) != len(tasks):
        known = ", ".join(f"{d}.{t}" for d, t in CONTROL_TASKS)
        raise ValueError(f"unknown control task in {tasks!r}; known: {known}")
    tasks = {f"{d}.{t}": bench_task(d, t, n, seed, closed_loop_steps, closed_loop_seeds)
             for d, t in progress.each(selected, "controller time (Table I)", "task", label=".".join)}
    data = {
        "experiment": "controller time per call (paper Table I)", "seed": seed, "quick": quick,
        "closed_loop_seeds": closed_loop_seeds,
        "method": "one benchmark rollout per task recorded; every controller run once over the states "
                  "untimed (every solver size built), reset, then called on every recorded state, in order, "
                  "the controllers' order rotated state by state; wall time of the call. closed_loop: each "
                  "controller in its own episode from the same seed, the environments stepped in turn (order "
                  "rotated step by step), each episode run twice and the second timed; with several seeds "
                  "their calls pooled (per_seed_mean_ms: each seed's mean)",
        "machine": machine_state(),
        "paper_machine": f"desktop {MACHINE} (paper Section V-E)",
        "tasks": tasks,
    }
    data = write_json(data, out / "bench_controllers.json")
    plot_bench(data["tasks"], out / "bench_controllers.png")
    return data


def bench_task(domain: str, task: str, n: int, seed: int, closed_loop_steps: int | None = None,
               closed_loop_seeds: int = 1) -> dict:
    """One task's record: every controller timed on ``n`` recorded states, beside the paper, and in
    its own closed loops of ``closed_loop_steps`` steps (None: the task's episode) from
    ``closed_loop_seeds`` seeds."""
    name = f"{domain}.{task}"
    scene, recorded = record_states(domain, task, n, seed)
    progress.note(f"{name}: timing {', '.join(BENCH_CONTROLLERS)} on the {n} states")
    per = time_controllers(scene, recorded)
    bm = per["benchmark"]
    closed = time_closed_loop(domain, task, BENCH_CONTROLLERS, make_bench_controller, closed_loop_steps, seed,
                              seeds=closed_loop_seeds)
    return {
        "states": n, "d_max": scene.d_max, "controllers": per, "closed_loop": closed,
        "ratio_closed_loop_dirigid_over_cone": closed["dirigid"]["mean_ms"] / closed["dirigid_cone"]["mean_ms"],
        **{f"ratio_mean_{c}_over_benchmark": per[c]["mean_ms"] / bm["mean_ms"] for c in per if c != "benchmark"},
        "ratio_p95_dirigid_over_benchmark": per["dirigid"]["p95_ms"] / bm["p95_ms"],
        "paper_ms": {key: 1e3 * TABLE_I_S[key][name] for key in ("benchmark", "new_method")},
        "paper_ratio_new_over_benchmark": TABLE_I_S["new_method"][name] / TABLE_I_S["benchmark"][name],
        "paper_mean_model_evals_new_method": MODEL_EVALS[name],
    }


def bench_table(data: dict) -> str:
    """One row per task and controller: mean, median and p95 time per call on the replayed states,
    p95 over mean, the ratio of the mean to the benchmark's in the same run, iterations and model
    evaluations per call; then the mean in the controller's own closed loop, over the benchmark's
    and over the cone-only controller's there."""
    rows = [("task", "controller", "mean ms", "median ms", "p95 ms", "p95/mean", "ratio/bm", "iters",
             "model evals", "fail", "own-loop ms", "own/bm", "own/cone", "paper ms", "paper evals")]
    for name, task in data["tasks"].items():
        bm = task["controllers"]["benchmark"]["mean_ms"]
        own = task.get("closed_loop", {})
        for c, r in task["controllers"].items():
            paper = task["paper_ms"]["benchmark" if c == "benchmark" else "new_method"]
            loop = ((f"{own[c]['mean_ms']:.2f}", f"{own[c]['mean_ms'] / own['benchmark']['mean_ms']:.2f}",
                     f"{own[c]['mean_ms'] / own['dirigid_cone']['mean_ms']:.2f}") if c in own else ("-",) * 3)
            rows.append((name, c, f"{r['mean_ms']:.2f}", f"{r['median_ms']:.2f}", f"{r['p95_ms']:.2f}",
                         f"{r['p95_ms'] / r['mean_ms']:.1f}", f"{r['mean_ms'] / bm:.2f}",
                         f"{r['mean_iterations']:.1f}", f"{r['mean_model_evals']:.1f}", str(r["failures"]),
                         *loop, f"{paper:.1f}",
                         "-" if c == "benchmark" else f"{task['paper_mean_model_evals_new_method']:.1f}"))
    return format_table(rows)
