"""The report explains the run: every candidate with its verdict, every tool-use attempt
with its steps and how it ended, and the printed summary lists the rejected candidates.

The recorder is fed the way the runner feeds it (the blackboard after each tick, and the
behaviours a tick reached); the tree's leaves are scripted, the judging behaviours real.
"""

from __future__ import annotations

import json
from typing import Any

from py_trees.behaviour import Behaviour
from py_trees.behaviours import Success
from py_trees.common import Status
from py_trees.composites import Sequence

from bt_envtool.app.decisions import AttemptLog, CandidateLog, rejected_lines
from bt_envtool.app.report import RunRecorder, build_report, summary_text
from bt_envtool.behaviours import keys
from bt_envtool.behaviours.tool_use import RecoverableFailure, SuitableCandidateKnown
from bt_envtool.errors import ErrorCode
from bt_envtool.geometry import Pose2D, rectangle_corners
from bt_envtool.skills.affordance.inverse_affordance import AffordanceQuery
from bt_envtool.skills.perception.observations import Candidate
from tests.behaviours.fakes import writer

S, F, R = Status.SUCCESS, Status.FAILURE, Status.RUNNING
QUERY = AffordanceQuery("spill", 1, 0.85, 0.68, 0.1, 1.5, 1.2, 10.0, True, Pose2D(8.4, 6.0, 0.0), 0.75, 300.0)


def _candidate(cid: int, length: float, width: float, at: tuple[float, float]) -> Candidate:
    return Candidate(
        cid, at, 0.0, length, width, 0.03, 0.48, 0.001, "support", 0.45,
        rectangle_corners(at, (length, width), 0.0), 3, "present", 0, 0.0, 1.0,
    )  # fmt: skip


class Board:
    """A blackboard as a dict, read the way the recorder reads it."""

    def __init__(self, **values: Any) -> None:
        self.values = dict(values)

    def get(self, key: str, default: Any = None) -> Any:
        return self.values.get(key, default)


def _loop() -> tuple[Behaviour, dict[str, Behaviour]]:
    """A tree with a ToolUseLoop holding a few leaves (and a real RecoverableFailure?)."""
    leaves: dict[str, Behaviour] = {
        n: Success(name=n)
        for n in ("InverseAffordance", "PlanGraspApproach", "FollowApproachPath", "GraspObject", "PutDownToRegrasp")
    }
    leaves["RecoverableFailure?"] = RecoverableFailure()
    leaves["SuitableCandidateKnown?"] = SuitableCandidateKnown()
    loop = Sequence("ToolUseLoop", memory=False, children=list(leaves.values()))
    root = Sequence("Escape", memory=False, children=[Success(name="ReadOdometry"), loop])
    return root, leaves


def test_an_attempt_lists_its_steps_and_ends_with_the_failure_that_ended_it() -> None:
    root, leaf = _loop()
    log = AttemptLog()
    log.watch(root)
    odometry = Success(name="ReadOdometry")  # outside the loop: never a step
    board = Board(**{keys.TOOL_USE_ATTEMPTS: 1, keys.QUERY: QUERY, keys.OBSTRUCTION_ID: 1, keys.TICK: 10})
    log.update(5.0, board.get, [(odometry, S), (leaf["InverseAffordance"], S), (leaf["PlanGraspApproach"], R)])
    board.values[keys.TARGET_CANDIDATE_ID] = 3
    board.values[keys.TICK] = 11
    known = leaf["SuitableCandidateKnown?"]
    log.update(5.05, board.get, [(known, S), (leaf["PlanGraspApproach"], S), (leaf["FollowApproachPath"], R)])
    board.values[keys.TICK] = 12
    log.update(5.1, board.get, [(leaf["FollowApproachPath"], R)])  # still driving: the same step
    board.values[keys.TICK] = 13
    board.values[keys.ERROR] = keys.TaskError(ErrorCode.GRASP_FAILED, "closed on nothing", "GraspObject", 13)
    log.update(9.0, board.get, [(leaf["GraspObject"], F), (leaf["RecoverableFailure?"], S)])
    (attempt,) = log.section({1: "spill"}, 20.0, "timeout")
    assert attempt["obstruction"] == {"id": 1, "kind": "spill"}
    assert attempt["needed"] == {"min_length_m": 0.85, "min_width_m": 0.68}
    assert attempt["objects"] == [3] and attempt["object"] == 3
    steps = [(s["behaviour"], s["status"], s["t"]) for s in attempt["steps"]]
    assert steps == [
        ("InverseAffordance", "SUCCESS", 5.0),
        ("PlanGraspApproach", "SUCCESS", 5.0),
        ("SuitableCandidateKnown?", "SUCCESS", 5.05),
        ("FollowApproachPath", "RUNNING", 5.05),
        ("GraspObject", "FAILURE", 9.0),
        ("RecoverableFailure?", "SUCCESS", 9.0),
    ]
    assert attempt["ended"] == {
        "t": 9.0, "result": "failed", "code": "grasp_failed", "message": "closed on nothing", "source": "GraspObject"
    }  # fmt: skip


def test_a_placement_ends_an_attempt_in_success_and_an_open_one_is_unfinished() -> None:
    root, leaf = _loop()
    log = AttemptLog()
    log.watch(root)
    board = Board(**{keys.TOOL_USE_ATTEMPTS: 1, keys.QUERY: QUERY, keys.OBSTRUCTION_ID: 1, keys.TICK: 1})
    log.update(1.0, board.get, [(leaf["InverseAffordance"], S)])
    board.values[keys.PLACEMENTS] = (keys.Placement(3, 1, ((0.0, 0.0), (1.0, 0.0), (1.0, 1.0)), 40),)
    log.update(60.0, board.get, [])
    board.values.update({keys.TOOL_USE_ATTEMPTS: 2, keys.OBSTRUCTION_ID: 2, keys.TICK: 50})
    board.values[keys.TARGET_CANDIDATE_ID] = 3  # the last attempt's, stale: nobody chose it for this one
    log.update(61.0, board.get, [(leaf["InverseAffordance"], S)])
    first, second = log.section({1: "spill", 2: "hole"}, 90.0, "timeout")
    assert first["ended"] == {"t": 60.0, "result": "success"}
    assert first["regrasps"] == 0
    assert second["obstruction"] == {"id": 2, "kind": "hole"} and second["objects"] == []
    assert second["ended"] == {"t": 90.0, "result": "unfinished", "run_outcome": "timeout"}


def test_an_attempt_counts_its_regrasps() -> None:
    root, leaf = _loop()
    log = AttemptLog()
    log.watch(root)
    board = Board(**{keys.TOOL_USE_ATTEMPTS: 1, keys.QUERY: QUERY, keys.OBSTRUCTION_ID: 1, keys.TICK: 1})
    log.update(1.0, board.get, [(leaf["InverseAffordance"], S), (leaf["PutDownToRegrasp"], R)])
    log.update(1.05, board.get, [(leaf["PutDownToRegrasp"], R)])
    log.update(1.1, board.get, [(leaf["PutDownToRegrasp"], S)])
    (attempt,) = log.section({1: "hole"}, 2.0, "timeout")
    assert attempt["regrasps"] == 1


def test_every_candidate_has_a_verdict_and_the_rejected_ones_are_listed() -> None:
    log = CandidateLog()
    robot = Pose2D(1.5, 2.0, 0.3)
    log.update(4.0, [_candidate(1, 1.0, 0.8, (3.5, 5.5)), _candidate(2, 0.6, 0.45, (2.0, 5.0))], robot)
    log.update(9.0, [_candidate(1, 1.0, 0.8, (8.4, 6.0)), _candidate(5, 1.1, 0.8, (5.5, 3.0))], None)
    verdicts = {
        2: keys.Verdict("too_short", "needs 0.85 m along the crossing, measures 0.60 m; also too_narrow: ...", 1, 30),
        1: keys.Verdict("chosen", "the best fit (cost 0.12)", 1, 30),
    }
    placements = (keys.Placement(1, 1, ((0.0, 0.0), (1.0, 0.0), (1.0, 1.0)), 40),)
    section = log.section(verdicts, placements, {1: "spill"})
    assert [c["id"] for c in section] == [1, 2, 5]
    used, short, unjudged = section
    assert used["verdict"] == "used" and used["verdict_detail"] == "placed across spill 1"
    assert used["pose"] == [8.4, 6.0, 0.0]  # where it is now; first seen where it lay
    assert used["first_seen"] == {"t": 4.0, "xy": [3.5, 5.5], "robot": [1.5, 2.0, 0.3]}
    assert used["size"] == [1.0, 0.8, 0.03] and used["placed_at"] == [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]]
    assert short["verdict"] == "too_short" and short["judged_for"] == 1
    assert unjudged["verdict"] == "not_judged"
    (line,) = rejected_lines(section)
    what = "candidate 2 (0.60 x 0.45 m at (2.00, 5.00))"
    assert line.endswith(f"{what}: too_short: needs 0.85 m along the crossing, measures 0.60 m (also too_narrow)")
    json.dumps(section, allow_nan=False)  # plain JSON


def test_the_report_and_its_summary_explain_the_candidates() -> None:
    recorder = RunRecorder()
    recorder.attach()
    client = writer(keys.BASE_POSE, keys.CANDIDATES, keys.CANDIDATES_VERSION, keys.CANDIDATE_VERDICTS)
    client.set(keys.BASE_POSE, Pose2D(1.5, 2.0, 0.0))
    client.set(keys.CANDIDATES, [_candidate(2, 0.6, 0.45, (2.0, 5.0))])
    client.set(keys.CANDIDATES_VERSION, 1)
    client.set(keys.CANDIDATE_VERDICTS, {2: keys.Verdict("too_short", "needs 0.85 m, measures 0.60 m", 1, 3)})
    recorder.after_tick(1.0)
    report = build_report(
        outcome="infeasible_no_object", reason="nothing fits", scenario="s", scenario_file="s.yaml", seed=0,
        sim_time_s=10.0, wall_time_s=5.0, setup_s=1.0, ticks=200, frames=50, deterministic=True,
        recorder=recorder, timings={}, ground_truth={}, pictures={},
    )  # fmt: skip
    assert report["candidates"][0]["verdict"] == "too_short"
    assert report["attempts"] == [] and report["objects_used"] == []
    text = summary_text(report, None)
    assert "rejected candidates:" in text
    assert "candidate 2 (0.60 x 0.45 m at (2.00, 5.00)): too_short: needs 0.85 m, measures 0.60 m" in text
