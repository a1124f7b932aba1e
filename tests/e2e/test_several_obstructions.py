"""Several obstructions, each resolved in turn with its own object (issue 12, item 4), in
SAPIEN through the whole tree: ``spill_then_hole`` has a spill across the corridor and a
hole further on, and two boards in the room. What a user checks in report.json: the goal
reached, and by ground truth one board lying across the spill and the other across the
hole; and the report explains it (the candidates used, each attempt and how it ended).
"""

from __future__ import annotations

import io
import json
from pathlib import Path

import pytest

from bt_envtool.app.run import RunOptions, RunResult, run_episode
from bt_envtool.scenario_loader import load_scenario, resolve_scenario

pytestmark = [pytest.mark.e2e, pytest.mark.sim, pytest.mark.slow]


@pytest.fixture(scope="module")
def spill_then_hole(tmp_path_factory: pytest.TempPathFactory) -> RunResult:
    out = tmp_path_factory.mktemp("runs") / "spill_then_hole"
    scenario = load_scenario(resolve_scenario("spill_then_hole"))
    options = RunOptions(out_dir=out, view="none", progress=False)
    return run_episode(scenario, options, stdout=io.StringIO(), stderr=io.StringIO())


def test_the_robot_reaches_the_goal_over_both_obstructions(spill_then_hole: RunResult) -> None:
    report = spill_then_hole.report
    assert report["outcome"] == "reached_goal", report["reason"]
    truth = report["ground_truth"]
    assert truth["within_goal_tolerance"] and truth["supported"]
    assert sorted(o["kind"] for o in report["obstructions"]) == ["hole", "spill"]


def test_each_obstruction_is_resolved_by_its_own_board_by_ground_truth(spill_then_hole: RunResult) -> None:
    placed = spill_then_hole.report["ground_truth"]["objects_placed"]
    assert sorted(p["lies_across"] for p in placed) == ["hole 0", "spill 0"]
    assert sorted(p["name"] for p in placed) == ["board_a", "board_b"]  # two different boards
    assert all(p["across_obstruction"] for p in placed)


def test_a_placed_board_is_never_taken_again(spill_then_hole: RunResult) -> None:
    report = spill_then_hole.report
    used = [c["id"] for c in report["candidates"] if c["verdict"] == "used"]
    assert len(used) == 2
    targeted = [cid for a in report["attempts"] for cid in a["objects"]]
    first_board = report["objects_used"][0]["candidate_id"]
    first_success = next(i for i, a in enumerate(report["attempts"]) if a["ended"]["result"] == "success")
    later = [cid for a in report["attempts"][first_success + 1 :] for cid in a["objects"]]
    assert first_board in targeted and first_board not in later


def test_the_report_explains_the_attempts(spill_then_hole: RunResult) -> None:
    report = spill_then_hole.report
    successes = [a for a in report["attempts"] if a["ended"]["result"] == "success"]
    assert [a["obstruction"]["kind"] for a in successes] == ["spill", "hole"]  # in turn, along the way
    for attempt in successes:
        names = [s["behaviour"] for s in attempt["steps"]]
        for step in ("InverseAffordance", "GraspObject", "CarryToCrossing", "DropObject", "MarkTraversableAndReplan"):
            assert step in names, names
        times = [s["t"] for s in attempt["steps"]]
        assert times == sorted(times)
    assert spill_then_hole.report_path is not None
    on_disk = json.loads(Path(spill_then_hole.report_path).read_text())
    assert on_disk["candidates"] == report["candidates"] and on_disk["attempts"] == report["attempts"]
