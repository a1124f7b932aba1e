"""The drop stance's survey behaviours: is its floor seen, a path to where it is seen
from, and the head looking at it."""

from __future__ import annotations

import math

import numpy as np
from py_trees.common import Status

from bt_envtool.behaviours import keys
from bt_envtool.behaviours.drop_survey import DropStanceSeen, LookAtDropStance, PlanDropSurvey
from bt_envtool.geometry import Pose2D
from bt_envtool.robot import JointGroup
from bt_envtool.services import Services
from bt_envtool.skills.affordance.inverse_affordance import AffordanceQuery
from tests.behaviours.fakes import FakeRobot, room, scan_everything, services_for, setup, writer

# A 10 x 3 m room; a hole across it at x 8.0..8.5, to be crossed eastwards.
CROSSING = Pose2D(8.25, 1.5, 0.0)
QUERY = AffordanceQuery("hole", 1, 0.7, 0.68, 0.06, 1.6, 1.1, 8.0, True, CROSSING, 0.5, 300.0)
START = Pose2D(1.0, 1.5, 0.0)


def _world(seen_west_of: float) -> tuple[FakeRobot, Services]:
    """The room, its floor seen west of ``seen_west_of`` [m] only, the hole known."""
    robot, services = FakeRobot(START), services_for(room((10.0, 3.0)))
    cm = services.costmap
    xs, _ = cm.grid.cell_centers()
    cm.obstructions[(xs > 8.0) & (xs < 8.5)] = 1
    cm.scanned[(xs < seen_west_of) & ~cm.static] = True
    client = writer(keys.COSTMAP, keys.BASE_POSE, keys.TICK, keys.CROSSING_POSE, keys.QUERY)
    client.set(keys.COSTMAP, cm)
    client.set(keys.BASE_POSE, START)
    client.set(keys.TICK, 0)
    client.set(keys.CROSSING_POSE, CROSSING)
    client.set(keys.QUERY, QUERY)
    return robot, services


def test_the_drop_stance_is_seen_only_once_the_floor_before_the_hole_is() -> None:
    robot, services = _world(seen_west_of=5.0)
    seen = DropStanceSeen()
    setup(seen, robot, services)
    seen.tick_once()
    assert seen.status == Status.FAILURE and "unseen" in seen.feedback_message
    scan_everything(services)
    seen.tick_once()
    assert seen.status == Status.SUCCESS


def test_the_survey_path_ends_behind_the_drop_stance_facing_the_crossing() -> None:
    robot, services = _world(seen_west_of=5.0)
    plan = PlanDropSurvey()
    setup(plan, robot, services)
    plan.tick_once()
    if plan.status == Status.RUNNING:
        services.executor.wait_pending(timeout=30.0)
        plan.tick_once()
    assert plan.status == Status.SUCCESS
    end = writer(keys.SURVEY_PATH).get(keys.SURVEY_PATH)[-1]
    assert math.isclose(end.yaw, 0.0, abs_tol=1e-6)
    # the farthest drop pose's base back is 0.50 + 0.8 + 0.334 m before the crossing centre
    assert 8.25 - 1.634 - 2.0 - 0.2 <= end.x <= 8.25 - 1.634 - 0.3 + 0.2


def test_the_head_looks_down_at_the_unseen_floor_ahead_and_gives_up_after_its_time() -> None:
    robot, services = _world(seen_west_of=5.0)
    robot.teleport(Pose2D(6.0, 1.5, 0.0))
    writer(keys.BASE_POSE).set(keys.BASE_POSE, robot.base_pose())
    look = LookAtDropStance(max_s=2.0)
    setup(look, robot, services)
    look.tick_once()
    assert look.status == Status.RUNNING
    pan, tilt = robot.joint_positions(JointGroup.HEAD)
    assert abs(pan) < 0.05 and tilt > 0.3  # straight ahead, down at the floor (tilt positive is down)
    while look.status == Status.RUNNING and robot.time < 3.0:
        robot.step(0.1)
        look.tick_once()
    assert look.status == Status.SUCCESS and "stay unseen" in look.feedback_message
    assert robot.time > 2.0


def test_looking_ends_as_soon_as_the_floor_is_seen() -> None:
    robot, services = _world(seen_west_of=5.0)
    look = LookAtDropStance(max_s=10.0)
    setup(look, robot, services)
    look.tick_once()
    assert look.status == Status.RUNNING
    scan_everything(services)
    look.tick_once()
    assert look.status == Status.SUCCESS and np.isclose(robot.time, 0.0)
