"""Reading a recording file back: its decoded contents and its blueprints."""

from __future__ import annotations

import rerun as rr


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
