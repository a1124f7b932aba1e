"""Nothing lost: ``bt-envtool run`` leaves a valid report.json whatever happens to the
episode (it is killed with SIGKILL, the run is stopped with SIGTERM), and an output
directory it cannot write is one sentence and exit code 2 before any world is built.

The runs are real CLI processes on open_corridor, stopped once the tree has ticked (the
first tree snapshot on stdout)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
ESSENTIAL = {"outcome", "reason", "scenario", "seed", "sim_time_s", "counts", "faults", "sensor_noise", "ground_truth"}


def _start(out: Path) -> subprocess.Popen[str]:
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    cmd = [sys.executable, "-m", "bt_envtool.cli", "run", "open_corridor", "--out", str(out), "--view", "ascii"]
    proc = subprocess.Popen(
        [*cmd, "--no-progress", "--fault", "frames:0.2"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )
    assert proc.stdout is not None
    first = proc.stdout.readline()  # the tree's first snapshot: the episode is ticking
    assert first.startswith("--- t ="), first
    time.sleep(1.0)
    return proc


def _episode_pid(parent: int) -> int:
    """The child that runs the episode (not multiprocessing's resource tracker)."""
    for pid in Path(f"/proc/{parent}/task/{parent}/children").read_text().split():
        if b"spawn_main" in Path(f"/proc/{pid}/cmdline").read_bytes():
            return int(pid)
    raise AssertionError("no episode process")


def _report(out: Path) -> dict[str, object]:
    report = json.loads((out / "report.json").read_text())
    assert set(report) >= ESSENTIAL
    assert not list(out.glob(".report.json.*")), "no temporary file left behind"
    return report  # type: ignore[no-any-return]


@pytest.mark.slow
@pytest.mark.sim
def test_a_run_whose_episode_process_is_killed_still_leaves_a_report(tmp_path: Path) -> None:
    proc = _start(tmp_path / "out")
    os.kill(_episode_pid(proc.pid), signal.SIGKILL)
    stdout, _ = proc.communicate(timeout=120)
    assert proc.returncode == 1
    report = _report(tmp_path / "out")
    assert report["outcome"] == "error"
    assert "killed by SIGKILL" in str(report["reason"]) and "at t = " in str(report["reason"])
    assert float(report["sim_time_s"]) > 0.0 and report["counts"]["ticks"] > 0  # type: ignore[index]
    assert report["faults"][0]["fault"] == "frames:0.2"  # type: ignore[index]
    assert "killed by SIGKILL" in stdout


@pytest.mark.slow
@pytest.mark.sim
def test_sigterm_ends_the_run_with_outcome_error_reason_interrupted(tmp_path: Path) -> None:
    proc = _start(tmp_path / "out")
    proc.send_signal(signal.SIGTERM)
    proc.communicate(timeout=120)
    assert proc.returncode == 1
    report = _report(tmp_path / "out")
    assert report["outcome"] == "error"
    assert str(report["reason"]).startswith("interrupted (SIGTERM) at t = ")
    assert report["ground_truth"], "the episode itself wrote this one: scored as usual"


def test_an_output_directory_that_cannot_be_written_is_one_sentence_and_exit_2() -> None:
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    done = subprocess.run(
        [sys.executable, "-m", "bt_envtool.cli", "run", "open_corridor", "--out", "/proc/x"],
        capture_output=True,
        text=True,
        env=env,
        timeout=60,
    )
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == [
        "bt-envtool: cannot write the output directory /proc/x: No such file or directory"
    ]
    assert done.stdout == ""
