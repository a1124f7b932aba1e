"""Hand-written scenario folders for the batch tests: short open corridors (a few seconds
of simulated time each) and a ``manifest.jsonl`` in the generator's format."""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path

CORRIDOR = """format: 1
name: {name}
description: A short open corridor; nothing blocks the way.
seed: {seed}
map:
  size: [5.0, 2.0]
  walls:
    - {{from: [0.0, 0.0], to: [5.0, 0.0]}}
    - {{from: [5.0, 0.0], to: [5.0, 2.0]}}
    - {{from: [5.0, 2.0], to: [0.0, 2.0]}}
    - {{from: [0.0, 2.0], to: [0.0, 0.0]}}
robot:
  start: [1.0, 1.0, 0.0]
goal:
  position: [{goal_x}, 1.0]
"""


def write_corridors(folder: Path, labels: Mapping[str, tuple[str, str | None]], manifest: bool = True) -> Path:
    """One corridor file per name (goals 3.5, 3.6, ... m along it) and, with ``manifest``,
    its line ``{file, name, family, intended_outcome, params}``; ``labels`` maps a name to
    (family, intended outcome)."""
    folder.mkdir(parents=True, exist_ok=True)
    lines = []
    for i, (name, (family, intended)) in enumerate(labels.items()):
        goal_x = round(3.5 + 0.1 * i, 2)
        (folder / f"{name}.yaml").write_text(CORRIDOR.format(name=name, seed=i, goal_x=goal_x))
        entry = {"file": f"{name}.yaml", "name": name, "family": family, "intended_outcome": intended}
        lines.append(json.dumps({**entry, "params": {"goal_x": goal_x}}))
    if manifest:
        (folder / "manifest.jsonl").write_text("\n".join(lines) + "\n")
    return folder
