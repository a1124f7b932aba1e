"""Using the board in SAPIEN, through the whole tree: grasp, lift, carry, drop across the
hole, drive over it; and the ways it goes wrong (a weak grip slips, a drop off the mark,
an object out of reach), each a typed failure the tree reports.

The object is never moved by the code: every step is physics, by friction. Ground truth
is read here only to score (how high the board rose, where it lies).
"""

from __future__ import annotations

import dataclasses
import io
import math
from pathlib import Path
from typing import Any

import py_trees
import pytest

from bt_envtool.app.run import RunOptions, RunResult, run_episode
from bt_envtool.behaviours import keys
from bt_envtool.scenario import Scenario
from bt_envtool.scenario_loader import load_scenario, resolve_scenario

pytestmark = [pytest.mark.e2e, pytest.mark.sim, pytest.mark.slow]


def _error() -> keys.TaskError | None:
    bb = py_trees.blackboard.Blackboard
    return bb.get(keys.ERROR) if bb.exists(keys.ERROR) else None


def _stop_on_error(code: str, limit_s: float = 400.0) -> Any:
    def watch(episode: Any) -> str | None:
        error = _error()
        if error is not None and error.code == code:
            return f"{code}: {error.message}"
        return "time limit of the test" if episode.robot.time > limit_s else None

    return watch


class BoardWatch:
    """Records the highest the board rose, and where it lay when the robot judged it placed
    (its footprint handed over as traversable), before driving over it (ground truth,
    scoring only)."""

    def __init__(self, name: str = "board_a") -> None:
        self.name = name
        self.start_z: float | None = None
        self.max_z = -1.0
        self.placed_xy: tuple[float, float] | None = None

    def __call__(self, episode: Any) -> None:
        pose = episode.world.object_pose(self.name)
        z = float(pose[2, 3])
        self.start_z = z if self.start_z is None else self.start_z
        self.max_z = max(self.max_z, z)
        bb = py_trees.blackboard.Blackboard
        placed = bb.get(keys.TRAVERSABLE_POLYGON) if bb.exists(keys.TRAVERSABLE_POLYGON) else None
        if self.placed_xy is None and placed is not None:
            self.placed_xy = (float(pose[0, 3]), float(pose[1, 3]))


def _run(scenario: Scenario | str, out: Path | None = None, **options: Any) -> RunResult:
    if isinstance(scenario, str):
        scenario = load_scenario(resolve_scenario(scenario))
    opts = RunOptions(out_dir=out, view="none", progress=False, **options)
    return run_episode(scenario, opts, stdout=io.StringIO(), stderr=io.StringIO())


@pytest.fixture(scope="module")
def damaged(tmp_path_factory: pytest.TempPathFactory) -> tuple[RunResult, BoardWatch]:
    watch = BoardWatch()

    def observe(episode: Any) -> None:
        watch(episode)
        return None

    return _run("damaged_building", tmp_path_factory.mktemp("runs") / "damaged", stop_when=observe), watch


def test_damaged_building_uses_the_board_to_cross_the_hole(damaged: tuple[RunResult, BoardWatch]) -> None:
    report = damaged[0].report
    assert report["outcome"] == "reached_goal", report["reason"]
    assert report["ground_truth"]["within_goal_tolerance"]
    assert report["object_used"] is not None  # the candidate perception found, not a scenario name
    truth = report["ground_truth"]["object"]
    assert truth["name"] == "board_a" and truth["across_obstruction"]  # it bridges the hole
    assert report["counts"]["drops"] >= 1 and report["counts"]["grasp_attempts"] >= 1


def test_the_grasp_lifts_the_board_at_least_ten_centimetres(damaged: tuple[RunResult, BoardWatch]) -> None:
    _, board = damaged
    assert board.start_z is not None
    assert board.max_z - board.start_z >= 0.10


def test_the_robot_drove_over_the_board_without_falling(damaged: tuple[RunResult, BoardWatch]) -> None:
    report = damaged[0].report
    # The runner ends a run with outcome "fell" the moment the fall check fails.
    assert report["outcome"] == "reached_goal" and report["ground_truth"]["supported"]
    final = report["ground_truth"]["final_pose"]
    assert final[0] > 9.5  # beyond the hole (x 9.0 .. 9.5): it crossed, over the board


def test_the_board_bears_the_robot_and_stays_put(damaged: tuple[RunResult, BoardWatch]) -> None:
    """The base rides on its wheels: over the board it rises by the board's 3 cm, never
    sinks below the floor, and is back at the floor's height at the goal; the board moves
    less than 3 cm under the wheels."""
    result, board = damaged
    assert board.placed_xy is not None, "the drop was never judged placed"
    final = result.report["ground_truth"]["object"]["final_pose"]
    assert math.hypot(final[0] - board.placed_xy[0], final[1] - board.placed_xy[1]) < 0.03
    motion = result.report["ground_truth"]["base_motion"]
    assert motion["min_z_m"] > -0.01 and 0.025 < motion["max_z_m"] < 0.04
    assert motion["max_tilt_deg"] < 10.0
    assert abs(motion["samples"][-1][1]) < 0.01


def test_grasp_planning_is_recorded_against_the_paper(damaged: tuple[RunResult, BoardWatch]) -> None:
    timing = damaged[0].report["timings"]["grasp_planning"]
    assert timing["count"] >= 1 and timing["paper_s"] == pytest.approx(1.3)


def test_the_same_seed_twice_runs_the_same_up_to_the_board_in_the_hands(
    damaged: tuple[RunResult, BoardWatch], tmp_path: Path
) -> None:
    """The rerun stops once the board is held: sensing, the relaxed plans, the stance,
    the arms' seeded IK and RRT-Connect and the grasp all lie before it (the whole
    episode again cost two minutes of the test suite). Every base pose of the rerun is
    the first run's, to the float, and it holds the object the first run used."""
    held: dict[str, int] = {}

    def stop_when_held(episode: Any) -> str | None:
        bb = py_trees.blackboard.Blackboard
        if bb.exists(keys.HELD) and bb.get(keys.HELD) is not None:
            held["id"] = int(bb.get(keys.TARGET_CANDIDATE_ID))
            return "the board is held"
        return None

    again = _run("damaged_building", tmp_path / "again", stop_when=stop_when_held)
    first = damaged[0]
    assert again.outcome == "stopped" and again.reason == "the board is held", again.reason
    prefix = again.recorder.trajectory
    assert len(prefix) > 100
    assert prefix == first.recorder.trajectory[: len(prefix)]
    assert held["id"] == first.report["object_used"]["candidate_id"]


def test_a_weak_grip_lets_the_board_slip() -> None:
    result = _run("damaged_building", tree_params={"grip_effort": 2.0}, stop_when=_stop_on_error("object_slipped"))
    assert result.outcome == "stopped", result.reason
    assert result.reason.startswith("object_slipped")
    assert result.report["counts"]["slips"] >= 1


def test_a_drop_off_the_mark_is_seen_as_misplaced() -> None:
    result = _run("damaged_building", tree_params={"drop_offset": 0.25}, stop_when=_stop_on_error("drop_misplaced"))
    assert result.outcome == "stopped", result.reason
    assert "drop_misplaced" in result.reason
    assert "seen at" in result.reason  # the observed pose is reported


def _board_on_a_low_support() -> Scenario:
    base = load_scenario(resolve_scenario("damaged_building"))
    objects = []
    for obj in base.unknown.objects:
        if obj.name == "pedestal":
            obj = dataclasses.replace(obj, size=(0.4, 0.4, 0.10))
        elif obj.name == "board_a":
            obj = dataclasses.replace(obj, pose=(obj.pose[0], obj.pose[1], 0.10, obj.pose[3]))
        objects.append(obj)
    return dataclasses.replace(base, unknown=dataclasses.replace(base.unknown, objects=tuple(objects)))


def test_an_object_on_a_support_too_low_is_refused_with_a_typed_error() -> None:
    # Refused when judged, before any arm moves: the board's verdict names why.
    result = _run(_board_on_a_low_support())
    report = result.report
    assert report["outcome"] == "infeasible_no_object", report["reason"]
    assert report["counts"]["grasp_attempts"] == 0
    (board,) = [c for c in report["candidates"] if c["size"][0] > 0.9 and c["size"][1] > 0.7]
    assert board["verdict"] == "too_low", board
    assert "rests too low to pinch" in board["verdict_detail"]


def test_oil_spill_is_covered_with_the_board(tmp_path: Path) -> None:
    result = _run("oil_spill", tmp_path / "oil")
    report = result.report
    assert report["outcome"] == "reached_goal", report["reason"]
    assert [o["kind"] for o in report["obstructions"]] == ["spill"]
    truth = report["ground_truth"]["object"]
    assert truth["name"] == "board_a" and truth["across_obstruction"]  # the board covers the spill
