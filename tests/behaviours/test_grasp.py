"""Booking failed grasps: a candidate is given up after its failures, at once when the
failure says it cannot be used, and the reason is published as its verdict."""

from __future__ import annotations

from py_trees.common import Status

from bt_envtool.behaviours import keys
from bt_envtool.behaviours.grasp import Dock
from bt_envtool.behaviours.grasp_failures import CountGraspFailure
from bt_envtool.behaviours.motion import box_estimate
from bt_envtool.errors import ErrorCode
from bt_envtool.geometry import Pose2D
from bt_envtool.services import Services
from bt_envtool.skills.manipulation.grasp_stance import GraspStance, grasp_stance
from bt_envtool.skills.perception.observations import Candidate
from tests.behaviours.fakes import FakeRobot, scan_everything, services_for, setup, task, tick, writer


def _fail_once(count: CountGraspFailure, error: keys.TaskError) -> None:
    client = writer(keys.ERROR, keys.TARGET_CANDIDATE_ID, keys.OBSTRUCTION_ID, keys.TICK)
    client.set(keys.TARGET_CANDIDATE_ID, 4)
    client.set(keys.OBSTRUCTION_ID, 2)
    client.set(keys.TICK, error.tick)
    client.set(keys.ERROR, error)
    count.tick_once()
    assert count.status == Status.FAILURE


def _state() -> tuple[frozenset[int], dict[int, keys.Verdict]]:
    reader = writer(keys.EXCLUDED_CANDIDATES, keys.CANDIDATE_VERDICTS)
    excluded = reader.get(keys.EXCLUDED_CANDIDATES) if reader.exists(keys.EXCLUDED_CANDIDATES) else frozenset()
    verdicts = reader.get(keys.CANDIDATE_VERDICTS) if reader.exists(keys.CANDIDATE_VERDICTS) else {}
    return excluded, verdicts


def test_a_candidate_is_given_up_after_two_failed_grasps_with_the_last_failure_said() -> None:
    count = CountGraspFailure(max_per_candidate=2)
    setup(count, FakeRobot(Pose2D(1.0, 1.0, 0.0)), services_for())
    _fail_once(count, keys.TaskError(ErrorCode.IK_FAILED, "no IK solution", "GraspObject", 10))
    assert _state() == (frozenset(), {})
    _fail_once(count, keys.TaskError(ErrorCode.GRASP_FAILED, "the left gripper closed on nothing", "GraspObject", 20))
    excluded, verdicts = _state()
    assert excluded == {4}
    assert verdicts[4].code == "gave_up_after_2_failed_grasps"
    assert verdicts[4].detail == "the last: grasp_failed: the left gripper closed on nothing"
    assert verdicts[4].obstruction_id == 2 and verdicts[4].tick == 20


def test_a_candidate_that_cannot_be_used_is_given_up_at_once_with_the_failures_verdict() -> None:
    count = CountGraspFailure(max_per_candidate=2)
    setup(count, FakeRobot(Pose2D(1.0, 1.0, 0.0)), services_for())
    message = "candidate 4: both ends blocked (an obstacle 0.21 m beyond the north end; an obstacle at the south end)"
    _fail_once(count, keys.TaskError(ErrorCode.INVALID_CANDIDATE, message, "PlanGraspApproach", 5, "no_stance"))
    excluded, verdicts = _state()
    assert excluded == {4}
    assert verdicts[4].code == "no_stance"
    assert (
        verdicts[4].detail
        == "both ends blocked (an obstacle 0.21 m beyond the north end; an obstacle at the south end)"
    )


def test_an_attempt_cut_short_on_the_way_is_not_booked_on_the_candidate() -> None:
    # The approach path's guard found it blocked twice (no grasp made, no new failure):
    # generated gen_s1_0017 excluded its board so and ended infeasible_no_object.
    count = CountGraspFailure(max_per_candidate=2)
    setup(count, FakeRobot(Pose2D(1.0, 1.0, 0.0)), services_for())
    old = keys.TaskError(ErrorCode.NO_SUITABLE_CANDIDATE, "none fits", "SuitableCandidateKnown?", 7)
    began = writer(keys.GRASP_ATTEMPT_TICK)
    for attempt_began in (8, 12):
        began.set(keys.GRASP_ATTEMPT_TICK, attempt_began)
        _fail_once(count, old)
        assert "cut short" in count.feedback_message
    assert _state() == (frozenset(), {})
    began.set(keys.GRASP_ATTEMPT_TICK, 15)  # a failure of this attempt is booked
    _fail_once(count, keys.TaskError(ErrorCode.GRASP_FAILED, "closed on nothing", "GraspObject", 20))
    _fail_once(count, keys.TaskError(ErrorCode.GRASP_FAILED, "closed on nothing", "GraspObject", 30))
    assert _state()[0] == {4}


def _docking(obstacle_xy: tuple[float, float] | None) -> tuple[Dock, FakeRobot, Services, GraspStance]:
    """A board 1.0 m long along x at (3.5, 2.0); the robot at its west end's approach pose."""
    services = services_for()
    task(services)
    scan_everything(services)
    if obstacle_xy is not None:
        services.costmap.obstacles[services.costmap.grid.world_to_cell(*obstacle_xy)] = True
    board = _board_candidate()
    stance = grasp_stance(box_estimate(board), 0.0)
    client = writer(keys.STANCE, keys.TARGET_CANDIDATE_ID, keys.CANDIDATES)
    client.set(keys.STANCE, stance)
    client.set(keys.TARGET_CANDIDATE_ID, board.candidate_id)
    client.set(keys.CANDIDATES, [board])
    robot = FakeRobot(stance.approach_pose)
    dock = Dock()
    setup(dock, robot, services)
    return dock, robot, services, stance


def _board_candidate() -> Candidate:
    from tests.behaviours.test_tool_use import _candidate

    return _candidate(4, 1.0, 0.8, at=(3.5, 2.0))


def test_dock_drives_in_when_the_dock_is_clear() -> None:
    dock, robot, services, stance = _docking(None)
    for _ in range(400):
        if tick(dock, robot, services) != Status.RUNNING:
            break
    assert dock.status == Status.SUCCESS
    assert robot.base_pose().distance_to(stance.base_pose) < 0.03


def test_dock_refuses_a_dock_that_turned_out_blocked_and_says_by_what() -> None:
    # The stance was chosen over floor not seen yet; from the approach pose an obstacle
    # shows where the base would go.
    dock, robot, services, stance = _docking((2.45, 2.0))
    assert tick(dock, robot, services) == Status.FAILURE
    error = writer(keys.ERROR).get(keys.ERROR)
    assert error.code == ErrorCode.INVALID_CANDIDATE and error.verdict == "no_stance"
    assert "the dock is blocked (an obstacle" in error.message
    assert robot.base_pose().distance_to(stance.approach_pose) < 0.01  # it did not drive into it


def test_a_dock_over_floor_not_seen_yet_is_a_failed_grasp_not_a_verdict_on_the_object() -> None:
    # Generated gen_s1_0017 excluded its only board for floor 0.12 m beyond its end that
    # the robot had not seen yet; the retry plans the stance again with what it saw since.
    dock, robot, services, stance = _docking(None)
    services.costmap.scanned[services.costmap.grid.world_to_cell(2.45, 2.0)] = False
    assert tick(dock, robot, services) == Status.FAILURE
    error = writer(keys.ERROR).get(keys.ERROR)
    assert error.code == ErrorCode.PATH_BLOCKED and error.verdict is None
    assert "floor not seen yet" in error.message
    assert robot.base_pose().distance_to(stance.approach_pose) < 0.01
