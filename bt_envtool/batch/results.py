"""A batch's results on disk.

* ``OUT/results.jsonl``: one JSON line per finished episode, appended as it finishes:
  the run report plus ``name``, ``file``, ``family``, ``intended_outcome``, ``correct``
  (the outcome is the intended one; None when unlabelled) and the wall-clock stamps
  ``batch_started_at``, ``episode_started_at``, ``finished_at`` (Unix time [s]).
* ``OUT/runs/NAME/``: the episode's ``report.json`` and pictures.

Each line is written whole with one ``write``, then flushed and fsync'ed, so a crash of
the driver loses at most the line being written; a torn last line is cut off when the
file is opened again (append, not rewrite-and-rename, so that a batch of thousands of
episodes does not rewrite megabytes per episode).
"""

from __future__ import annotations

import json
import logging
import os
import shutil
from collections.abc import Mapping
from pathlib import Path
from typing import Any, TextIO

from bt_envtool.batch.episodes import EpisodeSpec

_log = logging.getLogger(__name__)

RESULTS = "results.jsonl"
RUNS = "runs"
REPORT = "report.json"


def make_record(
    report: Mapping[str, Any],
    spec: EpisodeSpec,
    *,
    batch_started_at: float,
    episode_started_at: float,
    finished_at: float,
) -> dict[str, Any]:
    """The results line of an episode: its run report with the manifest's labels."""
    intended = spec.intended_outcome
    outcome = report.get("outcome")
    record = dict(report)
    record.update(
        name=spec.name,
        file=spec.file,
        family=spec.family,
        intended_outcome=intended,
        correct=None if intended is None else outcome == intended,
        batch_started_at=round(batch_started_at, 3),
        episode_started_at=round(episode_started_at, 3),
        finished_at=round(finished_at, 3),
    )
    return record


def batch_report(spec: EpisodeSpec, *, outcome: str, reason: str, code: str, wall_time_s: float) -> dict[str, Any]:
    """A report for an episode the batch ended itself (a hung or crashed worker, a file
    that does not load): the run report's keys that still mean something, the others None.

    Args:
        outcome: ``timeout`` or ``error``.
        reason: one sentence.
        code: the failure code (``episode_timeout``, ``worker_crashed``, ...).
        wall_time_s: wall time [s] from submission to the end.
    """
    return {
        "outcome": outcome,
        "reason": reason,
        "failure": {"behaviour": None, "code": code},
        "scenario": spec.name,
        "scenario_file": str(spec.path),
        "seed": None,
        "deterministic": True,
        "sim_time_s": None,
        "wall_time_s": round(wall_time_s, 3),
        "setup_s": None,
        "rtf": None,
        "pictures": {},
    }


def run_dir(out: Path, name: str) -> Path:
    return out / RUNS / name


def write_run_files(out: Path, name: str, report: Mapping[str, Any], files: Mapping[str, bytes]) -> Path:
    """Replace ``OUT/runs/NAME/`` with the episode's pictures and its ``report.json``."""
    folder = run_dir(out, name)
    if folder.exists():
        shutil.rmtree(folder)
    folder.mkdir(parents=True)
    for file_name, content in files.items():
        if Path(file_name).name != file_name or file_name == REPORT:
            continue  # only plain file names; the report is written from the record below
        (folder / file_name).write_bytes(content)
    (folder / REPORT).write_text(json.dumps(report, indent=2, allow_nan=False) + "\n")
    return folder


def read_results(out: Path) -> list[dict[str, Any]]:
    """The lines of ``OUT/results.jsonl`` (none when it does not exist); a line that is not
    a JSON object (a torn last line) is skipped with a warning."""
    path = out / RESULTS
    if not path.is_file():
        return []
    records: list[dict[str, Any]] = []
    for number, line in enumerate(path.read_text(encoding="utf-8").splitlines(), start=1):
        if not line.strip():
            continue
        try:
            record = json.loads(line)
        except json.JSONDecodeError:
            _log.warning("%s: line %d is not valid JSON; skipped", path, number)
            continue
        if isinstance(record, dict) and "name" in record:
            records.append(record)
        else:
            _log.warning("%s: line %d is not an episode record; skipped", path, number)
    return records


def _cut_torn_tail(path: Path) -> None:
    """Truncate ``path`` after its last newline (a line the driver was writing when it died)."""
    with path.open("rb+") as f:
        f.seek(0, os.SEEK_END)
        size = f.tell()
        if size == 0:
            return
        f.seek(size - 1)
        if f.read(1) == b"\n":
            return
        f.seek(0)
        data = f.read()
        keep = data.rfind(b"\n") + 1
        _log.warning("%s: cutting a torn last line (%d bytes)", path, size - keep)
        f.truncate(keep)


class ResultsWriter:
    """Appends episode records to ``OUT/results.jsonl``, one whole line each, durably."""

    def __init__(self, out: Path) -> None:
        out.mkdir(parents=True, exist_ok=True)
        self.path = out / RESULTS
        if self.path.exists():
            _cut_torn_tail(self.path)
        self._file: TextIO = self.path.open("a", encoding="utf-8")

    def append(self, record: Mapping[str, Any]) -> None:
        line = json.dumps(record, allow_nan=False, separators=(",", ":")) + "\n"
        self._file.write(line)
        self._file.flush()
        os.fsync(self._file.fileno())

    def close(self) -> None:
        self._file.close()

    def __enter__(self) -> ResultsWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
