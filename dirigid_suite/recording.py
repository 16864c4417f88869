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

Only this module imports ``rerun``; the rest of the package loads it on demand.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import time
import uuid

import numpy as np
import pyarrow as pa
import pyarrow.compute  # noqa: F401  (Chunk.from_record_batch imports it on first use: ~25 ms, paid here)
import rerun as rr
import rerun.blueprint as rrb

from dirigid_suite.rollout import control_error

APPLICATION_ID = "dirigid"
ARROW_SCALE = 20.0
BATCH_STEPS = 20  # per-step data is sent in batches of this many steps (and at close) ...
BATCH_SECONDS = 0.5  # ... or after this long, whichever comes first
_NAMESPACE = uuid.UUID("7b1f3c2e-5d0a-4e8b-9a61-2f4c8d9e0b17")
_HALFSPACE_HALF = (2.0, 2.0, 0.005)  # [m] a halfspace is drawn as this box just below its plane
_GRIPPER_HALF = 0.012  # [m]
_CONE_LENGTH = 0.05  # [m] drawn length of a stretching cone
# Rerun's batcher thread writes to the file at least every 0.2 s (or every 1 MiB): the file grows
# while the rollout runs, at no cost to the control loop (an explicit flush costs it ~1 ms).
_BATCHER = dict(flush_tick=0.2, flush_num_bytes=1024 * 1024)

STATE_METRICS = ("stretch_ratio", "max_edge_strain", "task_error", "max_penetration", "torn", "unstable")
CONTROL_METRICS = (
    "control_error", "solve_time_s", "model_evals", "iterations", "objective", "active_constraints",
    "failures",
)


def _jsonable(value):
    """``value`` as plain JSON types (dataclasses, tuples, NumPy arrays and scalars)."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: _jsonable(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    return repr(value)


def _random_digest(task) -> str:
    """Hash of the task's random state before reset: equal seeds give equal digests."""
    random = getattr(task, "random", None)
    if random is None:
        return ""
    name, keys, pos, has_gauss, cached = random.get_state()
    h = hashlib.sha256(f"{name}|{pos}|{has_gauss}|{cached!r}".encode())
    h.update(np.ascontiguousarray(keys).tobytes())
    return h.hexdigest()


def resolved_config(env, controller=None, config: dict | None = None) -> dict:
    """The configuration of a rollout, as JSON-ready data (recorded as ``config``)."""
    scene = env.task.scene
    out = {
        "task": scene.spec.name,
        "task_config": _jsonable(env.task.config),
        "d_max": scene.d_max,
        "dt": scene.dt,
        "gamma_s": scene.gamma_s,
        "tear_strain": scene.tear_strain,
        "num_points": scene.num_points,
        "grippers": [g.name for g in scene.spec.grippers],
        "controller": None if controller is None else getattr(controller, "name", type(controller).__name__),
        "controller_config": None if controller is None else _jsonable(getattr(controller, "config", None)),
        "arrow_scale": ARROW_SCALE,
    }
    out.update(_jsonable(config or {}))
    return out


def recording_id(resolved: dict, random_digest: str = "") -> str:
    """Deterministic recording id of a rollout (a UUID5 of its configuration and random state)."""
    key = json.dumps(resolved, sort_keys=True) + "|" + random_digest
    return str(uuid.uuid5(_NAMESPACE, key))


def default_blueprint(gripper_names) -> rrb.Blueprint:
    """The layout sent with every recording: the 3D scene beside the metric plots."""
    plots = rrb.Tabs(
        rrb.TimeSeriesView(name="stretch", origin="/metrics",
                           contents=["/metrics/stretch_ratio", "/metrics/max_edge_strain"]),
        rrb.TimeSeriesView(name="errors", origin="/metrics",
                           contents=["/metrics/task_error", "/metrics/control_error", "/metrics/model_error"]),
        rrb.TimeSeriesView(name="obstacles", origin="/metrics",
                           contents=["/metrics/max_penetration", "/metrics/min_obstacle_distance/**",
                                     "/metrics/min_link_obstacle_distance/**"]),
        rrb.TimeSeriesView(name="controller", origin="/metrics",
                           contents=["/metrics/solve_time_s", "/metrics/model_evals", "/metrics/iterations",
                                     "/metrics/active_constraints", "/metrics/failures"]),
        rrb.TimeSeriesView(name="flags", origin="/metrics", contents=["/metrics/torn", "/metrics/unstable"]),
        rrb.TimeSeriesView(name="arm tracking", origin="/metrics", contents=["/metrics/tracking_error/**"]),
        rrb.TextDocumentView(name="config", origin="/config"),
    )
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(name="scene", origin="/", contents=["/**", "- /metrics/**", "- /config"]),
            rrb.Vertical(
                rrb.TimeSeriesView(name="task error", origin="/metrics/task_error"),
                plots,
                row_shares=[1, 2],
            ),
            column_shares=[3, 2],
        ),
        rrb.TimePanel(timeline="step"),
        collapse_panels=False,
    )


def _quat_xyzw(q_wxyz) -> list[float]:
    w, x, y, z = (float(v) for v in q_wxyz)
    return [x, y, z, w]


def _log_obstacle(rec, obstacle) -> None:
    """One static obstacle at ``scene/obstacles/<name>`` (MuJoCo size convention)."""
    path = f"scene/obstacles/{obstacle.name}"
    quat = rr.Quaternion(xyzw=_quat_xyzw(obstacle.quat))
    pos = np.asarray(obstacle.pos, dtype=float)
    colour = [150, 150, 160] if obstacle.kind in ("halfspace", "box") else [200, 120, 80]
    if obstacle.kind == "box":
        arch = rr.Boxes3D(half_sizes=[obstacle.size], centers=[pos], quaternions=[quat], colors=[colour],
                          fill_mode="solid")
    elif obstacle.kind == "halfspace":
        # The solid is below the plane through pos (normal: local z): a thin box just under it.
        centre = pos - obstacle.rotation()[:, 2] * _HALFSPACE_HALF[2]
        arch = rr.Boxes3D(half_sizes=[_HALFSPACE_HALF], centers=[centre], quaternions=[quat],
                          colors=[[120, 120, 120, 90]], fill_mode="solid")
    elif obstacle.kind == "cylinder":
        radius, half = obstacle.size
        arch = rr.Cylinders3D(lengths=[2 * half], radii=[radius], centers=[pos], quaternions=[quat],
                              colors=[colour], fill_mode="solid")
    elif obstacle.kind == "capsule":
        radius, half = obstacle.size
        # Rerun's capsule starts at its translation and extends along local +z.
        start = pos - obstacle.rotation()[:, 2] * half
        arch = rr.Capsules3D(lengths=[2 * half], radii=[radius], translations=[start], quaternions=[quat],
                             colors=[colour], fill_mode="solid")
    else:  # sphere
        arch = rr.Ellipsoids3D(radii=[obstacle.size[0]], centers=[pos], colors=[colour], fill_mode="solid")
    rec.log(path, arch, static=True)


def _cone_strips(cones) -> list[np.ndarray]:
    """Rim circle and four generators of each stretching cone (origin, axis, cos half angle)."""
    strips = []
    t = np.linspace(0.0, 2 * np.pi, 17)
    for origin, axis, cos_half in cones:
        o, a = np.asarray(origin, float), np.asarray(axis, float)
        a = a / max(np.linalg.norm(a), 1e-12)
        half = float(np.arccos(np.clip(cos_half, -1.0, 1.0)))
        # Wide cones (>= ~85 deg) would be drawn huge: cap the drawn radius.
        radius = _CONE_LENGTH * min(np.tan(half), 3.0) if half < np.pi / 2 else 3.0 * _CONE_LENGTH
        u = np.cross(a, [1.0, 0.0, 0.0] if abs(a[0]) < 0.9 else [0.0, 1.0, 0.0])
        u /= np.linalg.norm(u)
        v = np.cross(a, u)
        centre = o + _CONE_LENGTH * a * (1.0 if half < np.pi / 2 else -1.0)
        rim = centre + radius * (np.cos(t)[:, None] * u + np.sin(t)[:, None] * v)
        strips.append(rim)
        strips.extend(np.stack([o, rim[i]]) for i in (0, 4, 8, 12))
    return strips


def _duration(steps: np.ndarray, dt: float) -> np.ndarray:
    """``sim_time`` of ``steps`` as exact nanoseconds (the same values whichever API logs them)."""
    return np.round(np.asarray(steps, dtype=np.int64) * dt * 1e9).astype("timedelta64[ns]")


def _strips(flat: np.ndarray) -> pa.Array:
    """``(2E, 3)`` segment end points as E two-point line strips, one Arrow array (no per-strip loop)."""
    dtype = rr.components.LineStrip3DBatch._ARROW_DATATYPE
    offsets = pa.array(np.arange(0, len(flat) + 1, 2, dtype=np.int32))
    inner = pa.FixedSizeListArray.from_arrays(pa.array(np.asarray(flat, np.float32).ravel()), type=dtype.value_type)
    return pa.ListArray.from_arrays(offsets, inner, type=dtype)


def _scalar_chunks(steps: list[int], dt: float, rows: list[dict[str, float]]) -> list:
    """``metrics/<name>`` Scalars chunks of the buffered ``rows`` (one dict per step; a metric missing
    from a row is null there, i.e. not logged at that step), built from one Arrow record batch."""
    names = list(dict.fromkeys(name for row in rows for name in row))
    fields = [
        pa.field("step", pa.int64(), metadata={"rerun:kind": "index", "rerun:index_name": "step"}),
        pa.field("sim_time", pa.duration("ns"), metadata={"rerun:kind": "index", "rerun:index_name": "sim_time"}),
    ]
    columns = [pa.array(np.asarray(steps, dtype=np.int64)), pa.array(_duration(steps, dt))]
    for name in names:
        values = [row.get(name) for row in rows]
        present = np.array([v is not None for v in values])
        offsets = pa.array(np.concatenate([[0], np.cumsum(present)]).astype(np.int32))
        flat = pa.array(np.array([v for v in values if v is not None], dtype=np.float64))
        columns.append(pa.ListArray.from_arrays(offsets, flat, mask=pa.array(~present)))
        fields.append(pa.field(f"/metrics/{name}:Scalars:scalars", pa.list_(pa.float64()), metadata={
            "rerun:entity_path": f"/metrics/{name}", "rerun:kind": "data", "rerun:component": "Scalars:scalars",
            "rerun:archetype": "rerun.archetypes.Scalars", "rerun:component_type": "rerun.components.Scalar",
        }))
    return rr.chunk.Chunk.from_record_batch(pa.RecordBatch.from_arrays(columns, schema=pa.schema(fields)))


class _Batch:
    """Per-step rows, sent as one chunk per entity every ``BATCH_STEPS`` steps (or ``BATCH_SECONDS``).

    A ``log`` call costs 30-50 us whatever its size and a rope step has about twenty of them; one
    ``send_columns`` of twenty rows costs about as much as one ``log``. Batching takes recording
    from ~0.7 ms to ~0.1 ms per rope step.
    """

    def __init__(self, rec, dt: float):
        self.rec, self.dt = rec, dt
        self.entities: dict[str, tuple[type, list[int], dict[str, list[np.ndarray]]]] = {}
        self.metric_steps: list[int] = []
        self.metric_rows: list[dict[str, float]] = []
        self.last_sent = time.perf_counter()

    def begin_step(self, k: int) -> None:
        self.k = int(k)
        self.metric_steps.append(self.k)
        self.metric_rows.append({})

    def metric(self, name: str, value) -> None:
        self.metric_rows[-1][name] = float(value)

    def add(self, path: str, archetype: type, **fields: np.ndarray) -> None:
        """A row of ``archetype`` ``fields`` (arrays with one instance per row of their first axis)."""
        entry = self.entities.get(path)
        if entry is None:
            entry = self.entities[path] = (archetype, [], {name: [] for name in fields})
        entry[1].append(self.k)
        for name, value in fields.items():
            entry[2][name].append(value)

    def due(self) -> bool:
        return len(self.metric_steps) >= BATCH_STEPS or time.perf_counter() - self.last_sent >= BATCH_SECONDS

    def send(self) -> None:
        for path, (archetype, steps, fields) in self.entities.items():
            if not steps:
                continue
            k = np.asarray(steps, dtype=np.int64)
            lengths = [len(v) for v in next(iter(fields.values()))]
            if archetype is rr.LineStrips3D:  # rows of (2E, 3) segment ends
                columns = rr.LineStrips3D.columns(strips=_strips(np.concatenate(fields["strips"])))
                columns = columns.partition([n // 2 for n in lengths])
            else:
                columns = archetype.columns(**{name: np.concatenate(v) for name, v in fields.items()})
                columns = columns.partition(lengths)
            self.rec.send_columns(path, indexes=[rr.TimeColumn("step", sequence=k),
                                                 rr.TimeColumn("sim_time", duration=_duration(k, self.dt))],
                                  columns=columns)
            steps.clear()
            for v in fields.values():
                v.clear()
        if self.metric_rows:
            self.rec.send_chunks(_scalar_chunks(self.metric_steps, self.dt, self.metric_rows))
            self.metric_steps, self.metric_rows = [], []
        self.last_sent = time.perf_counter()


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
        self.recording_id = recording_id(self.config, _random_digest(env.task))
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
        self.rec.save(self.path, default_blueprint=default_blueprint(names))
        self.rec.send_recording_name(
            f"{self.config['task']} / {self.config['controller']}"
            + (f" / seed {self.config['seed']}" if "seed" in self.config else "")
        )
        self._edge_index = np.ascontiguousarray(self.scene.edges, dtype=np.int64).ravel()
        self._batch = _Batch(self.rec, self.scene.dt)
        self._log_static()

    # -- static -------------------------------------------------------------------------------------

    def _log_static(self) -> None:
        rec, scene = self.rec, self.scene
        rec.log("/", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        rec.log("config", rr.TextDocument(json.dumps(self.config, indent=2, sort_keys=True),
                                          media_type=rr.MediaType.TEXT), static=True)
        for obstacle in scene.obstacles:
            _log_obstacle(rec, obstacle)
        if len(scene.targets):
            rec.log("scene/targets", rr.Points3D(scene.targets, radii=0.004, colors=[[40, 180, 60]]),
                    static=True)
        radius = max(float(scene.object_radius), 0.003)
        rec.log("object/points", rr.Points3D.from_fields(radii=[radius], colors=[[60, 110, 220]]), static=True)
        rec.log("object/edges", rr.LineStrips3D.from_fields(radii=[radius / 3], colors=[[90, 140, 240]]),
                static=True)
        rec.log("desired/delta", rr.Arrows3D.from_fields(colors=[[40, 180, 60]]), static=True)
        rec.log("predicted/delta", rr.Arrows3D.from_fields(colors=[[230, 140, 30]]), static=True)
        rec.log("command", rr.Arrows3D.from_fields(colors=[[220, 40, 40]]), static=True)
        rec.log("constraints/cones", rr.LineStrips3D.from_fields(colors=[[200, 60, 200]]), static=True)
        rec.log("constraints/collision_normals", rr.Arrows3D.from_fields(colors=[[230, 200, 30]]), static=True)
        for name in self._grippers:
            rec.log(f"grippers/{name}", rr.Boxes3D(half_sizes=[[_GRIPPER_HALF] * 3], colors=[[220, 60, 60]],
                                                   fill_mode="solid"), static=True)

    # -- per step -----------------------------------------------------------------------------------

    def _set_time(self, k: int) -> None:
        """Time of the rare entries logged one by one (status lines, cones, clears)."""
        self.rec.set_time("step", sequence=int(k))
        self.rec.set_time("sim_time", duration=_duration([k], self.scene.dt)[0])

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
                            vectors=_CONE_LENGTH * np.array([n for _, n in normals], dtype=float))
            logged.add("constraints/collision_normals")
        cones = debug.get("cones")
        if cones or self._debug_logged - logged:
            self._set_time(self._batch.k)
        if cones:  # variable shape and only while stretched: logged one by one
            self.rec.log("constraints/cones", rr.LineStrips3D(_cone_strips(cones)))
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

    def __enter__(self) -> Recorder:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def read_recording(path) -> dict[str, dict[str, dict]]:
    """Decoded contents of the recording store of ``path``: ``{entity: {component: {step: value}}}``.

    Static data has step ``None``; values are Python lists (Arrow ``to_pylist``). Chunk and row ids
    are left out, so two recordings of the same rollout decode to equal dictionaries.
    """
    out: dict[str, dict[str, dict]] = {}
    for chunk in rr.chunk.RrdReader(str(path)).stream():
        batch = chunk.to_record_batch()
        names = batch.schema.names
        steps = batch.column(names.index("step")).to_pylist() if "step" in names else [None] * batch.num_rows
        entity = out.setdefault(chunk.entity_path, {})
        for i, field in enumerate(batch.schema):
            meta = {k.decode(): v.decode() for k, v in (field.metadata or {}).items()}
            if meta.get("rerun:kind", meta.get("kind")) != "data":
                continue
            column = entity.setdefault(meta.get("rerun:component", field.name), {})
            for step, value in zip(steps, batch.column(i).to_pylist(), strict=True):
                if value is not None:
                    column[step] = value
    return out


def blueprint_count(path) -> int:
    """Number of blueprint stores embedded in the recording file ``path``."""
    return len(rr.chunk.RrdReader(str(path)).blueprints())
