"""Stretching avoidance over many seeds, scenes and parameter settings: does it hold?

One episode is an :class:`Episode` (a registered task or a scene of
:mod:`dirigid_suite.experiments.extra_scenes`, a controller with overrides, a seed), run in full with
``terminate_on_tear=False`` so that gamma is followed past a tear. Its summary: max gamma, the
share of steps above ``gamma_s + 0.02``, whether and when it tore (the task's sustained rule), the
start and final task error, the deepest penetration, the mean controller time, and how often
consecutive commands reverse near the step bound (cosine < -0.5 with both commands over 90% of the
bound: a full-step oscillation). Episodes run in worker processes.
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import json
import pathlib

import numpy as np

import controllers
import dirigid_suite
from controllers.dirigid_pgd import PAPER_OPTIONS
from dirigid_suite.experiments import progress
from dirigid_suite.experiments.extra_scenes import EXTRA_SCENES
from dirigid_suite.experiments.io import append_json_line
from dirigid_suite.experiments.paper_common import load_task
from dirigid_suite.experiments.stretching_verdicts import (
    ABOVE_MARGIN,
    BENCHMARK,
    CONE_ONLY,
    DIRIGID,
    ERROR_TASKS,
    STRETCH_TASKS,
    group_records,
    mean_and_se_text,
    verdict_table,
)
from dirigid_suite.rollout import run_episode

STUDY_TASKS = STRETCH_TASKS
OTHER_TASKS = ERROR_TASKS
CONTROLLERS = ((BENCHMARK, ()), (DIRIGID, ()), (CONE_ONLY, PAPER_OPTIONS))  # (label, overrides)
# The stretching rows', the reversal damping's and the trust region's gains and margins moved 25%
# either way (robustness); the integer ones rounded to the nearest whole number.
ROBUST_PARAMS = ("kappa", "path_margin", "path_cap", "pair_margin", "pair_cap", "anchor_distance", "pair_follow",
                 "pair_observe",
                 "reversal_shrink", "trust_shrink", "trust_levels", "trust_patience", "trust_tolerance")


@dataclasses.dataclass(frozen=True)
class Episode:
    """One full episode: ``scene`` is ``"domain.task"`` (registered) or ``"extra.name"``."""

    scene: str
    label: str
    controller: str
    overrides: tuple = ()
    seed: int = 0
    steps: int | None = None

    def key(self) -> str:
        return f"{self.scene}|{self.label}|{self.seed}"


def _load(scene: str, seed: int):
    """``scene`` (``"domain.task"`` or ``"extra.name"``) run past a tear."""
    domain, name = scene.split(".", 1)
    if domain == "extra":
        return dirigid_suite.load_scene(EXTRA_SCENES[name](), random=seed, terminate_on_tear=False)
    return load_task(domain, name, seed)


def reversals(commands: np.ndarray, step) -> float:
    """Share of consecutive command pairs of a gripper that reverse (cosine < -0.5, in the step
    norm's metric) with both over 90% of the bound; ``commands`` (T, G, 6)."""
    z = commands * step.scale
    norms = np.linalg.norm(z, axis=2)
    full = norms > 0.9 * step.d_max
    both = full[1:] & full[:-1]
    if not both.any():
        return 0.0
    cos = np.einsum("tgk,tgk->tg", z[1:], z[:-1]) / np.maximum(norms[1:] * norms[:-1], 1e-300)
    return float(np.sum((cos < -0.5) & both) / max(both.size, 1))


def run(ep: Episode) -> dict:
    """The summary of one episode (a plain dict, for JSON)."""
    env = _load(ep.scene, ep.seed)
    ctrl = controllers.make(ep.controller, **dict(ep.overrides))
    commands, statuses, torn = [], {}, []

    def observe(before, action, after, info):
        commands.append(np.asarray(action, float).reshape(-1, 6))
        statuses[info.status] = statuses.get(info.status, 0) + 1
        torn.append(bool(after["torn"]))  # the task's own (sustained) tear rule

    result = run_episode(env, ctrl, steps=ep.steps, observers=(observe,), seed=ep.seed)
    m, scene = result.metrics, env.task.scene
    torn = np.flatnonzero(torn)
    gamma = m["stretch_ratio"]
    return {
        "scene": ep.scene, "label": ep.label, "controller": ep.controller, "overrides": dict(ep.overrides),
        "seed": ep.seed, "steps": result.steps, "gamma_s": scene.gamma_s,
        "max_gamma": float(gamma.max()), "steps_above": int(np.sum(gamma > scene.gamma_s + ABOVE_MARGIN)),
        "torn": bool(len(torn)), "first_torn_step": int(torn[0]) + 1 if len(torn) else None,
        "start_error": float(m["task_error"][0]), "final_error": float(m["task_error"][-1]),
        "max_penetration_mm": 1e3 * float(m["max_penetration"].max()),
        "mean_solve_ms": 1e3 * float(m["solve_time_s"].mean()),
        "reversal_share": reversals(np.array(commands), scene.step_bound),
        "statuses": statuses,
    }


def run_all(episodes, workers: int = 2, out: pathlib.Path | None = None) -> list[dict]:
    """Every episode, in ``workers`` processes; each summary appended to ``out/episodes.jsonl`` as it
    ends (and episodes already there are not run again)."""
    done = {}
    path = None if out is None else pathlib.Path(out) / "episodes.jsonl"
    if path is not None and path.exists():
        for line in path.read_text().splitlines():
            rec = json.loads(line)
            done[Episode(rec["scene"], rec["label"], rec["controller"], tuple(sorted(rec["overrides"].items())),
                         rec["seed"]).key()] = rec
    todo = [ep for ep in episodes if ep.key() not in done]
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
    with (concurrent.futures.ProcessPoolExecutor(max_workers=workers) as pool,
          progress.bar(len(todo), "stretching study", unit="episode") as bar):
        futures = {pool.submit(run, ep): ep for ep in todo}
        for fut in concurrent.futures.as_completed(futures):
            rec = fut.result()
            done[futures[fut].key()] = rec
            if path is not None:
                append_json_line(rec, path)
            bar.set_postfix_str(f"{rec['scene']} {rec['label']} seed {rec['seed']}")
            bar.update()
    return [done[ep.key()] for ep in episodes]


def _episode(scene: str, label: str, overrides, seed: int) -> Episode:
    """The episode of a :data:`CONTROLLERS` entry: the registered controller is the label's first word."""
    return Episode(scene, label, label.split()[0], tuple(sorted(overrides)), seed)


def acceptance_episodes(seeds=range(10), tasks=STUDY_TASKS + OTHER_TASKS) -> list[Episode]:
    return [_episode(f"{d}.{t}", label, over, s) for d, t in tasks for label, over in CONTROLLERS for s in seeds]


def robustness_episodes(seeds=range(10), tasks=STUDY_TASKS, spread: float = 0.25) -> list[Episode]:
    """dirigid with each stretching-row gain or margin moved ``spread`` either way, and the cone-only
    controller on the same seeds (the error lines' reference)."""
    defaults = controllers.make("dirigid").config
    eps = [_episode(f"{d}.{t}", CONE_ONLY, PAPER_OPTIONS, s) for d, t in tasks for s in seeds]
    for name in ROBUST_PARAMS:
        for sign in (-1, 1):
            default = getattr(defaults, name)
            value = default * (1 + sign * spread)
            if isinstance(default, int):
                value = int(round(value))
            label = f"dirigid {name}={value:.4g}"
            eps += [Episode(f"{d}.{t}", label, "dirigid", ((name, value),), s) for d, t in tasks for s in seeds]
    return eps


def extra_episodes(seeds=range(5)) -> list[Episode]:
    """The unseen scenes, every controller, seeds 0-4 by default: on seeds 0-1 of the one-gripper pole
    drag no controller stretches the rope (max gamma 1.03-1.04, gamma_s 1.1), so "below the
    benchmark's max gamma" there compares two slack ropes; over seeds 0-4 the benchmark reaches 1.095."""
    return [_episode(f"extra.{name}", label, over, s) for name in EXTRA_SCENES for label, over in CONTROLLERS
            for s in seeds]


def summary_table(records: list[dict]) -> str:
    """Per scene and controller: seeds, torn runs, max gamma (range), share of steps above
    gamma_s + 0.02 (worst), mean start error, mean final error with its standard error over the
    seeds, worst penetration, mean ms, reversals."""
    groups = group_records(records)
    head = (f"{'scene':<30} {'controller':<34} {'n':>2} {'torn':>4} {'max gamma':>13} {'above%':>6} "
            f"{'err start':>9} {'err final (+- se)':>16} {'pen mm':>6} {'ms':>6} {'rev%':>5}")
    lines = [head]
    for (scene, label), rs in groups.items():
        g = [r["max_gamma"] for r in rs]
        above = max(100.0 * r["steps_above"] / max(r["steps"], 1) for r in rs)
        lines.append(
            f"{scene:<30} {label:<34} {len(rs):>2} {sum(r['torn'] for r in rs):>4} "
            f"{min(g):>6.3f}-{max(g):<6.3f} {above:>6.1f} {np.mean([r['start_error'] for r in rs]):>9.2f} "
            f"{mean_and_se_text([r['final_error'] for r in rs]):>16} {max(r['max_penetration_mm'] for r in rs):>6.1f} "
            f"{np.mean([r['mean_solve_ms'] for r in rs]):>6.2f} "
            f"{100 * max(r['reversal_share'] for r in rs):>5.1f}")
    return "\n".join(lines)


STUDIES = {"acceptance": acceptance_episodes, "robust": robustness_episodes, "extra": extra_episodes}


def study(name: str, out, seeds=None, workers: int = 2) -> list[dict]:
    """Run the study ``name`` (``"acceptance"``, ``"robust"`` or ``"extra"``) into ``out``:
    ``episodes.jsonl`` (one line per episode, resumable) and ``summary.txt``."""
    make = STUDIES[name]
    episodes = make() if seeds is None else make(seeds=seeds)
    records = run_all(episodes, workers=workers, out=pathlib.Path(out))
    (pathlib.Path(out) / "summary.txt").write_text(study_report(records) + "\n")
    return records


def study_report(records: list[dict]) -> str:
    """:func:`summary_table` and the acceptance verdicts of the records
    (:mod:`dirigid_suite.experiments.stretching_verdicts`)."""
    return summary_table(records) + "\n\n" + verdict_table(records)
