"""Tool-use behaviours: which obstruction, what object, which candidate, marking a placed
object drivable, and turning a failure into the run's outcome."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from py_trees.common import Status

from bt_envtool.behaviours import keys
from bt_envtool.behaviours.tool_use import (
    DeclareInfeasible,
    InverseAffordance,
    MarkTraversableAndReplan,
    ObstructionToResolve,
    RecoverableFailure,
    SuitableCandidateKnown,
)
from bt_envtool.errors import ErrorCode
from bt_envtool.geometry import Pose2D, rectangle_corners
from bt_envtool.services import Services
from bt_envtool.skills.map.static_map import rasterise_convex
from bt_envtool.skills.navigation.relaxed_planner import PlannerConfig, RelaxedPath, plan_relaxed
from bt_envtool.skills.perception.observations import Candidate, ObstructionObservation, RestsOn
from bt_envtool.skills.perception.obstruction_tracking import ObstructionTracker
from tests.behaviours.fakes import FakeRobot, scan_everything, services_for, setup, writer

START = Pose2D(1.0, 2.0, 0.0)
HOLE = np.array([(2.8, 0.05), (3.3, 0.05), (3.3, 3.95), (2.8, 3.95)])  # across the whole room


def _blocked_plan(services: Services) -> RelaxedPath:
    """A reported hole across the room, in the costmap and on the blackboard, and the
    relaxed plan that crosses it."""
    tracker = ObstructionTracker()
    observation = ObstructionObservation("hole", HOLE, 1.95, 1.0, 500, 0.0, 0.0)
    tracker.update([observation], (3.0, 2.0), 0.0)  # close enough to report at once
    mask = np.zeros(services.costmap.grid.shape, dtype=bool)
    rasterise_convex(mask, services.costmap.grid, HOLE)
    services.costmap.obstructions[mask] = 1
    writer(keys.OBSTRUCTIONS).set(keys.OBSTRUCTIONS, tracker.reported())
    scan_everything(services)
    plan = plan_relaxed(services.costmap, START, (5.0, 2.0), PlannerConfig(unscanned_is_lethal=False))
    writer(keys.PLAN).set(keys.PLAN, plan)
    return plan


def _candidate(
    cid: int, length: float, width: float, at: tuple[float, float] = (2.0, 3.0), rests_on: RestsOn = "support"
) -> Candidate:
    return Candidate(
        cid,
        at,
        0.0,
        length,
        width,
        0.03,
        0.48,
        0.001,
        rests_on,
        0.45,
        rectangle_corners(at, (length, width), 0.0),
        3,
        "present",
        0,
        0.0,
        1.0,
    )


def _error() -> keys.TaskError:
    return writer(keys.ERROR).get(keys.ERROR)


def test_obstruction_to_resolve_only_for_an_unsound_plan_and_within_the_attempts() -> None:
    robot, services = FakeRobot(START), services_for()
    check = ObstructionToResolve(max_attempts=2, max_total_attempts=5)
    setup(check, robot, services)
    check.tick_once()
    assert check.status == Status.FAILURE  # no plan
    _blocked_plan(services)
    check.tick_once()
    assert check.status == Status.SUCCESS
    client = writer(keys.TOOL_USE_ATTEMPTS, keys.ATTEMPTS_PER_OBSTRUCTION)
    client.set(keys.TOOL_USE_ATTEMPTS, 4)
    client.set(keys.ATTEMPTS_PER_OBSTRUCTION, {7: 4})  # spent on another obstruction, resolved since
    check.tick_once()
    assert check.status == Status.SUCCESS  # obstruction 1 has its own budget
    client.set(keys.ATTEMPTS_PER_OBSTRUCTION, {7: 2, 1: 2})
    check.tick_once()
    assert check.status == Status.FAILURE
    assert _error().code == ErrorCode.TOOL_USE_ATTEMPTS_EXHAUSTED
    assert "2 attempts to resolve obstruction 1" in _error().message
    client.set(keys.ATTEMPTS_PER_OBSTRUCTION, {7: 4, 1: 1})
    client.set(keys.TOOL_USE_ATTEMPTS, 5)
    check.tick_once()
    assert check.status == Status.FAILURE and "5 tool-use attempts in all" in _error().message


def test_inverse_affordance_asks_for_a_bridge_longer_than_the_hole_and_wider_than_the_wheels() -> None:
    robot, services = FakeRobot(START), services_for()
    plan = _blocked_plan(services)
    affordance = InverseAffordance()
    setup(affordance, robot, services)
    affordance.tick_once()
    assert affordance.status == Status.SUCCESS
    reader = writer(keys.QUERY, keys.CROSSING_POSE, keys.OBSTRUCTION_ID, keys.TOOL_USE_ATTEMPTS)
    query = reader.get(keys.QUERY)
    assert query.kind == "hole" and query.require_flat_top
    assert query.min_length == pytest.approx(0.5 + 2 * 0.15, abs=0.06)  # crossing + bearing margins
    assert query.min_width > 0.58  # the wheel track
    assert reader.get(keys.OBSTRUCTION_ID) == plan.obstruction_ids[0] == 1
    assert reader.get(keys.CROSSING_POSE).x == pytest.approx(3.05, abs=0.06)
    assert reader.get(keys.TOOL_USE_ATTEMPTS) == 1
    assert writer(keys.ATTEMPTS_PER_OBSTRUCTION).get(keys.ATTEMPTS_PER_OBSTRUCTION) == {1: 1}


def _judging() -> tuple[FakeRobot, Services, SuitableCandidateKnown]:
    """A robot before a blocked plan, the query made (InverseAffordance ticked), and a
    SuitableCandidateKnown? set up to judge the candidates a test then writes."""
    robot, services = FakeRobot(START), services_for()
    _blocked_plan(services)
    affordance, known = InverseAffordance(), SuitableCandidateKnown()
    setup(affordance, robot, services)
    setup(known, robot, services)
    affordance.tick_once()
    return robot, services, known


def test_suitable_candidate_known_picks_the_fitting_object() -> None:
    *_, known = _judging()
    client = writer(keys.CANDIDATES, keys.BASE_POSE, keys.EXCLUDED_CANDIDATES)
    client.set(keys.BASE_POSE, START)
    client.set(keys.CANDIDATES, [_candidate(1, 0.5, 0.45), _candidate(2, 0.35, 0.35)])
    known.tick_once()
    assert known.status == Status.FAILURE
    assert "too_short" in known.feedback_message
    client.set(keys.CANDIDATES, [_candidate(1, 0.5, 0.45), _candidate(3, 1.0, 0.8, at=(1.5, 3.0))])
    known.tick_once()
    assert known.status == Status.SUCCESS
    assert writer(keys.TARGET_CANDIDATE_ID).get(keys.TARGET_CANDIDATE_ID) == 3
    client.set(keys.EXCLUDED_CANDIDATES, frozenset({3}))  # manipulation gave up on it
    known.tick_once()
    assert known.status == Status.FAILURE


def _verdicts() -> dict[int, keys.Verdict]:
    return dict(writer(keys.CANDIDATE_VERDICTS).get(keys.CANDIDATE_VERDICTS))


def test_every_judged_candidate_gets_a_verdict_with_the_numbers() -> None:
    *_, known = _judging()
    need = writer(keys.QUERY).get(keys.QUERY).min_length
    client = writer(keys.CANDIDATES, keys.BASE_POSE)
    client.set(keys.BASE_POSE, START)
    near, far = _candidate(3, 1.0, 0.8, at=(1.5, 3.0)), _candidate(4, 1.1, 0.8, at=(1.5, 1.0))
    client.set(keys.CANDIDATES, [_candidate(1, 0.5, 0.45), near, far])
    known.tick_once()
    verdicts = _verdicts()
    assert verdicts[1].code == "too_short"
    assert verdicts[1].detail.startswith(f"needs {need:.2f} m along the crossing, measures 0.50 m")
    assert "too_narrow" in verdicts[1].detail  # every reason, the first one first
    assert verdicts[1].obstruction_id == 1
    assert verdicts[3].code == "chosen"
    assert verdicts[4].code == "not_chosen" and "candidate 3 ranks first" in verdicts[4].detail


def test_an_object_already_placed_is_never_chosen_again() -> None:
    *_, known = _judging()
    placed_here = rectangle_corners((3.05, 2.0), (0.9, 0.7), 0.0)
    client = writer(keys.CANDIDATES, keys.BASE_POSE, keys.PLACEMENTS)
    client.set(keys.BASE_POSE, START)
    client.set(keys.PLACEMENTS, (keys.Placement(3, 1, tuple(map(tuple, placed_here)), 5),))
    # The placed board itself (id 3), and the same board re-perceived there under a new id.
    lying_there = _candidate(9, 1.0, 0.8, at=(3.1, 2.05), rests_on="floor")
    client.set(keys.CANDIDATES, [_candidate(3, 1.0, 0.8, at=(3.05, 2.0), rests_on="floor"), lying_there])
    known.tick_once()
    assert known.status == Status.FAILURE
    assert writer(keys.TARGET_CANDIDATE_ID).get(keys.TARGET_CANDIDATE_ID) is None
    client.set(keys.CANDIDATES, [lying_there, _candidate(5, 1.0, 0.8, at=(1.5, 3.0))])
    known.tick_once()
    assert known.status == Status.SUCCESS
    assert writer(keys.TARGET_CANDIDATE_ID).get(keys.TARGET_CANDIDATE_ID) == 5


def test_mark_traversable_makes_the_covered_obstruction_cells_drivable() -> None:
    robot, services = FakeRobot(START), services_for()
    _blocked_plan(services)
    services.costmap.obstacles[services.costmap.grid.world_to_cell(3.3, 2.2)] = True  # the falling board, seen
    mark = MarkTraversableAndReplan()
    setup(mark, robot, services)
    mark.tick_once()
    assert mark.status == Status.FAILURE and _error().code == ErrorCode.NO_PLACEMENT
    client = writer(keys.TRAVERSABLE_POLYGON, keys.TARGET_CANDIDATE_ID)
    client.set(keys.TRAVERSABLE_POLYGON, rectangle_corners((3.05, 2.0), (1.0, 0.8), 0.0))
    client.set(keys.TARGET_CANDIDATE_ID, 3)
    mark.tick_once()
    assert mark.status == Status.SUCCESS
    costmap = services.costmap
    assert costmap.traversable[costmap.grid.world_to_cell(3.05, 2.0)]
    assert costmap.active_obstructions()[costmap.grid.world_to_cell(3.05, 2.0)] == 0
    assert costmap.active_obstructions()[costmap.grid.world_to_cell(3.05, 3.5)] == 1
    assert not costmap.obstacles.any()
    reader = writer(keys.TRAVERSABLE_VERSION, keys.OBJECT_USED, keys.PLACEMENTS)
    assert reader.get(keys.TRAVERSABLE_VERSION) == 1 and reader.get(keys.OBJECT_USED) == 3
    (placement,) = reader.get(keys.PLACEMENTS)
    assert placement.candidate_id == 3 and len(placement.polygon) == 4


def test_a_second_placement_keeps_the_first_one_drivable() -> None:
    robot, services = FakeRobot(START), services_for()
    _blocked_plan(services)
    mark = MarkTraversableAndReplan()
    setup(mark, robot, services)
    client = writer(keys.TRAVERSABLE_POLYGON, keys.TARGET_CANDIDATE_ID, keys.OBSTRUCTION_ID)
    for cid, y in ((3, 1.0), (4, 3.0)):
        client.set(keys.TRAVERSABLE_POLYGON, rectangle_corners((3.05, y), (1.0, 0.8), 0.0))
        client.set(keys.TARGET_CANDIDATE_ID, cid)
        client.set(keys.OBSTRUCTION_ID, 1)
        mark.tick_once()
        assert mark.status == Status.SUCCESS
    costmap = services.costmap
    for y in (1.0, 3.0):
        assert costmap.active_obstructions()[costmap.grid.world_to_cell(3.05, y)] == 0
    placements = writer(keys.PLACEMENTS).get(keys.PLACEMENTS)
    assert [p.candidate_id for p in placements] == [3, 4]


@pytest.mark.parametrize(
    ("code", "outcome"),
    [
        (ErrorCode.EXPLORATION_EXHAUSTED, "infeasible_no_object"),
        (ErrorCode.TOOL_USE_ATTEMPTS_EXHAUSTED, "infeasible_no_object"),
        (ErrorCode.UNKNOWN_OBSTRUCTION, "error"),
        (ErrorCode.NO_PATH_FOUND, "error"),
    ],
)
def test_declare_infeasible_turns_this_ticks_failure_into_the_outcome(code: ErrorCode, outcome: str) -> None:
    robot, services = FakeRobot(START), services_for()
    declare = DeclareInfeasible()
    setup(declare, robot, services)
    client = writer(keys.ERROR, keys.TICK)
    client.set(keys.TICK, 7)
    client.set(keys.ERROR, keys.TaskError(code, "because", "Somebody", 7))
    declare.tick_once()
    reader = writer(keys.OUTCOME, keys.REASON)
    assert declare.status == Status.FAILURE
    assert reader.get(keys.OUTCOME) == outcome
    assert code in reader.get(keys.REASON)


def test_declare_infeasible_ignores_an_old_failure() -> None:
    robot, services = FakeRobot(START), services_for()
    declare = DeclareInfeasible()
    setup(declare, robot, services)
    client = writer(keys.ERROR, keys.TICK)
    client.set(keys.TICK, 9)
    client.set(keys.ERROR, keys.TaskError(ErrorCode.EXPLORATION_EXHAUSTED, "long ago", "Somebody", 3))
    declare.tick_once()
    assert writer(keys.OUTCOME).get(keys.OUTCOME) == "error"


def test_declare_infeasible_uses_a_failure_from_earlier_in_the_attempt() -> None:
    robot, services = FakeRobot(START), services_for()
    declare = DeclareInfeasible()
    setup(declare, robot, services)
    client = writer(keys.ERROR, keys.TICK, keys.ATTEMPT_TICK)
    client.set(keys.ATTEMPT_TICK, 4)
    client.set(keys.TICK, 9)
    client.set(keys.ERROR, keys.TaskError(ErrorCode.GRASP_FAILED, "it slid out", "GraspObject", 6))
    declare.tick_once()
    reader = writer(keys.OUTCOME, keys.REASON)
    assert reader.get(keys.OUTCOME) == "error"
    assert "GraspObject failed with grasp_failed" in reader.get(keys.REASON)


@pytest.mark.parametrize(
    ("code", "retried"),
    [(ErrorCode.NO_CARRY_ROUTE, True), (ErrorCode.OBSTRUCTION_GREW, True), (ErrorCode.NO_PATH_FOUND, False)],
)
def test_a_carry_without_a_route_is_retried_and_a_task_without_a_path_is_not(code: ErrorCode, retried: bool) -> None:
    # A crate on the only place to turn with the load (the crate@path fault) made PlanCarry
    # fail no_path_found, which is final for the task's plan: the run ended in `error`.
    robot, services = FakeRobot(START), services_for()
    check = RecoverableFailure()
    setup(check, robot, services)
    client = writer(keys.ERROR, keys.TICK)
    client.set(keys.TICK, 7)
    client.set(keys.ERROR, keys.TaskError(code, "because", "PlanCarry", 7))
    check.tick_once()
    assert check.status == (Status.SUCCESS if retried else Status.FAILURE)


def test_a_board_lying_on_the_floor_is_never_chosen_and_says_why() -> None:
    # The PR2 cannot pinch a thin board off the floor: choosing one would fail at once and
    # use up one of the obstruction's tool-use attempts (a generated building lost two so).
    robot, services, known = _judging()
    client = writer(keys.CANDIDATES, keys.BASE_POSE)
    client.set(keys.BASE_POSE, START)
    flat = dataclasses.replace(
        _candidate(5, 1.2, 0.85, at=(1.5, 3.0)), top_height=0.03, rests_on="floor", support_height=0.0
    )
    client.set(keys.CANDIDATES, [flat])
    known.tick_once()
    assert known.status == Status.FAILURE
    assert _verdicts()[5].code == "on_the_floor" and "off the floor" in _verdicts()[5].detail
    # With a code: inside a grasp retry (the target re-measured on the floor) this failure
    # must be a retryable attempt, not one nobody explained (the run ended `error` so).
    assert _error().code == ErrorCode.NO_SUITABLE_CANDIDATE and "none fits (#5 on_the_floor)" in _error().message
    check = RecoverableFailure()
    setup(check, robot, services)
    check.tick_once()
    assert check.status == Status.SUCCESS
    client.set(keys.CANDIDATES, [flat, _candidate(6, 1.0, 0.8, at=(1.5, 1.0))])  # farther, on a pedestal
    known.tick_once()
    assert known.status == Status.SUCCESS
    assert writer(keys.TARGET_CANDIDATE_ID).get(keys.TARGET_CANDIDATE_ID) == 6
