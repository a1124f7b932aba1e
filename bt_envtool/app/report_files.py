"""Writing a run's files so that a reader, or a crash, never sees half of one: JSON and
text replaced atomically, and the output directory checked before any work is done."""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from typing import Any

from bt_envtool.errors import UserInputError


def _read_umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


_UMASK = _read_umask()


def write_report(path: Path, report: dict[str, Any]) -> None:
    """Write ``report`` as JSON atomically: a temporary file in the same directory, then
    :func:`os.replace`, so a reader (or a crash) never sees half a report."""
    write_text_atomic(path, json.dumps(report, indent=2, allow_nan=False) + "\n")


def write_text_atomic(path: Path, text: str) -> None:
    """Replace ``path`` by ``text`` in one step (the directory is created if needed)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        os.fchmod(fd, 0o666 & ~_UMASK)  # mkstemp makes it 0600; a report is as readable as any file
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def check_output_dir(path: Path) -> None:
    """Create ``path`` and check that files can be written there, or raise
    :class:`~bt_envtool.errors.UserInputError` in one sentence (before any work is done)."""
    try:
        path.mkdir(parents=True, exist_ok=True)
        probe = tempfile.NamedTemporaryFile(prefix=".write-test.", dir=path, delete=True)  # noqa: SIM115
        probe.close()
    except OSError as exc:
        why = exc.strerror or str(exc)
        raise UserInputError(f"cannot write the output directory {path}: {why}") from None
