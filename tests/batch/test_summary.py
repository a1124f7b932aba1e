"""The batch summary from results lines (pure: no Ray, no SAPIEN): correctness per family,
the confusion table, failures grouped by code and behaviour, times, episodes per hour."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from bt_envtool import cli
from bt_envtool.batch.failures import FailureClass, classify_reason
from bt_envtool.batch.summary import build_summary, summary_text, write_summary


def _record(name: str, family: str, intended: str | None, outcome: str, **extra: Any) -> dict[str, Any]:
    record = {
        "name": name,
        "file": f"{name}.yaml",
        "family": family,
        "intended_outcome": intended,
        "outcome": outcome,
        "correct": None if intended is None else outcome == intended,
        "reason": "",
        "failure": None,
        "sim_time_s": 10.0,
        "wall_time_s": 20.0,
        "rtf": 0.5,
        "batch_started_at": 1000.0,
        "finished_at": 1060.0,
    }
    record.update(extra)
    return record


@pytest.fixture
def records() -> list[dict[str, Any]]:
    return [
        _record("bridge_0", "bridge", "reached_goal", "reached_goal", sim_time_s=30.0, wall_time_s=40.0, rtf=0.75),
        _record("bridge_1", "bridge", "reached_goal", "reached_goal", sim_time_s=50.0, wall_time_s=50.0, rtf=1.0),
        _record(
            "bridge_2",
            "bridge",
            "reached_goal",
            "error",
            reason="PlanCarry failed with no_path_found: no way through with the board",
            failure={"behaviour": "PlanCarry", "code": "no_path_found"},
        ),
        _record("side_room_0", "side_room", "reached_goal", "error", reason="RelaxedPlan failed with goal_occupied: x"),
        _record("side_room_1", "side_room", "reached_goal", "error", reason="RelaxedPlan failed with goal_occupied: y"),
        _record("unsolvable_0", "unsolvable", "infeasible_no_object", "infeasible_no_object"),
        _record("unsolvable_1", "unsolvable", "infeasible_no_object", "reached_goal"),
        _record(
            "hand_written",
            "unknown",
            None,
            "timeout",
            reason="the episode ran past --episode-timeout 600 s of wall time and its worker was stopped",
            failure={"behaviour": None, "code": "episode_timeout"},
            sim_time_s=None,
            rtf=None,
            batch_started_at=2000.0,
            finished_at=2030.0,
        ),
    ]


def test_correct_share_overall_and_per_family_with_wilson_intervals(records: list[dict[str, Any]]) -> None:
    summary = build_summary(records)
    assert summary["episodes"] == 8
    overall = summary["correct"]
    assert (overall["successes"], overall["trials"]) == (3, 7)  # the unlabelled episode is not counted
    assert overall["wilson95_low"] < 3 / 7 < overall["wilson95_high"]
    bridge = summary["per_family"]["bridge"]["correct"]
    assert (bridge["successes"], bridge["trials"], bridge["rate"]) == (2, 3, pytest.approx(0.6667, abs=1e-4))
    assert summary["per_family"]["unknown"]["correct"]["trials"] == 0
    assert summary["per_family"]["unknown"]["episodes"] == 1
    assert summary["reached_goal_rate_solvable"]["rate"] == pytest.approx(2 / 5, abs=1e-4)
    assert summary["infeasible_correct_rate"]["rate"] == 0.5
    assert (summary["error_outcomes"], summary["timeout_outcomes"]) == (3, 1)


def test_confusion_table_counts_intended_against_actual(records: list[dict[str, Any]]) -> None:
    confusion = build_summary(records)["confusion"]
    assert confusion["intended"] == ["reached_goal", "infeasible_no_object", "unlabelled"]
    assert confusion["actual"] == ["reached_goal", "infeasible_no_object", "timeout", "error"]
    assert confusion["counts"]["reached_goal"] == {
        "reached_goal": 2,
        "infeasible_no_object": 0,
        "timeout": 0,
        "error": 3,
    }
    assert confusion["counts"]["infeasible_no_object"]["reached_goal"] == 1
    assert confusion["counts"]["unlabelled"]["timeout"] == 1


def test_failures_are_grouped_by_code_and_behaviour_with_their_scenarios(records: list[dict[str, Any]]) -> None:
    failures = build_summary(records)["failures"]
    assert failures[0] == {
        "code": "goal_occupied",
        "behaviour": "RelaxedPlan",
        "count": 2,
        "scenarios": ["side_room_0", "side_room_1"],
    }
    by_code = {f["code"]: f for f in failures}
    assert by_code["no_path_found"]["behaviour"] == "PlanCarry"
    assert by_code["unexpected_reached_goal"]["scenarios"] == ["unsolvable_1"]
    assert by_code["episode_timeout"]["scenarios"] == ["hand_written"]
    assert sum(f["count"] for f in failures) == 5  # the three correct episodes are not failures


def test_times_skip_missing_values_and_episodes_per_hour_sums_the_runs(records: list[dict[str, Any]]) -> None:
    summary = build_summary(records)
    assert summary["times"]["sim_time_s"]["n"] == 7
    assert summary["times"]["wall_time_s"]["median"] == 20.0
    assert summary["times"]["wall_time_s"]["p90"] == pytest.approx(43.0)
    assert summary["batch"] == {"wall_s": 90.0, "runs": 2, "episodes_per_hour": 320.0}  # 8 in 60 s + 30 s


@pytest.mark.parametrize(
    ("outcome", "reason", "expected"),
    [
        (
            "error",
            "RelaxedPlan failed with goal_occupied: the goal lies in an obstacle",
            ("goal_occupied", "RelaxedPlan"),
        ),
        (
            "infeasible_no_object",
            "no object can resolve the obstruction (exploration_exhausted: nothing left to see; 4 exploration poses)",
            ("exploration_exhausted", None),
        ),
        (
            "error",
            "ValueError in behaviour 'PlanCarry' (PlanCarry) while ticking at t = 3.20 s: boom",
            ("ValueError", "PlanCarry"),
        ),
        ("error", "RuntimeError while setting the tree up: no robot", ("RuntimeError", None)),
        ("fell", "the robot lost its support at t = 12.00 s", ("fell", None)),
        ("timeout", "the simulated time limit of 900 s was reached", ("sim_time_limit", None)),
        (
            "error",
            "the base drove into the static map at (1.00, 2.00) at t = 3.00 s (tip: Drive)",
            ("drove_into_static_map", None),
        ),
        ("error", "something nobody wrote a pattern for", ("error", None)),
    ],
)
def test_reason_sentences_name_their_code_and_behaviour(outcome: str, reason: str, expected: tuple) -> None:
    assert classify_reason(outcome, reason) == FailureClass(*expected)


def test_summary_files_and_table(
    tmp_path: Path, records: list[dict[str, Any]], capsys: pytest.CaptureFixture[str]
) -> None:
    (tmp_path / "results.jsonl").write_text("".join(json.dumps(r) + "\n" for r in records))
    assert cli.main(["summarize", str(tmp_path)]) == 0
    table = capsys.readouterr().out
    assert (
        "bridge" in table and "2/3" in table and "goal_occupied in RelaxedPlan: 2 (side_room_0, side_room_1)" in table
    )
    assert table.startswith(summary_text(build_summary(records)))
    on_disk = json.loads((tmp_path / "summary.json").read_text())
    assert on_disk["correct"]["trials"] == 7
    markdown = (tmp_path / "summary.md").read_text()
    assert "| bridge | 3 | 2/3 | 0.67 |" in markdown and "## Intended x actual outcome" in markdown
    png = (tmp_path / "summary.png").read_bytes()
    assert png.startswith(b"\x89PNG") and len(png) > 10_000


def test_summarize_a_folder_without_results_is_one_sentence(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["summarize", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no episodes" in err


def test_write_summary_reads_a_torn_last_line_as_missing(tmp_path: Path, records: list[dict[str, Any]]) -> None:
    text = "".join(json.dumps(r) + "\n" for r in records[:3]) + json.dumps(records[3])[:40]
    (tmp_path / "results.jsonl").write_text(text)
    summary, _ = write_summary(tmp_path)
    assert summary["episodes"] == 3
