"""A batch's inputs and bookkeeping without Ray: the folder and its manifest, the
results file, what --resume skips, and the one-sentence errors of bad input."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from bt_envtool import cli
from bt_envtool.batch.driver import pending_episodes
from bt_envtool.batch.episodes import discover_episodes
from bt_envtool.batch.results import ResultsWriter, read_results
from bt_envtool.errors import UserInputError

from .tiny_suite import write_corridors

LABELS = {"a": ("open", "reached_goal"), "b": ("open", "reached_goal"), "c": ("decoy", "infeasible_no_object")}
REPO = Path(__file__).resolve().parents[2]


def test_the_manifest_labels_each_file(tmp_path: Path) -> None:
    specs = discover_episodes(write_corridors(tmp_path, LABELS))
    assert [(s.name, s.file, s.family, s.intended_outcome) for s in specs] == [
        ("a", "a.yaml", "open", "reached_goal"),
        ("b", "b.yaml", "open", "reached_goal"),
        ("c", "c.yaml", "decoy", "infeasible_no_object"),
    ]
    assert specs[2].params == {"goal_x": 3.7}


def test_a_folder_without_a_manifest_runs_unlabelled(tmp_path: Path) -> None:
    specs = discover_episodes(write_corridors(tmp_path, LABELS, manifest=False))
    assert {(s.family, s.intended_outcome) for s in specs} == {("unknown", None)}


@pytest.mark.parametrize(
    ("manifest", "message"),
    [
        ('{"file": "zzz.yaml"}\n', "lists zzz.yaml, which"),
        ('{"file": "a.yaml", "intended_outcome": "won"}\n', "intended_outcome must be one of"),
        ("not json\n", "line 1 is not valid JSON"),
        ('{"file": "a.yaml", "name": "../escape"}\n', "cannot name a folder"),
    ],
)
def test_a_broken_manifest_is_one_sentence(tmp_path: Path, manifest: str, message: str) -> None:
    write_corridors(tmp_path, LABELS, manifest=False)
    (tmp_path / "manifest.jsonl").write_text(manifest)
    with pytest.raises(UserInputError, match=message.replace(".", r"\.")):
        discover_episodes(tmp_path)


def test_results_lines_survive_a_torn_write_and_resume_skips_them(tmp_path: Path) -> None:
    folder = write_corridors(tmp_path / "suite", LABELS)
    out = tmp_path / "out"
    with ResultsWriter(out) as writer:
        writer.append({"name": "a", "outcome": "reached_goal"})
    with (out / "results.jsonl").open("a") as f:
        f.write('{"name": "b", "outc')  # the driver died mid-line
    assert [r["name"] for r in read_results(out)] == ["a"]
    with pytest.raises(UserInputError, match="already holds 1 episodes; pass --resume"):
        pending_episodes(folder, out, resume=False)
    todo, skipped = pending_episodes(folder, out, resume=True)
    assert ([s.name for s in todo], skipped) == (["b", "c"], 1)
    with ResultsWriter(out) as writer:  # opening again cuts the torn line
        writer.append({"name": "b", "outcome": "error"})
    lines = (out / "results.jsonl").read_text().splitlines()
    assert [json.loads(line)["name"] for line in lines] == ["a", "b"]


@pytest.mark.parametrize("make", ["missing", "empty"])
def test_a_missing_or_empty_folder_is_one_sentence_and_exit_2(
    tmp_path: Path, make: str, capsys: pytest.CaptureFixture[str]
) -> None:
    folder = tmp_path / "suite"
    if make == "empty":
        folder.mkdir()
        (folder / "notes.txt").write_text("no scenarios here")
    assert cli.main(["batch", str(folder), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and str(folder) in err
    assert ("not a directory" if make == "missing" else "has no scenario files") in err


def test_a_bad_address_is_one_sentence_and_exit_2(tmp_path: Path) -> None:
    folder = write_corridors(tmp_path / "suite", LABELS)
    env = {k: v for k, v in os.environ.items() if not k.startswith("RAY_")}
    env["PYTHONPATH"] = str(REPO)
    for address, says in (("127.0.0.1:1", "cannot reach a Ray cluster at 127.0.0.1:1"), ("nowhere", "HOST:PORT")):
        proc = subprocess.run(
            [sys.executable, "-m", "bt_envtool.cli", "batch", str(folder), "--address", address],
            cwd=tmp_path,
            env=env,
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert proc.returncode == 2, proc.stderr
        assert proc.stderr.count("\n") == 1 and says in proc.stderr, proc.stderr
        assert not (tmp_path / "batch_out" / "results.jsonl").exists()


def test_batch_fault_specs_reach_every_episode_and_a_bad_one_exits_2(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from bt_envtool.batch import driver

    seen: list[driver.BatchOptions] = []

    def capture(folder: Path, out: Path, options: driver.BatchOptions) -> driver.BatchResult:
        seen.append(options)
        return driver.BatchResult(out, interrupted=True)  # ends the command before the summary

    monkeypatch.setattr(driver, "run_batch", capture)
    folder = write_corridors(tmp_path / "suite", LABELS)
    cli.main(["batch", str(folder), "--out", str(tmp_path / "out"), "--fault", "frames:0.3", "--fault", "stall@dock"])
    assert [f.kind for f in seen[0].faults] == ["frames", "stall"]
    with pytest.raises(SystemExit) as exit_info:
        cli.main(["batch", str(folder), "--fault", "slip@nowhere"])
    assert exit_info.value.code == 2
    assert "--fault" in capsys.readouterr().err
