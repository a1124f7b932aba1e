"""RefineDropPose: the obstruction seen more fully on the way moves the drop, or makes the
held object too short for it; PlanCarry, hemmed in with the load, fails in a way the loop retries."""

from __future__ import annotations

import numpy as np
import pytest
from py_trees.common import Status

from bt_envtool.behaviours import keys
from bt_envtool.behaviours.carry import PlanCarry, drop_pose_for
from bt_envtool.behaviours.drop_refinement import RefineDropPose
from bt_envtool.behaviours.motion import GraspedObject
from bt_envtool.behaviours.tool_use import FINAL_CODES, InverseAffordance
from bt_envtool.errors import ErrorCode
from bt_envtool.geometry import Pose2D
from bt_envtool.robot import JointGroup
from bt_envtool.services import Services
from bt_envtool.skills.map.static_map import rasterise_convex
from bt_envtool.skills.navigation.relaxed_planner import PlannerConfig, plan_relaxed
from bt_envtool.skills.perception.boxes import OrientedBox
from bt_envtool.skills.perception.observations import ObstructionObservation
from bt_envtool.skills.perception.obstruction_tracking import ObstructionTracker
from tests.behaviours.fakes import FakeRobot, scan_everything, services_for, setup, task, tick, writer
from tests.behaviours.test_tool_use import _candidate

START = Pose2D(1.0, 2.0, 0.0)
# A hole across the room, x 2.8 .. 3.3; first seen only to x 3.0 (its far part unscanned).
SEEN_FIRST = np.array([(2.8, 0.05), (3.0, 0.05), (3.0, 3.95), (2.8, 3.95)])
SEEN_LATER = np.array([(2.8, 0.05), (3.3, 0.05), (3.3, 3.95), (2.8, 3.95)])
AHEAD = 0.88  # [m] the held board's centre ahead of the base centre


def _report(services: Services, polygon: np.ndarray) -> None:
    tracker = ObstructionTracker()
    tracker.update([ObstructionObservation("hole", polygon, 1.95, 1.0, 500, 0.0, 0.0)], (3.0, 2.0), 0.0)
    mask = np.zeros(services.costmap.grid.shape, dtype=bool)
    rasterise_convex(mask, services.costmap.grid, polygon)
    services.costmap.obstructions[mask] = 1
    writer(keys.OBSTRUCTIONS).set(keys.OBSTRUCTIONS, tracker.reported())


def _carried_to_the_first_crossing(length: float) -> tuple[FakeRobot, Services]:
    """The attempt began on the partial hole; the robot holds a board ``length`` long and
    stands at the drop pose for the crossing measured then."""
    services = services_for()
    task(services)
    _report(services, SEEN_FIRST)
    scan_everything(services)
    writer(keys.PLAN).set(keys.PLAN, plan_relaxed(services.costmap, START, (5.0, 2.0), PlannerConfig()))
    affordance = InverseAffordance()
    setup(affordance, FakeRobot(START), services)
    affordance.tick_once()
    assert affordance.status == Status.SUCCESS
    crossing: Pose2D = writer(keys.CROSSING_POSE).get(keys.CROSSING_POSE)
    assert crossing.x == pytest.approx(2.9, abs=0.06)  # the middle of what was seen
    drop = drop_pose_for(crossing, AHEAD)
    held = GraspedObject(
        _candidate(7, length, 0.8),
        OrientedBox((AHEAD, 0.0, 0.6), (length, 0.8, 0.03)),
        {JointGroup.LEFT_GRIPPER: 0.16, JointGroup.RIGHT_GRIPPER: 0.16},
        AHEAD,
    )
    writer(keys.HELD, keys.DROP_POSE).set(keys.HELD, held)
    writer(keys.DROP_POSE).set(keys.DROP_POSE, drop)
    _report(services, SEEN_LATER)  # seen closer, on the way
    return FakeRobot(drop), services


def _run(robot: FakeRobot, services: Services) -> RefineDropPose:
    refine = RefineDropPose()
    setup(refine, robot, services)
    for _ in range(400):
        if tick(refine, robot, services) != Status.RUNNING:
            break
    return refine


def test_the_base_follows_the_crossing_as_the_obstruction_is_seen_more_fully() -> None:
    robot, services = _carried_to_the_first_crossing(1.0)
    refine = _run(robot, services)
    assert refine.status == Status.SUCCESS
    centre = robot.base_pose().to_world((AHEAD, 0.0))
    assert centre[0] == pytest.approx(3.05, abs=0.03)  # over the whole hole's middle now
    assert abs(robot.base_pose().yaw) < 0.02
    assert writer(keys.CROSSING_POSE).get(keys.CROSSING_POSE).x == pytest.approx(3.05, abs=0.03)
    assert writer(keys.QUERY).get(keys.QUERY).min_length > 0.75  # the new requirement


def test_a_board_too_short_for_the_obstruction_seen_closer_is_given_up() -> None:
    robot, services = _carried_to_the_first_crossing(0.6)
    refine = _run(robot, services)
    assert refine.status == Status.FAILURE
    error = writer(keys.ERROR).get(keys.ERROR)
    assert error.code == ErrorCode.OBSTRUCTION_GREW
    assert "0.60 x 0.80 m" in error.message
    assert robot.twists == [] or all(t == (0.0, 0.0, 0.0) for t in robot.twists)  # it did not move


def test_plan_carry_hemmed_in_with_the_load_fails_no_carry_route_which_the_loop_retries() -> None:
    robot, services = _carried_to_the_first_crossing(1.0)
    pose = Pose2D(1.0, 2.0, 0.0)
    robot.teleport(pose)
    writer(keys.BASE_POSE).set(keys.BASE_POSE, pose)
    box = np.zeros(services.costmap.grid.shape, dtype=bool)  # seen obstacles all round, touching the base
    rasterise_convex(box, services.costmap.grid, [(0.4, 1.4), (1.6, 1.4), (1.6, 2.6), (0.4, 2.6)])
    inner = np.zeros_like(box)
    rasterise_convex(inner, services.costmap.grid, [(0.64, 1.64), (1.36, 1.64), (1.36, 2.36), (0.64, 2.36)])
    services.costmap.obstacles |= box & ~inner
    plan = PlanCarry()
    setup(plan, robot, services)
    for _ in range(400):
        if tick(plan, robot, services) != Status.RUNNING:
            break
    assert plan.status == Status.FAILURE
    error = writer(keys.ERROR).get(keys.ERROR)
    assert error.code == ErrorCode.NO_CARRY_ROUTE and "cannot move off its stance" in error.message
    assert error.code not in FINAL_CODES
