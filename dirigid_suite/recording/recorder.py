"""Rerun recording of one rollout: one ``.rrd`` file per episode.

Entity tree (world frame, z up, metres):

- static: ``scene/obstacles/<name>`` (boxes, cylinders, capsules, spheres; a halfspace is drawn as a
  large thin box), ``scene/targets`` (goal points), ``grippers/<g>`` (a small box), ``config`` (the
  resolved task and controller configuration as JSON text);
- per step: ``object/points``, ``object/edges``, ``grippers/<g>`` (pose), ``command`` (translation
  part of the command), ``desired/delta``, ``predicted/delta`` (from the controller's optional
  ``last_debug``), ``constraints/cones``, ``constraints/collision_normals``, and ``metrics/<name>``
  time series; in arm mode also ``arms/<g>/link_points`` (each link's point nearest an
  obstacle) and the metrics ``min_link_obstacle_distance/<g>`` and ``tracking_error/<g>``.

Displacement arrows are drawn ``ARROW_SCALE`` times their length (they are millimetres per step).
Timelines: ``step`` (sequence) and ``sim_time`` (duration, ``step * dt``); no wall-clock timeline, and
the recording id is a hash of task, controller, configuration and the task's random state, so the
same rollout decodes to the same recording (:func:`read_recording`). The bytes differ: Rerun draws
row and chunk ids itself, and batches are also cut by wall time. ``solve_time_s`` is a wall-clock
measurement, the one metric that differs between reruns of a real optimiser.

Per-step data is sent in batches of ``BATCH_STEPS`` steps (or every ``BATCH_SECONDS``) and Rerun's
writer thread appends to the file every 0.2 s, so the file grows while the rollout runs; ``close``
writes the rest and is reached when a run raises or is interrupted (``run_episode`` closes in a
``finally``). A process killed outright loses at most its last batch.

Only the ``recording*`` modules import ``rerun``; the rest of the package loads them on demand.
"""

from __future__ import annotations

import numpy as np
import rerun as rr

from dirigid_suite.metrics import control_error
from dirigid_suite.recording._batch import Batch, sim_duration
from dirigid_suite.recording._config import ARROW_SCALE, random_digest, recording_id, resolved_config
from dirigid_suite.recording._scene import CONE_LENGTH, cone_strips, default_blueprint, log_static
from dirigid_suite.rollout import EpisodeResult, run_episode

APPLICATION_ID = "dirigid"
# Rerun's batcher thread writes to the file at least every 0.2 s (or every 1 MiB): the file grows
# while the rollout runs, at no cost to the control loop (an explicit flush costs it ~1 ms).
_BATCHER = dict(flush_tick=0.2, flush_num_bytes=1024 * 1024)

STATE_METRICS = ("stretch_ratio", "max_edge_strain", "task_error", "max_penetration", "torn", "unstable")
CONTROL_METRICS = (
    "control_error", "solve_time_s", "model_evals", "iterations", "objective", "active_constraints",
    "failures",
)


class Recorder:
    """Writes a rollout to ``path`` as it runs (a readable file at any time; see the module notes).

    Args:
        path: the ``.rrd`` file to write (overwritten).
        env: the dirigid environment (its static scene is logged here).
        controller: the controller (its name and config are recorded; optional).
        config: extra entries for the recorded configuration (e.g. ``{"seed": 0}``).

    Use :meth:`log_step` once after reset (``k=0``, ``action=None``) and after every step, then
    :meth:`close` (also a context manager). ``close`` flushes and finishes the file; calling it again
    does nothing.
    """

    def __init__(self, path, env, controller=None, config: dict | None = None):
        self.path = str(path)
        self.scene = env.task.scene
        self.config = resolved_config(env, controller, config)
        self.recording_id = recording_id(self.config, random_digest(env.task))
        self.controller = controller
        self._steps = 0  # steps recorded by __call__
        self._closed = False
        self._debug_logged: set[str] = set()
        self._last_status = None
        names = [g.name for g in self.scene.spec.grippers]
        self._grippers = names
        self.rec = rr.RecordingStream(
            APPLICATION_ID, recording_id=self.recording_id, send_properties=False,
            batcher_config=rr.ChunkBatcherConfig(**_BATCHER),
        )
        # No wall-clock or log-call counters: the recording depends on the rollout only.
        self.rec.set_log_time_enabled(False)
        self.rec.set_log_tick_enabled(False)
        self.rec.save(self.path, default_blueprint=default_blueprint())
        self.rec.send_recording_name(
            f"{self.config['task']} / {self.config['controller']}"
            + (f" / seed {self.config['seed']}" if "seed" in self.config else "")
        )
        self._edge_index = np.ascontiguousarray(self.scene.edges, dtype=np.int64).ravel()
        self._batch = Batch(self.rec, self.scene.dt)
        log_static(self.rec, self.scene, self.config, names)

    # -- per step -----------------------------------------------------------------------------------

    def _set_time(self, k: int) -> None:
        """Time of the rare entries logged one by one (status lines, cones, clears)."""
        self.rec.set_time("step", sequence=int(k))
        self.rec.set_time("sim_time", duration=sim_duration([k], self.scene.dt)[0])

    def flush(self) -> None:
        """Write everything logged so far to the file (blocks until it is written)."""
        self._batch.send()
        self.rec.flush()

    def _log_debug(self, observation: dict, debug: dict) -> None:
        """Controller internals, when it exposes them; entities no longer reported are cleared."""
        points, logged = observation["points"], set()
        predicted = debug.get("predicted_delta")
        if predicted is not None:
            self._batch.add("predicted/delta", rr.Arrows3D, origins=points,
                            vectors=ARROW_SCALE * np.asarray(predicted, dtype=float))
            logged.add("predicted/delta")
        normals = debug.get("collision_normals")
        if normals:
            self._batch.add("constraints/collision_normals", rr.Arrows3D,
                            origins=np.array([o for o, _ in normals], dtype=float),
                            vectors=CONE_LENGTH * np.array([n for _, n in normals], dtype=float))
            logged.add("constraints/collision_normals")
        cones = debug.get("cones")
        if cones or self._debug_logged - logged:
            self._set_time(self._batch.k)
        if cones:  # variable shape and only while stretched: logged one by one
            self.rec.log("constraints/cones", rr.LineStrips3D(cone_strips(cones)))
            logged.add("constraints/cones")
        for path in self._debug_logged - logged:
            self.rec.log(path, rr.Clear(recursive=False))
        self._debug_logged = logged

    def log_step(self, k: int, observation: dict, action=None, controller=None, before: dict | None = None):
        """Record the state after control step ``k`` (``k=0``: after reset, no action).

        Args:
            k: steps done so far.
            observation: the task observation after the step (see :mod:`dirigid_suite.task`).
            action: the (6G,) command that led here (``None`` at reset).
            controller: the controller that produced it (its ``last_info`` and optional
                ``last_debug`` are recorded).
            before: the observation the command was computed from (control and model errors).
        """
        if self._closed:
            raise RuntimeError(f"recording {self.path} is closed")
        obs, batch = observation, self._batch
        batch.begin_step(k)
        points = np.asarray(obs["points"], dtype=float)
        batch.add("object/points", rr.Points3D, positions=points)
        batch.add("object/edges", rr.LineStrips3D, strips=points[self._edge_index])
        quat = np.asarray(obs["gripper_quat"], dtype=float)[:, [1, 2, 3, 0]]  # wxyz -> Rerun's xyzw
        for g, name in enumerate(self._grippers):
            batch.add(f"grippers/{name}", rr.Transform3D, translation=obs["gripper_pos"][g : g + 1],
                      quaternion=quat[g : g + 1])
        batch.add("desired/delta", rr.Arrows3D, origins=points, vectors=ARROW_SCALE * obs["desired_delta"])
        for name in STATE_METRICS:
            batch.metric(name, obs[name])
        for g, name in enumerate(self._grippers):
            batch.metric(f"min_obstacle_distance/{name}", obs["gripper_obstacle_distance"][g])
        if "link_obstacle_distance" in obs:  # arm mode: per-arm link clearance and tracking
            for g, name in enumerate(self._grippers):
                batch.metric(f"min_link_obstacle_distance/{name}", np.min(obs["link_obstacle_distance"][g]))
                batch.metric(f"tracking_error/{name}", obs["tracking_error"][g])
                batch.add(f"arms/{name}/link_points", rr.Points3D,
                          positions=np.asarray(obs["link_obstacle_point"][g], dtype=float))
        if action is not None:
            self._log_control(obs, np.asarray(action, dtype=float), controller, before)
        if batch.due():
            batch.send()

    def _log_control(self, obs: dict, action: np.ndarray, controller, before: dict | None) -> None:
        batch = self._batch
        if before is not None:
            batch.add("command", rr.Arrows3D, origins=np.asarray(before["gripper_pos"], dtype=float),
                      vectors=ARROW_SCALE * action.reshape(-1, 6)[:, :3])
            batch.metric("control_error", control_error(before, obs))
        info = getattr(controller, "last_info", None)
        if info is not None:
            batch.metric("solve_time_s", info.solve_time_s)
            batch.metric("model_evals", info.model_evals)
            batch.metric("iterations", info.iterations)
            batch.metric("objective", info.objective)
            batch.metric("active_constraints", len(info.active_constraints))
            batch.metric("failures", getattr(info, "failures", 0))
            status = (info.status, tuple(info.active_constraints))
            if status != self._last_status:  # a log line only when something changes
                level = rr.TextLogLevel.INFO if info.status == "ok" else rr.TextLogLevel.WARN
                text = f"status: {info.status}; active: {', '.join(info.active_constraints) or 'none'}"
                self._set_time(batch.k)
                self.rec.log("controller/status", rr.TextLog(text, level=level))
                self._last_status = status
        debug = getattr(controller, "last_debug", None)
        if isinstance(debug, dict):
            predicted = debug.get("predicted_delta")
            if predicted is not None and before is not None:
                actual = obs["points"] - before["points"]
                err = np.sqrt(np.mean(np.sum((np.asarray(predicted) - actual) ** 2, axis=1)))
                batch.metric("model_error", err)
            # Debug arrows start at the points the controller saw.
            self._log_debug(before if before is not None else obs, debug)
        elif self._debug_logged:
            self._log_debug(obs, {})

    # -- end ----------------------------------------------------------------------------------------

    def close(self) -> None:
        """Flush everything to the file and finish it (footer); safe to call more than once."""
        if self._closed:
            return
        self._closed = True
        try:
            self.flush()
        finally:
            self.rec.disconnect()

    def __call__(self, before: dict, action: np.ndarray, after: dict, info) -> None:
        """Record one step as an observer of :func:`~dirigid_suite.rollout.run_episode` (the state after
        reset is recorded as step 0 with the first call)."""
        if self._steps == 0:
            self.log_step(0, before)
        self._steps += 1
        self.log_step(self._steps, after, action, self.controller, before=before)

    def __enter__(self) -> Recorder:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def record_episode(path, env, controller, config: dict | None = None, observers=(), **run_kwargs) -> EpisodeResult:
    """:func:`~dirigid_suite.rollout.run_episode` with every step recorded to the ``.rrd`` file ``path``.

    ``config`` adds entries to the recorded configuration; ``run_kwargs`` (``steps``, ``seed``) go to
    ``run_episode``, the seed also into the configuration. The file is closed (readable) however the
    episode ends, also on an exception or Ctrl-C.
    """
    seed = run_kwargs.get("seed")
    config = {**({} if seed is None else {"seed": seed}), **(config or {})}
    with Recorder(path, env, controller, config=config or None) as recorder:
        return run_episode(env, controller, observers=(recorder, *observers), **run_kwargs)
