"""Per-step data of a recording, sent in batches (one chunk per entity) rather than one log call each."""

from __future__ import annotations

import time

import numpy as np
import pyarrow as pa
import pyarrow.compute  # noqa: F401  (Chunk.from_record_batch imports it on first use: ~25 ms, paid here)
import rerun as rr

BATCH_STEPS = 20  # per-step data is sent in batches of this many steps (and at close) ...
BATCH_SECONDS = 0.5  # ... or after this long, whichever comes first


def sim_duration(steps: np.ndarray, dt: float) -> np.ndarray:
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
    columns = [pa.array(np.asarray(steps, dtype=np.int64)), pa.array(sim_duration(steps, dt))]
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


class Batch:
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
                                                 rr.TimeColumn("sim_time", duration=sim_duration(k, self.dt))],
                                  columns=columns)
            steps.clear()
            for v in fields.values():
                v.clear()
        if self.metric_rows:
            self.rec.send_chunks(_scalar_chunks(self.metric_steps, self.dt, self.metric_rows))
            self.metric_steps, self.metric_rows = [], []
        self.last_sent = time.perf_counter()
