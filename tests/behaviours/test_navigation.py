"""AtGoal?, RelaxedPlan, PathIsSound?, FollowPath and the path-validity guard against the fake robot."""

from __future__ import annotations

import math

import numpy as np
import pytest
from py_trees.behaviour import Behaviour
from py_trees.common import Status

from bt_envtool.behaviours import keys
from bt_envtool.behaviours.following import FollowPath, PathStillValid
from bt_envtool.behaviours.navigation import AtGoal, PathIsSound, RelaxedPlan
from bt_envtool.errors import ErrorCode
from bt_envtool.geometry import Pose2D
from bt_envtool.robot import JointGroup
from bt_envtool.services import Services
from bt_envtool.skills.map.static_map import rasterise_convex
from tests.behaviours.fakes import FakeRobot, scan_everything, services_for, setup, writer

START = Pose2D(1.0, 2.0, 0.0)
GOAL = (5.0, 2.0)


def _odometry(robot: FakeRobot) -> None:
    client = writer(keys.BASE_POSE, keys.BASE_VELOCITY, keys.TICK)
    client.set(keys.BASE_POSE, robot.base_pose())
    client.set(keys.BASE_VELOCITY, robot.base_velocity())
    client.set(keys.TICK, round(robot.time / 0.05))


def _task(services: Services, goal: tuple[float, float] = GOAL) -> None:
    client = writer(keys.GOAL, keys.GOAL_TOLERANCE, keys.COSTMAP, keys.MAP_VERSION, keys.TRAVERSABLE_VERSION)
    client.set(keys.GOAL, goal)
    client.set(keys.GOAL_TOLERANCE, 0.3)
    client.set(keys.COSTMAP, services.costmap)
    client.set(keys.MAP_VERSION, 0)
    client.set(keys.TRAVERSABLE_VERSION, 0)


def _tick(behaviour: Behaviour, robot: FakeRobot, services: Services) -> Status:
    """One runner tick: odometry, tick, wait for background compute, step 0.05 s."""
    _odometry(robot)
    behaviour.tick_once()
    services.executor.wait_pending(timeout=30.0)
    robot.step(services.control_dt)
    return behaviour.status


def _bump(key: str) -> None:
    client = writer(key)
    client.set(key, int(client.get(key)) + 1)


def _planned(robot: FakeRobot, services: Services, goal: tuple[float, float] = GOAL) -> RelaxedPlan:
    _task(services, goal)
    plan = RelaxedPlan()
    setup(plan, robot, services)
    assert _tick(plan, robot, services) == Status.RUNNING
    assert "no plan yet" in plan.feedback_message
    _tick(plan, robot, services)
    return plan


def test_at_goal_needs_the_tolerance_and_a_standing_base() -> None:
    robot, services = FakeRobot(Pose2D(4.8, 2.1)), services_for()
    _task(services)
    at_goal = AtGoal()
    setup(at_goal, robot, services)
    _odometry(robot)
    at_goal.tick_once()
    assert at_goal.status == Status.SUCCESS
    robot.set_base_velocity(0.3, 0.0, 0.0)
    _odometry(robot)
    at_goal.tick_once()
    assert at_goal.status == Status.FAILURE  # still moving
    robot.teleport(START)
    robot.set_base_velocity(0.0, 0.0, 0.0)
    _odometry(robot)
    at_goal.tick_once()
    assert at_goal.status == Status.FAILURE
    assert "4.00 m from the goal" in at_goal.feedback_message


def test_relaxed_plan_plans_once_then_holds_a_sound_plan() -> None:
    robot, services = FakeRobot(START), services_for()
    plan = _planned(robot, services)
    reader = writer(keys.PLAN, keys.PLAN_VERSION, keys.PLAN_PATH, keys.OBSTRUCTIONS_TO_RESOLVE)
    assert plan.status == Status.SUCCESS
    relaxed = reader.get(keys.PLAN)
    assert relaxed.is_sound and reader.get(keys.OBSTRUCTIONS_TO_RESOLVE) == ()
    assert (reader.get(keys.PLAN_PATH)[-1].x, reader.get(keys.PLAN_PATH)[-1].y) == pytest.approx(GOAL)
    assert _tick(plan, robot, services) == Status.SUCCESS
    assert reader.get(keys.PLAN_VERSION) == 1  # nothing changed: no replan
    assert services.timings.summary()["relaxed_planning_open"].count == 1


def test_a_map_change_off_the_path_replans_in_the_background() -> None:
    robot, services = FakeRobot(START), services_for()
    plan = _planned(robot, services)
    services.costmap.obstacles[5:8, 5:8] = True  # far from the straight path
    _bump(keys.MAP_VERSION)
    assert _tick(plan, robot, services) == Status.SUCCESS
    assert "background" in plan.feedback_message
    _tick(plan, robot, services)
    assert writer(keys.PLAN_VERSION).get(keys.PLAN_VERSION) == 2


def test_an_obstacle_on_the_path_preempts_and_the_new_plan_goes_around() -> None:
    robot, services = FakeRobot(START), services_for()
    plan = _planned(robot, services)
    rasterise_convex(
        services.costmap.obstacles, services.costmap.grid, [(2.9, 1.2), (3.1, 1.2), (3.1, 2.8), (2.9, 2.8)]
    )
    _bump(keys.MAP_VERSION)
    assert _tick(plan, robot, services) == Status.RUNNING
    assert "obstacle" in plan.feedback_message
    assert _tick(plan, robot, services) == Status.SUCCESS
    path = writer(keys.PLAN_PATH).get(keys.PLAN_PATH)
    crossing = [p for p in path if abs(p.x - 3.0) < 0.05]
    assert crossing and all(abs(p.y - 2.0) > 0.8 + 0.4 for p in crossing)


def test_placing_an_object_preempts_a_replan() -> None:
    robot, services = FakeRobot(START), services_for()
    plan = _planned(robot, services)
    _bump(keys.TRAVERSABLE_VERSION)
    assert _tick(plan, robot, services) == Status.RUNNING
    assert "traversable" in plan.feedback_message


def test_an_unreachable_goal_fails_with_the_planner_code() -> None:
    robot, services = FakeRobot(START), services_for()
    plan = _planned(robot, services, goal=(0.02, 2.0))  # inside the wall
    assert plan.status == Status.FAILURE
    error = writer(keys.ERROR).get(keys.ERROR)
    assert error.code == ErrorCode.GOAL_OCCUPIED and error.source == "RelaxedPlan"


def test_an_obstruction_across_the_room_makes_the_plan_unsound() -> None:
    robot, services = FakeRobot(START), services_for()
    band = np.zeros(services.costmap.grid.shape, dtype=bool)
    rasterise_convex(band, services.costmap.grid, [(2.8, 0.0), (3.3, 0.0), (3.3, 4.0), (2.8, 4.0)])
    services.costmap.obstructions[band] = 1
    _planned(robot, services)
    sound = PathIsSound()
    setup(sound, robot, services)
    sound.tick_once()
    assert sound.status == Status.FAILURE
    assert writer(keys.OBSTRUCTIONS_TO_RESOLVE).get(keys.OBSTRUCTIONS_TO_RESOLVE) == (1,)
    assert "crosses obstruction 1" in sound.feedback_message


def _path(*xy: tuple[float, float]) -> tuple[Pose2D, ...]:
    out = []
    for i, (x, y) in enumerate(xy):
        nxt = xy[min(i + 1, len(xy) - 1)]
        out.append(Pose2D(x, y, math.atan2(nxt[1] - y, nxt[0] - x) if nxt != (x, y) else 0.0))
    return tuple(out)


def _follow(robot: FakeRobot, services: Services, path: tuple[Pose2D, ...], **kwargs: float) -> FollowPath:
    _task(services)
    client = writer(keys.PLAN_PATH, keys.PLAN_VERSION)
    client.set(keys.PLAN_PATH, path)
    client.set(keys.PLAN_VERSION, 1)
    follow = FollowPath(**kwargs)  # type: ignore[arg-type]
    setup(follow, robot, services)
    return follow


def test_follow_path_drives_to_the_end_of_a_scanned_path() -> None:
    robot, services = FakeRobot(START), services_for()
    scan_everything(services)
    follow = _follow(robot, services, _path((1.0, 2.0), (4.0, 2.0)))
    for _ in range(400):
        if _tick(follow, robot, services) != Status.RUNNING:
            break
    assert follow.status == Status.SUCCESS
    assert robot.base_pose().distance_to(Pose2D(4.0, 2.0)) < 0.03
    assert robot.twists[-1] == (0.0, 0.0, 0.0)


def test_follow_path_stops_short_of_unscanned_floor_looks_there_then_gives_up() -> None:
    robot, services = FakeRobot(START), services_for()
    scan_everything(services)
    services.costmap.scanned[:, services.costmap.grid.world_to_cell(3.0, 2.0)[1] :] = False  # x >= 3 unseen
    follow = _follow(robot, services, _path((1.0, 2.0), (5.0, 2.0)), blocked_timeout_s=5.0)
    for _ in range(400):
        if _tick(follow, robot, services) != Status.RUNNING:
            break
    assert follow.status == Status.FAILURE
    assert writer(keys.ERROR).get(keys.ERROR).code == ErrorCode.PATH_BLOCKED
    assert robot.base_pose().x + 0.472 < 3.0  # the body never entered unseen floor
    assert robot.base_pose().x > 2.0  # but it got close
    pan, tilt = robot.joint_positions(JointGroup.HEAD)
    assert abs(pan) < 0.1 and tilt > 0.8  # looking down ahead, at the unseen floor
    assert robot.twists[-1] == (0.0, 0.0, 0.0)


def test_follow_path_interrupted_while_running_stops_the_base() -> None:
    robot, services = FakeRobot(START), services_for()
    scan_everything(services)
    follow = _follow(robot, services, _path((1.0, 2.0), (5.0, 2.0)))
    for _ in range(20):
        _tick(follow, robot, services)
    assert follow.status == Status.RUNNING and robot.base_velocity()[0] > 0.1
    follow.stop(Status.INVALID)
    assert robot.twists[-1] == (0.0, 0.0, 0.0)


def test_path_still_valid_fails_when_an_obstacle_lands_on_the_path_ahead() -> None:
    services = services_for()
    _task(services)
    client = writer(keys.PLAN_PATH, keys.PLAN_VERSION, keys.BASE_POSE, keys.MAP_VERSION, keys.COSTMAP)
    client.set(keys.PLAN_PATH, _path((1.0, 2.0), (2.0, 2.0), (3.0, 2.0), (4.0, 2.0)))
    client.set(keys.PLAN_VERSION, 1)
    client.set(keys.BASE_POSE, START)
    guard = PathStillValid(keys.PLAN_PATH, keys.PLAN_VERSION)
    assert guard(client)
    services.costmap.obstacles[services.costmap.grid.world_to_cell(3.3, 2.0)] = True
    assert guard(client), "cached until the map version changes"
    client.set(keys.MAP_VERSION, 1)
    assert not guard(client)
    client.set(keys.BASE_POSE, Pose2D(4.0, 2.0))  # past it: the rest of the path is fine
    client.set(keys.PLAN_VERSION, 2)
    assert guard(client)


def test_a_failed_plan_stands_until_something_changes() -> None:
    robot, services = FakeRobot(START), services_for()
    wall = np.zeros(services.costmap.grid.shape, dtype=bool)
    rasterise_convex(wall, services.costmap.grid, [(2.9, 0.0), (3.1, 0.0), (3.1, 4.0), (2.9, 4.0)])
    services.costmap.obstacles |= wall  # the room is cut in two
    plan = _planned(robot, services)
    assert plan.status == Status.FAILURE
    assert writer(keys.ERROR).get(keys.ERROR).code == ErrorCode.NO_PATH_FOUND
    for _ in range(3):  # no replanning (which would be RUNNING) while nothing changed
        assert _tick(plan, robot, services) == Status.FAILURE
    assert writer(keys.ERROR).get(keys.ERROR).tick == round(robot.time / 0.05) - 1  # a fresh error each tick
    services.costmap.obstacles &= ~wall
    _bump(keys.MAP_VERSION)
    assert _tick(plan, robot, services) == Status.RUNNING
    assert _tick(plan, robot, services) == Status.SUCCESS
