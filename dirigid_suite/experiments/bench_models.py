"""Time the deformation models against the simulator (the paper's Table II).

For the object of each of the six tasks, at two states (right after reset, and after a few steps of
motion), the median wall time of:

- ``model.predict(...)`` (prepare + predict, one command) of directional rigidity without and with
  obstacle projection, with projection given the state's ``ObstacleDistances`` already computed by the
  caller (as constraints and scoring need them: built and queried outside the timing), and of
  diminishing rigidity;
- ``state.predict(dq)`` alone, on a state prepared once;
- ``state.predict_batch(dqs)`` for 64 candidate commands;

against the median wall time of one MuJoCo control step (``env.step`` with a fixed small action,
observations included; and the physics alone, ``task.step_physics``), measured in the same run,
interleaved call by call with the model timings.

The command line is ``tools/bench_models.py``.
"""

from __future__ import annotations

import pathlib
import time
from collections.abc import Sequence

import numpy as np

import dirigid_suite
from controllers.models import DiminishingRigidity, DirectionalRigidity
from dirigid_suite.experiments import progress
from dirigid_suite.experiments.compare import split_task
from dirigid_suite.experiments.instruments import Constant
from dirigid_suite.experiments.io import machine_state, write_json
from dirigid_suite.experiments.sim_speed import load_untimed
from dirigid_suite.grippers import quat_to_rot
from dirigid_suite.rollout import run_episode

# Per gripper: 2 mm up and 0.005 rad about z per control step, clear of every task's obstacles. The
# sign alternates step by step so that the object stays near the state the models are timed at.
SMALL_ACTION = (0.0, 0.0, 0.002, 0.0, 0.0, 0.005)
MOTION_STEPS = 20  # steps of SMALL_ACTION (one sign) between the "reset" and the "moving" state
BATCH = 64
VARIANTS = ("directional", "directional+obstacles", "directional+shared", "diminishing")
CALLS = ("predict", "state.predict", "state.predict_batch")


def _median_us(samples) -> float:
    return float(np.median(samples)) * 1e-3


def model_variants(scene) -> dict:
    """``name -> (model, obstacles, shared)`` of the timed variants (the paper's default gains).

    ``shared``: the caller passes the state's obstacle distances, computed before the timed call.
    """
    return {
        "directional": (DirectionalRigidity(), None, False),
        "directional+obstacles": (DirectionalRigidity(), scene.obstacle_set, False),
        "directional+shared": (DirectionalRigidity(), scene.obstacle_set, True),
        "diminishing": (DiminishingRigidity.for_object(scene.kind), None, False),
    }


def candidate_commands(rng: np.random.Generator, num_grippers: int, d_max: float, n: int) -> np.ndarray:
    """``(n, 6G)`` random commands, each gripper's 6-vector of norm uniform in [0, d_max]."""
    v = rng.normal(size=(n, num_grippers, 6))
    v *= (rng.uniform(0.0, d_max, size=(n, num_grippers)) / np.linalg.norm(v, axis=2))[..., None]
    return v.reshape(n, 6 * num_grippers)


def timed_calls(scene, observation: dict, dq: np.ndarray, dqs: np.ndarray) -> dict:
    """``(variant, call) -> zero-argument function`` evaluating it at ``observation``."""
    args = (observation["points"], scene.rest_geodesic, scene.grasped, observation["gripper_pos"],
            quat_to_rot(observation["gripper_quat"]))
    calls = {}
    for name, (model, obstacles, shared) in model_variants(scene).items():
        kwargs = {"obstacles": obstacles}
        if shared:
            # Once per state by the caller (constraints, scoring): the nearest obstacle of each point.
            kwargs["distances"] = obstacles.distances(args[0])
            kwargs["distances"].nearest()
        state = model.prepare(*args, **kwargs)
        calls[(name, "predict")] = lambda m=model, kw=kwargs: m.predict(*args, dq, **kw)
        calls[(name, "state.predict")] = lambda s=state: s.predict(dq)
        calls[(name, "state.predict_batch")] = lambda s=state: s.predict_batch(dqs)
    return calls


def _time_ns(fn) -> int:
    t0 = time.perf_counter_ns()
    fn()
    return time.perf_counter_ns() - t0


def measure_state(env, observation: dict, action: np.ndarray, dqs: np.ndarray, reps: int) -> dict:
    """Median times [µs] at one state. Each rep times one ``env.step(action)``, one
    ``task.step_physics(-action)`` (back to about where it started), and every model call once, in an
    order rotated rep by rep.

    Not an episode of ``run_episode``: the simulator's step is timed alone, interleaved call by call
    with the model calls at the same state, where an episode's step includes the controller."""
    scene, task = env.task.scene, env.task
    clipped = env.task.validate_action(action)
    calls = timed_calls(scene, observation, clipped, dqs)
    keys = list(calls)
    for fn in calls.values():  # warm caches (topology, obstacle set) outside the timing
        fn()
    samples = {k: [] for k in keys}
    step_ns, physics_ns = [], []
    for r in range(reps):
        step_ns.append(_time_ns(lambda: env.step(action)))
        physics_ns.append(_time_ns(lambda: task.step_physics(env.physics, -clipped)))
        for j in range(len(keys)):
            key = keys[(j + r) % len(keys)]
            samples[key].append(_time_ns(calls[key]))
    step_us = _median_us(step_ns)
    models = {}
    for name in VARIANTS:
        row = {call: _median_us(samples[(name, call)]) for call in CALLS}
        row["state.predict_batch_per_candidate"] = row["state.predict_batch"] / len(dqs)
        row["ratio_step_over_predict"] = step_us / row["predict"]
        row["ratio_step_over_state_predict"] = step_us / row["state.predict"]
        row["ratio_step_over_batch"] = step_us / row["state.predict_batch"]
        models[name] = row
    return {"mujoco_step_us": step_us, "mujoco_step_mean_us": float(np.mean(step_ns)) * 1e-3,
            "physics_only_step_us": _median_us(physics_ns), "models": models}


def moved_state(env) -> dict:
    """The observation after ``MOTION_STEPS`` steps of :data:`SMALL_ACTION` from a reset."""
    after = []
    run_episode(env, Constant(Constant.Config(SMALL_ACTION)), steps=MOTION_STEPS,
                observers=(lambda before, action, observation, info: after.append(observation),))
    return after[-1]


def bench_task(domain: str, task: str, reps: int, seed: int) -> dict:
    """Both states of one task (reset; after ``MOTION_STEPS`` steps of the small action from a reset)."""
    # No time limit: a truncation would reset the object in the middle of the timing.
    env = load_untimed(domain, task, seed)
    scene = env.task.scene
    action = np.tile(SMALL_ACTION, scene.num_grippers)
    dqs = candidate_commands(np.random.default_rng(seed), scene.num_grippers, scene.d_max, BATCH)
    states = {"reset": measure_state(env, env.reset().observation, action, dqs, reps)}
    states["moving"] = measure_state(env, moved_state(env), action, dqs, reps)
    return {
        "num_points": scene.num_points,
        "num_grippers": scene.num_grippers,
        "control_dt_s": scene.dt,
        "physics_substeps": env.task.substeps,
        "states": states,
    }


def bench_models(out_dir, tasks: Sequence[str] | None = None, reps: int = 100, seed: int = 0) -> dict:
    """:func:`bench_task` of each ``"domain.task"`` of ``tasks`` (default: every registered task) into
    ``out_dir/bench_models.json``: ``{"config": what ran and the machine's state, "tasks": {task: record}}``."""
    tasks = [f"{d}.{t}" for d, t in dirigid_suite.ALL_TASKS] if tasks is None else list(tasks)
    results = {name: bench_task(*split_task(name), reps, seed) for name in progress.each(tasks, "bench_models", "task")}
    config = {"reps": reps, "seed": seed, "small_action_per_gripper": list(SMALL_ACTION),
              "motion_steps_before_moving_state": MOTION_STEPS, "batch_candidates": BATCH, "unit": "µs"}
    out = pathlib.Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    return write_json({"config": {**config, **machine_state()}, "tasks": results}, out / "bench_models.json")


def bench_models_table(data: dict) -> str:
    """Per task, state and model of :func:`bench_models`'s result: median µs of each call, the MuJoCo
    step and the ratio step/predict."""
    head = (f"{'task':<29} {'state':<6} {'model':<21} {'predict':>8} {'st.pred':>8} {'batch64':>9} "
            f"{'/cand':>6} {'MuJoCo':>8} {'physics':>8} {'step/pred':>9}")
    lines = ["median wall time per call [µs] (st.pred: state.predict; /cand: batch64 / 64; MuJoCo: env.step "
             "of one control step; physics: its simulation alone; step/pred: MuJoCo / predict)",
             head, "-" * len(head)]
    for task, rec in data["tasks"].items():
        for state, srec in rec["states"].items():
            for name, row in srec["models"].items():
                lines.append(
                    f"{task:<29} {state:<6} {name:<21} {row['predict']:8.1f} {row['state.predict']:8.1f} "
                    f"{row['state.predict_batch']:9.1f} {row['state.predict_batch_per_candidate']:6.2f} "
                    f"{srec['mujoco_step_us']:8.0f} {srec['physics_only_step_us']:8.0f} "
                    f"{row['ratio_step_over_predict']:9.1f}"
                )
    return "\n".join(lines)
