"""Report files: written whole or not at all, readable like any file, and an output
directory that cannot be written is refused in one sentence."""

from __future__ import annotations

import json
import os
import stat
from pathlib import Path

import pytest

from bt_envtool.app.report import crash_report
from bt_envtool.app.report_files import check_output_dir, write_report
from bt_envtool.errors import UserInputError


def test_a_report_is_replaced_in_one_step_and_leaves_no_temporary_file(tmp_path: Path) -> None:
    path = tmp_path / "deep" / "report.json"
    write_report(path, {"outcome": "error", "n": 1})
    write_report(path, {"outcome": "reached_goal", "n": 2})
    assert json.loads(path.read_text()) == {"outcome": "reached_goal", "n": 2}
    assert [p.name for p in path.parent.iterdir()] == ["report.json"]
    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE(path.stat().st_mode) == 0o666 & ~umask


def test_a_write_that_fails_half_way_leaves_the_old_report_whole(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    path = tmp_path / "report.json"
    write_report(path, {"outcome": "error"})

    def disk_full(fd: int) -> None:
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "fsync", disk_full)  # the new text is written, not yet safe
    with pytest.raises(OSError):
        write_report(path, {"outcome": "reached_goal", "padding": "x" * 100_000})
    assert json.loads(path.read_text()) == {"outcome": "error"}
    assert [p.name for p in tmp_path.iterdir()] == ["report.json"]


def test_output_directories_that_cannot_be_written_are_one_sentence(tmp_path: Path) -> None:
    check_output_dir(tmp_path / "new" / "dir")
    assert (tmp_path / "new" / "dir").is_dir() and not list((tmp_path / "new" / "dir").iterdir())
    (tmp_path / "a_file").write_text("")
    for bad in (Path("/proc/x"), tmp_path / "a_file"):
        with pytest.raises(UserInputError) as err:
            check_output_dir(bad)
        assert str(err.value).startswith(f"cannot write the output directory {bad}: ") and "\n" not in str(err.value)


def test_a_crash_report_has_the_run_reports_fields_filled_from_the_last_progress() -> None:
    progress = {"sim_time_s": 12.5, "wall_time_s": 25.0, "counts": {"ticks": 250, "frames": 60}, "faults": [{"x": 1}]}
    report = crash_report(
        reason="the episode process was killed by SIGSEGV at t = 12.5 s",
        scenario="s",
        scenario_file="s.yaml",
        seed=3,
        deterministic=True,
        sensor_noise="kinect",
        progress=progress,
    )
    assert report["outcome"] == "error" and report["sim_time_s"] == 12.5 and report["rtf"] == 0.5
    assert report["counts"]["ticks"] == 250 and report["counts"]["slips"] == 0 and report["camera_hz"] == 4.8
    assert report["faults"] == [{"x": 1}]
    json.dumps(report, allow_nan=False)
