"""Controller time per call in each controller's own closed loop, the controllers run side by side.

The replayed-state timing of :mod:`dirigid_suite.experiments.timing` gives every controller the same
observations, those of a benchmark rollout: an object the benchmark overstretches and tears. A
controller that remembers its last steps (``dirigid``'s trust region, reversal damping and pair-row
observer) then answers states it would not have reached, and on ``cloth.passing_single_pole`` the
pair rows that see the benchmark's overstretch make ``dirigid`` relax them on 44 of 100 replayed
states, against 1 of 250 steps of its own episode (``tools/bench_controllers.py``, seed 0). So
here each controller also runs its own episode, every environment one step in turn (the
controllers' order rotated step by step, so that the machine's load falls on all of them alike),
and each call is timed where the controller itself led the object.

Each episode runs twice from the same seed, the first untimed: a closed loop is deterministic, so the
timed pass meets only solver sizes the first one built.

One seed is one trajectory, and a closed loop is chaotic: measured on ``cloth.covering_two_cylinders``
(quiet machine, seeds 0-9), ``dirigid`` over the cone-only controller per seed ran from 0.66 to
1.83. So several seeds may be timed (``seeds``): their calls are pooled, and each seed's mean is kept.
"""

from __future__ import annotations

import time

import numpy as np

from dirigid_suite.experiments import progress
from dirigid_suite.experiments.call_samples import add_call, new_samples, summarize
from dirigid_suite.experiments.sim_speed import load_untimed


def time_closed_loop(domain: str, task: str, labels, make, steps: int | None, seed: int,
                     summarize=summarize, seeds: int = 1) -> dict:
    """Per controller label: ``summarize`` of its calls' samples in its own episodes of ``steps`` steps,
    with ``per_seed_mean_ms`` (each seed's mean time per call [ms]) added when the record is a dict.

    Args:
        domain, task: the control task; the episodes start from seeds ``seed`` to
            ``seed + seeds - 1``, never end early (a torn object is still stepped, as the replayed
            states are).
        labels: controller labels; ``make(label)`` a new controller.
        steps: control steps per episode (None: the task's time limit).
        summarize: ``summarize(samples, failures)`` -> the label's record, ``samples`` as
            :func:`~dirigid_suite.experiments.call_samples.new_samples` holds them, every seed's calls
            pooled (default: the statistics of :func:`~dirigid_suite.experiments.call_samples.summarize`).
        seeds: how many seeds (>= 1).
    """
    if seeds < 1:
        raise ValueError(f"seeds must be an integer >= 1, got {seeds!r}")
    labels = tuple(labels)
    controllers = {label: make(label) for label in labels}
    samples = new_samples(labels)
    per_seed = {label: [] for label in labels}
    failures = dict.fromkeys(labels, 0)
    for k in range(seed, seed + seeds):
        before = {label: len(samples[label]["wall_ms"]) for label in labels}
        _time_episodes(domain, task, labels, controllers, samples, steps, k)
        for label in labels:
            failures[label] += controllers[label].last_info.failures  # counted per episode (reset)
            per_seed[label].append(float(np.mean(samples[label]["wall_ms"][before[label]:])))
    out = {label: summarize(samples[label], failures[label]) for label in labels}
    for label, record in out.items():
        if isinstance(record, dict):
            record["per_seed_mean_ms"] = per_seed[label]
    return out


def _time_episodes(domain, task, labels, controllers, samples, steps, seed) -> None:
    """Every label's episode from ``seed``, untimed then timed, the timed calls added to ``samples``."""
    for timed in (False, True):
        # A new environment per pass and controller: a reset draws the next initial state of the
        # seed's stream, and both passes must run the same episode.
        runs = {label: (load_untimed(domain, task, seed), controllers[label]) for label in labels}
        if steps is None:
            steps = runs[labels[0]][0].task.spec.time_limit_steps
        steps_now = {label: _reset(*runs[label]) for label in labels}
        what = "timing" if timed else "first pass (untimed)"
        with progress.steps(steps, f"{domain}.{task}: own closed loops, seed {seed}, {what}") as bar:
            for t in range(steps):
                for j in range(len(labels)):
                    label = labels[(j + t) % len(labels)]
                    env, controller = runs[label]
                    obs = steps_now[label].observation
                    t0 = time.perf_counter()
                    action = controller(obs)
                    wall = time.perf_counter() - t0
                    steps_now[label] = env.step(action)
                    if timed:
                        add_call(samples[label], wall, controller.last_info)
                bar.update(1)


def _reset(env, controller):
    ts = env.reset()
    controller.reset(env.task.scene)
    return ts
