"""Exploration behaviours: next waypoint, a path to it, looking around, skipping."""

from __future__ import annotations

import numpy as np
import pytest
from py_trees.common import Status

from bt_envtool.behaviours import keys
from bt_envtool.behaviours.exploration import LookAround, NextExplorationWaypoint, PlanPathToWaypoint, SkipWaypoint
from bt_envtool.errors import ErrorCode
from bt_envtool.geometry import Pose2D
from bt_envtool.robot import CameraFrame, JointGroup
from bt_envtool.services import Services
from bt_envtool.skills.map.kernels import disc_cells
from bt_envtool.skills.navigation.exploration import ExplorationWaypoint
from bt_envtool.skills.navigation.head_scan import scan_sequence
from tests.behaviours.fakes import FakeRobot, scan_everything, services_for, setup, writer

START = Pose2D(1.0, 2.0, 0.0)


def _inputs(services: Services, pose: Pose2D = START) -> None:
    client = writer(keys.COSTMAP, keys.BASE_POSE, keys.TICK)
    client.set(keys.COSTMAP, services.costmap)
    client.set(keys.BASE_POSE, pose)
    client.set(keys.TICK, 0)


def _run(behaviour: NextExplorationWaypoint | PlanPathToWaypoint, services: Services) -> Status:
    behaviour.tick_once()
    if behaviour.status == Status.RUNNING:
        services.executor.wait_pending(timeout=30.0)
        behaviour.tick_once()
    return behaviour.status


def test_next_waypoint_when_little_is_seen_then_exhausted_when_all_is() -> None:
    robot, services = FakeRobot(START), services_for()
    services.costmap.scanned |= disc_cells(services.costmap.grid, (START.x, START.y), 0.8)
    _inputs(services)
    nxt = NextExplorationWaypoint()
    setup(nxt, robot, services)
    assert _run(nxt, services) == Status.SUCCESS
    waypoint = writer(keys.WAYPOINT).get(keys.WAYPOINT)
    assert waypoint.kind in ("rotate", "wall", "frontier")
    assert writer(keys.EXPLORE_ATTEMPTS).get(keys.EXPLORE_ATTEMPTS) == 1
    scan_everything(services)
    assert _run(nxt, services) == Status.FAILURE
    assert writer(keys.ERROR).get(keys.ERROR).code == ErrorCode.EXPLORATION_EXHAUSTED


def test_next_waypoint_stops_at_its_budget() -> None:
    robot, services = FakeRobot(START), services_for()
    _inputs(services)
    writer(keys.EXPLORE_ATTEMPTS).set(keys.EXPLORE_ATTEMPTS, 5)
    nxt = NextExplorationWaypoint(max_attempts=5)
    setup(nxt, robot, services)
    nxt.tick_once()
    assert nxt.status == Status.FAILURE
    assert "budget" in writer(keys.ERROR).get(keys.ERROR).message


def test_plan_path_to_waypoint_ends_facing_the_waypoints_yaw() -> None:
    robot, services = FakeRobot(START), services_for()
    scan_everything(services)
    _inputs(services)
    writer(keys.WAYPOINT).set(keys.WAYPOINT, ExplorationWaypoint(Pose2D(4.0, 2.5, 1.2), "rotate", 3.0))
    plan = PlanPathToWaypoint()
    setup(plan, robot, services)
    assert _run(plan, services) == Status.SUCCESS
    path = writer(keys.WAYPOINT_PATH).get(keys.WAYPOINT_PATH)
    assert path[-1].yaw == pytest.approx(1.2)
    assert np.hypot(path[-1].x - 4.0, path[-1].y - 2.5) <= 0.2 + 1e-9


def test_plan_path_to_waypoint_refuses_to_cross_an_obstruction() -> None:
    robot, services = FakeRobot(START), services_for()
    scan_everything(services)
    services.costmap.obstructions[:, 55:65] = 1  # a band across the room at x = 2.75..3.25
    _inputs(services)
    writer(keys.WAYPOINT).set(keys.WAYPOINT, ExplorationWaypoint(Pose2D(4.5, 2.0, 0.0), "rotate", 3.0))
    plan = PlanPathToWaypoint()
    setup(plan, robot, services)
    assert _run(plan, services) == Status.FAILURE
    assert writer(keys.ERROR).get(keys.ERROR).code == ErrorCode.WAYPOINT_UNREACHABLE


def _frame(stamp: float) -> CameraFrame:
    from bt_envtool.robot import CameraIntrinsics

    intr = CameraIntrinsics(4, 3, 3.0, 3.0, 2.0, 1.5, 0.1, 6.0)
    return CameraFrame(
        stamp,
        np.zeros((3, 4, 3), np.uint8),
        np.zeros((3, 4), np.float32),
        np.full((3, 4, 3), np.nan, np.float32),
        intr,
        np.eye(4),
        START,
    )


def test_look_around_visits_every_head_pose_with_a_settled_frame_and_counts_a_pose() -> None:
    robot, services = FakeRobot(START, joint_speed=6.0), services_for()
    writer(keys.WAYPOINT).set(keys.WAYPOINT, ExplorationWaypoint(START, "rotate", 3.0))
    look = LookAround(settle_s=0.5)
    setup(look, robot, services)
    client = writer(keys.FRAME, keys.BASE_POSE)
    client.set(keys.BASE_POSE, START)
    pans = []
    for tick in range(2000):
        if tick % 4 == 0:
            client.set(keys.FRAME, _frame(robot.time))
        look.tick_once()
        pans.append(float(robot.joint_positions(JointGroup.HEAD)[0]))
        if look.status != Status.RUNNING:
            break
        robot.step(0.05)
    assert look.status == Status.SUCCESS
    expected = scan_sequence("rotate")
    assert min(pans) == pytest.approx(min(p for p, _ in expected), abs=0.06)
    assert max(pans) == pytest.approx(max(p for p, _ in expected), abs=0.06)
    assert robot.time >= 0.5 * len(expected)  # every pose got its settle time
    assert writer(keys.EXPLORATION_POSES).get(keys.EXPLORATION_POSES) == 1
    assert writer(keys.VISITED).get(keys.VISITED) == [(START.x, START.y)]
    assert robot.twists[0] == (0.0, 0.0, 0.0)  # it stood still


def test_skip_waypoint_remembers_it_as_visited() -> None:
    robot, services = FakeRobot(START), services_for()
    writer(keys.WAYPOINT).set(keys.WAYPOINT, ExplorationWaypoint(Pose2D(4.0, 3.0), "frontier", 1.0))
    skip = SkipWaypoint()
    setup(skip, robot, services)
    skip.tick_once()
    assert skip.status == Status.SUCCESS
    assert writer(keys.VISITED).get(keys.VISITED) == [(4.0, 3.0)]
