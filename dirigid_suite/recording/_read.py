"""Reading a recording file back: its decoded contents and its blueprints."""

from __future__ import annotations

import rerun as rr

# Archetypes that hold one value per entity and step: their components decode to that value, not to a
# one-element list (a metric is a float, a text a str, a transform one vector).
MONO_ARCHETYPES = ("Scalars", "TextDocument", "TextLog", "Transform3D")


def read_recording(path) -> dict[str, dict[str, dict]]:
    """Decoded contents of the recording store of ``path``: ``{entity: {component: {step: value}}}``.

    Static data has step ``None``. Components of :data:`MONO_ARCHETYPES` decode to their one value
    (``data["/metrics/task_error"]["Scalars:scalars"][10]`` is a float); batches (points, arrows,
    strips, colours) stay Python lists (Arrow ``to_pylist``). Chunk and row ids are left out, so two
    recordings of the same rollout decode to equal dictionaries.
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
            component = meta.get("rerun:component", field.name)
            mono = component.split(":")[0] in MONO_ARCHETYPES
            column = entity.setdefault(component, {})
            for step, value in zip(steps, batch.column(i).to_pylist(), strict=True):
                if value is not None:
                    column[step] = value[0] if mono and isinstance(value, list) and len(value) == 1 else value
    return out


def blueprint_count(path) -> int:
    """Number of blueprint stores embedded in the recording file ``path``."""
    return len(rr.chunk.RrdReader(str(path)).blueprints())
