"""A batch's episodes: the scenario files of a folder, labelled by its ``manifest.jsonl``.

The manifest (written by ``bt-envtool generate``) has one JSON object per line::

    {"file": "bridge_000.yaml", "name": "bridge_000", "family": "bridge",
     "intended_outcome": "reached_goal", "params": {...}}

The label lives only there: the robot never sees it. A folder without a manifest, or a
file the manifest does not list, still runs: its family is ``unknown`` and its intended
outcome None (the episode counts in the totals, not in correctness).
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from bt_envtool.errors import UserInputError

MANIFEST = "manifest.jsonl"
UNKNOWN_FAMILY = "unknown"
SCENARIO_SUFFIXES = (".yaml", ".yml")
# The outcomes a manifest may intend (the run report's outcomes that a scenario can be
# built to have).
INTENDED_OUTCOMES = ("reached_goal", "infeasible_no_object")
# An episode's name becomes a folder name (OUT/runs/NAME): no separators, no leading dot.
_SAFE_NAME = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.-]*")


@dataclass(frozen=True)
class EpisodeSpec:
    """One episode of a batch.

    Attributes:
        name: the episode's name (the manifest's ``name``, else the file's stem); unique in
            the batch, it names ``OUT/runs/NAME/`` and is what ``--resume`` matches.
        file: the file's name inside the folder.
        path: the file.
        family: the generator family, or ``unknown``.
        intended_outcome: ``reached_goal``, ``infeasible_no_object`` or None (unlabelled).
        params: the parameters the generator drew (empty when unknown).
    """

    name: str
    file: str
    path: Path
    family: str = UNKNOWN_FAMILY
    intended_outcome: str | None = None
    params: dict[str, Any] = field(default_factory=dict)


def _manifest_entries(path: Path) -> dict[str, dict[str, Any]]:
    """file name -> manifest entry; a malformed line is a :class:`UserInputError`."""
    entries: dict[str, dict[str, Any]] = {}
    for number, line in enumerate(path.read_text(encoding="utf-8").splitlines(), start=1):
        if not line.strip():
            continue
        where = f"{path}: line {number}"
        try:
            entry = json.loads(line)
        except json.JSONDecodeError as exc:
            raise UserInputError(f"{where} is not valid JSON ({exc.msg})") from None
        if not isinstance(entry, dict) or not isinstance(entry.get("file"), str):
            raise UserInputError(f'{where} must be a JSON object with a "file" string')
        intended = entry.get("intended_outcome")
        if intended is not None and intended not in INTENDED_OUTCOMES:
            allowed = ", ".join(INTENDED_OUTCOMES)
            raise UserInputError(f"{where}: intended_outcome must be one of {allowed} or null, got {intended!r}")
        if entry["file"] in entries:
            raise UserInputError(f"{where} lists {entry['file']} a second time")
        entries[entry["file"]] = entry
    return entries


def discover_episodes(directory: Path) -> list[EpisodeSpec]:
    """The episodes of ``directory`` (its ``*.yaml`` / ``*.yml`` files, sorted by name).

    Raises:
        UserInputError: the folder is missing or has no scenario file, the manifest is
            malformed or lists a file the folder lacks, or two episodes share a name.
    """
    if not directory.is_dir():
        raise UserInputError(f"{directory} is not a directory of scenario files")
    files = sorted(p for p in directory.iterdir() if p.is_file() and p.suffix in SCENARIO_SUFFIXES)
    if not files:
        raise UserInputError(f"{directory} has no scenario files (*.yaml)")
    manifest_path = directory / MANIFEST
    entries = _manifest_entries(manifest_path) if manifest_path.is_file() else {}
    present = {p.name for p in files}
    missing = sorted(set(entries) - present)
    if missing:
        raise UserInputError(f"{manifest_path} lists {missing[0]}, which {directory} does not have")
    specs: list[EpisodeSpec] = []
    seen: dict[str, str] = {}
    for path in files:
        entry = entries.get(path.name, {})
        name = str(entry.get("name") or path.stem)
        if not _SAFE_NAME.fullmatch(name):
            raise UserInputError(f"{path.name} in {directory}: the episode name {name!r} cannot name a folder")
        if name in seen:
            raise UserInputError(f"{path.name} and {seen[name]} in {directory} are both named {name!r}")
        seen[name] = path.name
        specs.append(
            EpisodeSpec(
                name=name,
                file=path.name,
                path=path,
                family=str(entry.get("family") or UNKNOWN_FAMILY),
                intended_outcome=entry.get("intended_outcome"),
                params=dict(entry.get("params") or {}),
            )
        )
    return specs
