"""FollowPath (the guarded follower in the tree) and PathStillValid against a fake robot."""

from __future__ import annotations

import math

import numpy as np
from py_trees.common import Status

from bt_envtool.behaviours import keys
from bt_envtool.behaviours.following import FollowPath, PathStillValid
from bt_envtool.errors import ErrorCode
from bt_envtool.geometry import Pose2D
from bt_envtool.robot import JointGroup
from bt_envtool.services import Services
from bt_envtool.skills.map.footprint import bare_base, footprint_mask
from tests.behaviours.fakes import FakeRobot, scan_everything, services_for, setup, task, tick, writer

START = Pose2D(1.0, 2.0, 0.0)


def _path(*xy: tuple[float, float]) -> tuple[Pose2D, ...]:
    out = []
    for i, (x, y) in enumerate(xy):
        nxt = xy[min(i + 1, len(xy) - 1)]
        out.append(Pose2D(x, y, math.atan2(nxt[1] - y, nxt[0] - x) if nxt != (x, y) else 0.0))
    return tuple(out)


def _follow(robot: FakeRobot, services: Services, path: tuple[Pose2D, ...], **kwargs: float) -> FollowPath:
    task(services)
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
        if tick(follow, robot, services) != Status.RUNNING:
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
        if tick(follow, robot, services) != Status.RUNNING:
            break
    assert follow.status == Status.FAILURE
    assert writer(keys.ERROR).get(keys.ERROR).code == ErrorCode.PATH_BLOCKED
    assert robot.base_pose().x + 0.334 < 3.0  # the base's square never entered unseen floor
    assert robot.base_pose().x > 2.0  # but it got close
    pan, tilt = robot.joint_positions(JointGroup.HEAD)
    assert abs(pan) < 0.1 and tilt > 0.8  # looking down ahead, at the unseen floor
    assert robot.twists[-1] == (0.0, 0.0, 0.0)
    # What it could not see is blocked for the next plans (they went on waiting before it:
    # generated gen_s1_0006 spent 620 s so), the rest of the unseen floor is not.
    costmap, error = services.costmap, writer(keys.ERROR).get(keys.ERROR)
    assert "taken as blocked" in error.message
    xs, ys = costmap.grid.cell_centers()
    bx, by = (float(v) for v in error.message.split("(")[1].split(")")[0].split(", "))
    near = np.hypot(xs - bx, ys - by) <= 0.2
    assert costmap.obstacles[near & (xs >= 3.0)].all()
    assert not costmap.obstacles[np.hypot(xs - bx, ys - by) > 0.3].any()
    assert writer(keys.MAP_VERSION).get(keys.MAP_VERSION) >= 1


def test_follow_path_interrupted_while_running_stops_the_base() -> None:
    robot, services = FakeRobot(START), services_for()
    scan_everything(services)
    follow = _follow(robot, services, _path((1.0, 2.0), (5.0, 2.0)))
    for _ in range(20):
        tick(follow, robot, services)
    assert follow.status == Status.RUNNING and robot.base_velocity()[0] > 0.1
    follow.stop(Status.INVALID)
    assert robot.twists[-1] == (0.0, 0.0, 0.0)


def test_path_still_valid_fails_when_an_obstacle_lands_on_the_path_ahead() -> None:
    services = services_for()
    task(services)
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


def test_floor_given_up_beside_the_robot_leaves_the_floor_under_it_free() -> None:
    """The robot starts on floor it never saw; the unscanned cell that stops it lies beside
    its square. Giving that floor up (a radius round the cell) must not put obstacles under
    the robot: hemmed in by them, the planner freed its start, planned the same turn into the
    cell and the follower stopped before it again (generated gen_s1_0022: 44 times, until
    the time limit)."""
    robot, services = FakeRobot(START), services_for()
    scan_everything(services)
    costmap = services.costmap
    xs, ys = costmap.grid.cell_centers()
    costmap.scanned[(np.abs(xs - START.x) < 0.8) & (np.abs(ys - START.y) < 0.8)] = False  # around the start
    follow = _follow(robot, services, _path((1.0, 2.0), (3.0, 2.0)), blocked_timeout_s=2.0, give_up_radius=0.5)
    for _ in range(200):
        if tick(follow, robot, services) != Status.RUNNING:
            break
    assert follow.status == Status.FAILURE and "taken as blocked" in writer(keys.ERROR).get(keys.ERROR).message
    pose = robot.base_pose()
    under = footprint_mask(costmap.grid, bare_base().parts()[0], (pose,))
    assert costmap.obstacles.any() and not costmap.obstacles[under].any()
