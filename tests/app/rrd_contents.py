"""Reading a Rerun recording back with Rerun's own Python API (``rerun.chunk.RrdReader``,
rerun-sdk 0.41): per entity, its rows, the ``sim_time`` stamps and every data column."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rerun.chunk import RrdReader


@dataclass
class EntityData:
    rows: int = 0
    static: bool = False
    times_s: list[float] = field(default_factory=list)
    columns: dict[str, list[Any]] = field(default_factory=dict)  # "Archetype:component" -> values per row


def read_recording(path: Path) -> dict[str, EntityData]:
    """Entity path (``world/points``, no leading slash) -> what was logged there."""
    out: dict[str, EntityData] = {}
    for chunk in RrdReader(str(path)).stream():
        entity = out.setdefault(chunk.entity_path.lstrip("/"), EntityData())
        entity.rows += chunk.num_rows
        entity.static = entity.static or chunk.is_static
        batch = chunk.to_record_batch()
        for i, f in enumerate(batch.schema):
            kind = (f.metadata or {}).get(b"rerun:kind", b"").decode()
            if kind == "index" and f.name == "sim_time":
                entity.times_s += [v.value / 1e9 for v in batch.column(i) if v.is_valid]
            elif kind == "data":
                entity.columns.setdefault(f.name, []).extend(batch.column(i).to_pylist())
    return out


def labels(entity: EntityData) -> list[str]:
    """Every label logged on an entity, over all rows."""
    return [
        label
        for name, rows in entity.columns.items()
        if name.endswith(":labels")
        for row in rows
        for label in row or []
    ]


def texts(entity: EntityData) -> list[str]:
    return [t for name, rows in entity.columns.items() if name.endswith(":text") for row in rows for t in row or []]
