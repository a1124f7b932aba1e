"""The shipped buildings laid out differently from the damaged building (issue 12, item
6), each run through the whole tree in SAPIEN and checked as a user checks report.json:
the goal reached within its tolerance by ground truth, the board lying across the hole,
and the robot supported (it never fell).

- ``goal_near_wall``: the goal 0.55 m from the corridor's wall (the old disc could not
  stand there; the loaded robot's elbows do not fit at the straight drop pose either);
- ``board_near_wall``: a wall close beyond one end of the board (one end cannot be docked at);
- ``corridor_north``: the exit runs north and the board lies at 45 degrees.

And the regrasp (issue 12, item 3) in ``tests/e2e/data/regrasp_corridor.yaml``: a
corridor too narrow to turn in with the load, the board graspable only facing away from
the crossing, a table where it is put down and grasped again from its other end.
"""

from __future__ import annotations

import io
from pathlib import Path

import pytest

from bt_envtool.app.run import RunOptions, RunResult, run_episode
from bt_envtool.scenario_loader import load_scenario, resolve_scenario

pytestmark = [pytest.mark.e2e, pytest.mark.sim, pytest.mark.slow]


def _run(name: str, out: object) -> RunResult:
    options = RunOptions(out_dir=out, view="none", progress=False)  # type: ignore[arg-type]
    return run_episode(load_scenario(resolve_scenario(name)), options, stdout=io.StringIO(), stderr=io.StringIO())


@pytest.mark.parametrize("name", ["goal_near_wall", "board_near_wall", "corridor_north"])
def test_the_robot_bridges_the_hole_and_reaches_the_goal(name: str, tmp_path: object) -> None:
    report = _run(name, tmp_path).report
    assert report["outcome"] == "reached_goal", report["reason"]
    truth = report["ground_truth"]
    assert truth["within_goal_tolerance"] and truth["supported"], truth["distance_to_goal_m"]
    assert truth["object"]["across_obstruction"] and truth["object"]["lies_across"] == "hole 0"
    assert truth["obstructions_crossed"] == ["hole 0"]


def test_where_it_cannot_turn_with_the_load_the_robot_regrasps_and_reaches_the_goal(tmp_path: object) -> None:
    report = _run(str(Path(__file__).parent / "data" / "regrasp_corridor.yaml"), tmp_path).report
    assert report["outcome"] == "reached_goal", report["reason"]
    assert report["counts"]["regrasps"] >= 1
    last = report["attempts"][-1]
    assert last["regrasps"] == 1 and last["ended"]["result"] == "success"
    truth = report["ground_truth"]
    assert truth["within_goal_tolerance"] and truth["supported"], truth["distance_to_goal_m"]
    assert truth["object"]["across_obstruction"] and truth["object"]["lies_across"] == "hole 0"
