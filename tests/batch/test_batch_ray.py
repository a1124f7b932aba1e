"""bt-envtool batch on a real local Ray with real SAPIEN episodes (short open corridors,
seconds of simulated time each). One Ray session with 2 CPUs serves the whole module;
the batch reuses it instead of starting its own.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import signal
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from bt_envtool import cli
from bt_envtool.batch.driver import BatchOptions, run_batch
from bt_envtool.batch.ray_session import RaySession, start_ray
from bt_envtool.batch.task import TASK_NAME

from .tiny_suite import write_corridors

pytestmark = [pytest.mark.sim, pytest.mark.slow]

LABELS = {
    "corridor_a": ("open", "reached_goal"),
    "corridor_b": ("open", "reached_goal"),
    # Labelled as a scenario without a usable object: reaching the goal is the wrong outcome.
    "corridor_c": ("decoy", "infeasible_no_object"),
}


@pytest.fixture(scope="module")
def ray_session() -> Iterator[RaySession]:
    session = start_ray(None, num_cpus=2)
    yield session
    session.shutdown()


def _lines(out: Path) -> list[dict[str, Any]]:
    return [json.loads(line) for line in (out / "results.jsonl").read_text().splitlines()]


@pytest.fixture(scope="module")
def first_batch(ray_session: RaySession, tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, int, str]:
    root = tmp_path_factory.mktemp("batch")
    suite, out = write_corridors(root / "suite", LABELS), root / "out"
    stdout = io.StringIO()
    with contextlib.redirect_stdout(stdout):
        code = cli.main(["batch", str(suite), "--workers", "2", "--out", str(out), "--no-progress"])
    return suite, out, code, stdout.getvalue()


def test_a_batch_writes_results_runs_and_the_summary(first_batch: tuple[Path, Path, int, str]) -> None:
    _, out, code, stdout = first_batch
    assert code == 0
    lines = _lines(out)
    assert sorted(r["name"] for r in lines) == sorted(LABELS)
    for record in lines:
        assert record["outcome"] == "reached_goal", record["reason"]
        assert record["family"] == LABELS[record["name"]][0]
        assert record["correct"] is (record["name"] != "corridor_c")
        assert record["deterministic"] and record["seed"] == sorted(LABELS).index(record["name"])
        run = out / "runs" / record["name"]
        assert json.loads((run / "report.json").read_text())["outcome"] == "reached_goal"
        assert (run / "run.png").stat().st_size > 1000
    summary = json.loads((out / "summary.json").read_text())
    assert (summary["correct"]["successes"], summary["correct"]["trials"]) == (2, 3)
    assert summary["failures"] == [
        {"code": "unexpected_reached_goal", "behaviour": None, "count": 1, "scenarios": ["corridor_c"]}
    ]
    assert summary["batch"]["episodes_per_hour"] > 0
    assert (out / "summary.md").is_file() and (out / "summary.png").stat().st_size > 10_000
    assert "decoy" in stdout and "episodes/hour" in stdout
    print(f"tiny batch: {summary['batch']}, wall median {summary['times']['wall_time_s']['median']} s")


def test_resume_runs_only_what_is_missing(first_batch: tuple[Path, Path, int, str]) -> None:
    suite, out, _, _ = first_batch
    before = _lines(out)
    kept, dropped = before[:2], before[2]
    (out / "results.jsonl").write_text("".join(json.dumps(r) + "\n" for r in kept))
    result = run_batch(suite, out, BatchOptions(workers=2, resume=True, progress=False))
    assert [r["name"] for r in result.records] == [dropped["name"]] and result.skipped == 2
    after = _lines(out)
    assert after[:2] == kept  # the finished episodes are untouched
    assert after[2]["name"] == dropped["name"] and after[2]["outcome"] == "reached_goal"
    again = run_batch(suite, out, BatchOptions(workers=2, resume=True, progress=False))
    assert again.records == [] and again.skipped == 3


def _ray_descendants(name: str) -> list[int]:
    """Processes below this one whose title is ``ray::<name>`` (Ray's title while a task runs)."""
    parents: dict[int, int] = {}
    titles: dict[int, str] = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
            titles[int(entry.name)] = (entry / "cmdline").read_bytes().split(b"\0")[0].decode(errors="replace")
        except OSError:
            continue
        parents[int(entry.name)] = int(stat.rsplit(")", 1)[1].split()[1])
    me, found = os.getpid(), []
    for pid, title in titles.items():
        ancestor = pid
        while ancestor in parents and ancestor not in (0, 1, me):
            ancestor = parents[ancestor]
        if ancestor == me and title.startswith(f"ray::{name}"):
            found.append(pid)
    return found


def test_a_killed_worker_costs_only_its_episode(ray_session: RaySession, tmp_path: Path) -> None:
    suite = write_corridors(
        tmp_path / "suite", {"corridor_d": ("open", "reached_goal"), "corridor_e": ("open", "reached_goal")}
    )
    killed: list[int] = []

    def kill_one_running_episode() -> None:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and not killed:
            running = _ray_descendants(TASK_NAME)
            if running:
                time.sleep(1.0)  # mid-run: the world is being built or the robot drives
                os.kill(running[0], signal.SIGKILL)
                killed.append(running[0])
            time.sleep(0.2)

    killer = threading.Thread(target=kill_one_running_episode, daemon=True)
    killer.start()
    result = run_batch(suite, tmp_path / "out", BatchOptions(workers=2, progress=False))
    killer.join(timeout=5)
    assert killed, "no running episode was found to kill"
    outcomes = sorted(r["outcome"] for r in result.records)
    assert outcomes == ["error", "reached_goal"]
    error = next(r for r in result.records if r["outcome"] == "error")
    assert error["failure"] == {"behaviour": None, "code": "worker_crashed"}
    assert "worker process died" in error["reason"]
    assert len(_lines(tmp_path / "out")) == 2
    assert json.loads((tmp_path / "out" / "runs" / error["name"] / "report.json").read_text())["outcome"] == "error"


def test_episode_timeout_ends_a_running_episode(ray_session: RaySession, tmp_path: Path) -> None:
    suite = write_corridors(tmp_path / "suite", {"slow": ("open", "reached_goal")})
    result = run_batch(suite, tmp_path / "out", BatchOptions(workers=1, episode_timeout_s=1.5, progress=False))
    (record,) = result.records  # left alone, this corridor ends with reached_goal (see the first batch)
    assert record["outcome"] == "timeout" and record["correct"] is False
    assert record["failure"]["code"] == "episode_timeout" and "--episode-timeout 1.5 s" in record["reason"]
    assert record["wall_time_s"] >= 1.5
    deadline = time.monotonic() + 20.0
    while _ray_descendants(TASK_NAME) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert not _ray_descendants(TASK_NAME)  # the worker running it was stopped


def _listening_sockets() -> dict[int, str]:
    """Socket inode -> local address of every listening TCP socket on this machine."""
    found: dict[int, str] = {}
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        for line in Path(table).read_text().splitlines()[1:]:
            fields = line.split()
            if fields[3] == "0A":  # LISTEN
                found[int(fields[9])] = fields[1].split(":")[0]
    return found


def _is_loopback(hex_address: str) -> bool:
    if len(hex_address) == 8:  # IPv4, little-endian bytes: 127.x.x.x
        return hex_address.endswith("7F")
    return hex_address in ("00000000000000000000000001000000", "0000000000000000FFFF00000100007F")


def test_local_ray_listens_on_loopback_only(ray_session: RaySession) -> None:
    listening = _listening_sockets()
    me = os.getpid()
    ours: list[tuple[int, str]] = []
    for pid in [me, *_ray_descendants("")]:
        for fd in Path(f"/proc/{pid}/fd").iterdir():
            try:
                target = os.readlink(fd)
            except OSError:
                continue
            if target.startswith("socket:[") and int(target[8:-1]) in listening:
                ours.append((pid, listening[int(target[8:-1])]))
    assert ours, "Ray's processes listen on no TCP port at all?"
    assert all(_is_loopback(address) for _, address in ours), ours
