"""AtGoal?, RelaxedPlan, PathIsSound?, FollowPath and the path-validity guard against the fake robot."""

from __future__ import annotations

import numpy as np
import pytest
from py_trees.common import Status

from bt_envtool.behaviours import keys
from bt_envtool.behaviours.navigation import AtGoal, PathIsSound, RelaxedPlan
from bt_envtool.errors import ErrorCode
from bt_envtool.geometry import Pose2D
from bt_envtool.robot import JointGroup
from bt_envtool.services import Services
from bt_envtool.skills.map.static_map import rasterise_convex
from tests.behaviours.fakes import FakeRobot, bump, odometry, services_for, setup, task, tick, writer

START = Pose2D(1.0, 2.0, 0.0)
GOAL = (5.0, 2.0)


def _planned(robot: FakeRobot, services: Services, goal: tuple[float, float] = GOAL) -> RelaxedPlan:
    task(services, goal)
    plan = RelaxedPlan()
    setup(plan, robot, services)
    assert tick(plan, robot, services) == Status.RUNNING
    assert "no plan yet" in plan.feedback_message
    tick(plan, robot, services)
    return plan


def test_at_goal_needs_the_tolerance_and_a_standing_base() -> None:
    robot, services = FakeRobot(Pose2D(4.8, 2.1)), services_for()
    task(services)
    at_goal = AtGoal()
    setup(at_goal, robot, services)
    odometry(robot)
    at_goal.tick_once()
    assert at_goal.status == Status.SUCCESS
    robot.set_base_velocity(0.3, 0.0, 0.0)
    odometry(robot)
    at_goal.tick_once()
    assert at_goal.status == Status.FAILURE  # still moving
    robot.teleport(START)
    robot.set_base_velocity(0.0, 0.0, 0.0)
    odometry(robot)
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
    assert tick(plan, robot, services) == Status.SUCCESS
    assert reader.get(keys.PLAN_VERSION) == 1  # nothing changed: no replan
    assert services.timings.summary()["relaxed_planning_open"].count == 1


def test_a_map_change_off_the_path_replans_in_the_background() -> None:
    robot, services = FakeRobot(START), services_for()
    plan = _planned(robot, services)
    services.costmap.obstacles[5:8, 5:8] = True  # far from the straight path
    bump(keys.MAP_VERSION)
    assert tick(plan, robot, services) == Status.SUCCESS
    assert "background" in plan.feedback_message
    tick(plan, robot, services)
    assert writer(keys.PLAN_VERSION).get(keys.PLAN_VERSION) == 2


def test_an_obstacle_on_the_path_preempts_and_the_new_plan_goes_around() -> None:
    robot, services = FakeRobot(START), services_for()
    plan = _planned(robot, services)
    rasterise_convex(
        services.costmap.obstacles, services.costmap.grid, [(2.9, 1.2), (3.1, 1.2), (3.1, 2.8), (2.9, 2.8)]
    )
    bump(keys.MAP_VERSION)
    assert tick(plan, robot, services) == Status.RUNNING
    assert "obstacle" in plan.feedback_message
    assert tick(plan, robot, services) == Status.SUCCESS
    path = writer(keys.PLAN_PATH).get(keys.PLAN_PATH)
    crossing = [p for p in path if abs(p.x - 3.0) < 0.05]
    assert crossing and all(abs(p.y - 2.0) > 0.8 + 0.4 for p in crossing)


def test_placing_an_object_preempts_a_replan() -> None:
    robot, services = FakeRobot(START), services_for()
    plan = _planned(robot, services)
    bump(keys.TRAVERSABLE_VERSION)
    assert tick(plan, robot, services) == Status.RUNNING
    assert "traversable" in plan.feedback_message


def test_a_goal_inside_a_wall_fails_as_unreachable_naming_the_goal() -> None:
    robot, services = FakeRobot(START), services_for()
    plan = _planned(robot, services, goal=(0.02, 2.0))  # inside the wall, beyond the tolerance
    assert plan.status == Status.FAILURE
    error = writer(keys.ERROR).get(keys.ERROR)
    assert error.code == ErrorCode.UNREACHABLE_GOAL and error.source == "RelaxedPlan"
    assert "(0.02, 2.00)" in error.message and "tolerance" in error.message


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


def _cut_in_two(services: Services) -> np.ndarray:
    wall = np.zeros(services.costmap.grid.shape, dtype=bool)
    rasterise_convex(wall, services.costmap.grid, [(2.9, 0.0), (3.1, 0.0), (3.1, 4.0), (2.9, 4.0)])
    return wall


def test_a_goal_the_building_walls_off_fails_at_once_and_stands_until_something_changes() -> None:
    robot, services = FakeRobot(START), services_for()
    services.costmap.static |= _cut_in_two(services)  # the room is cut in two by the map
    plan = _planned(robot, services)
    assert plan.status == Status.FAILURE
    assert writer(keys.ERROR).get(keys.ERROR).code == ErrorCode.UNREACHABLE_GOAL  # boxed in
    for _ in range(3):  # no replanning (which would be RUNNING) while nothing changed
        assert tick(plan, robot, services) == Status.FAILURE
    assert writer(keys.ERROR).get(keys.ERROR).tick == round(robot.time / 0.05) - 1  # a fresh error each tick
    bump(keys.MAP_VERSION)
    assert tick(plan, robot, services) == Status.RUNNING  # replans on the change...
    assert tick(plan, robot, services) == Status.FAILURE  # ...and the map still walls it off


def test_seen_obstacles_that_block_every_way_are_waited_for_looking_at_them() -> None:
    robot, services = FakeRobot(START), services_for()
    wall = _cut_in_two(services)
    services.costmap.obstacles |= wall  # seen: the map alone leaves a way
    task(services)
    plan = RelaxedPlan(obstacle_wait_s=5.0)
    setup(plan, robot, services)
    tick(plan, robot, services)
    assert tick(plan, robot, services) == Status.RUNNING
    assert "waiting" in plan.feedback_message
    pan, tilt = robot._targets[JointGroup.HEAD]
    assert abs(pan) < 0.3 and 0.3 < tilt < 0.75, "the head looks down at the wall ahead"
    for _ in range(10):
        assert tick(plan, robot, services) == Status.RUNNING
    services.costmap.obstacles &= ~wall  # seen again: gone
    bump(keys.MAP_VERSION)
    assert tick(plan, robot, services) == Status.RUNNING
    assert tick(plan, robot, services) == Status.SUCCESS
    assert writer(keys.PLAN).get(keys.PLAN).is_sound


def test_seen_obstacles_that_stay_end_the_wait_as_unreachable_naming_them() -> None:
    robot, services = FakeRobot(START), services_for()
    services.costmap.obstacles |= _cut_in_two(services)
    task(services)
    plan = RelaxedPlan(obstacle_wait_s=2.0)
    setup(plan, robot, services)
    statuses = [tick(plan, robot, services) for _ in range(60)]
    assert statuses[1] == Status.RUNNING and Status.FAILURE in statuses
    first_failure = statuses.index(Status.FAILURE)
    assert 2.0 / 0.05 <= first_failure <= 2.0 / 0.05 + 3, "fails when the wait is over, not before"
    error = writer(keys.ERROR).get(keys.ERROR)
    assert error.code == ErrorCode.UNREACHABLE_GOAL
    assert "seen obstacles" in error.message and "(5.00, 2.00)" in error.message
