"""PlanRegrasp and SeeObjectAgain with the fake robot: a corridor too narrow to turn the
load in, a hole across it east, the board held facing west."""

from __future__ import annotations

import math

import numpy as np
import pytest
from py_trees.common import Status

from bt_envtool.behaviours import keys
from bt_envtool.behaviours.carry import PlanCarry, drop_pose_for, lifted_off
from bt_envtool.behaviours.motion import GraspedObject
from bt_envtool.behaviours.regrasp import PlanRegrasp, SeeObjectAgain, map_supports
from bt_envtool.errors import ErrorCode
from bt_envtool.geometry import Pose2D
from bt_envtool.robot import JointGroup
from bt_envtool.scenario import MapBox, StaticMap, Wall
from bt_envtool.services import Services
from bt_envtool.skills.manipulation.grasp_geometry import GraspConfig
from bt_envtool.skills.perception.boxes import OrientedBox
from tests.behaviours.fakes import FakeRobot, scan_everything, services_for, setup, task, tick, writer
from tests.behaviours.test_tool_use import _candidate

AHEAD = 0.88  # [m] the held board's centre ahead of the base centre
START = Pose2D(8.5, 2.0, math.pi)  # holding it west of the base
CROSSING = Pose2D(10.25, 2.0, 0.0)  # the hole x 10..10.5, crossed heading east
TABLE = MapBox((6.6, 2.42), (0.4, 0.4, 0.45))


def _corridor(boxes: tuple[MapBox, ...]) -> Services:
    walls = (
        Wall((0.0, 1.0), (14.5, 1.0)),
        Wall((0.0, 3.0), (14.5, 3.0)),
        Wall((0.0, 1.0), (0.0, 3.0)),
        Wall((14.5, 1.0), (14.5, 3.0)),
    )
    services = services_for(StaticMap(size=(14.5, 4.0), walls=walls, boxes=boxes))
    task(services, goal=(13.5, 2.0))
    scan_everything(services)
    xs, ys = services.costmap.grid.cell_centers()
    services.costmap.obstructions[(xs > 10.0) & (xs < 10.5) & (ys > 1.0) & (ys < 3.0)] = 1
    held = GraspedObject(
        _candidate(7, 1.0, 0.8, at=(0.85, 2.0)),
        OrientedBox((AHEAD, 0.0, 0.6), (1.0, 0.8, 0.03)),
        {JointGroup.LEFT_GRIPPER: 0.16, JointGroup.RIGHT_GRIPPER: 0.16},
        AHEAD,
    )
    client = writer(keys.HELD, keys.CROSSING_POSE)
    client.set(keys.HELD, held)
    client.set(keys.CROSSING_POSE, CROSSING)
    return services


def _run(behaviour: PlanCarry | PlanRegrasp | SeeObjectAgain, robot: FakeRobot, services: Services) -> Status:
    setup(behaviour, robot, services)
    for _ in range(400):
        if tick(behaviour, robot, services) != Status.RUNNING:
            break
    return behaviour.status


def test_with_a_table_beside_the_corridor_the_regrasp_puts_the_board_down_on_it() -> None:
    services = _corridor((TABLE,))
    robot = FakeRobot(START)
    assert _run(PlanCarry(), robot, services) == Status.FAILURE  # facing away, it cannot turn
    assert writer(keys.ERROR).get(keys.ERROR).code == ErrorCode.NO_CARRY_ROUTE
    plan_regrasp = PlanRegrasp()
    assert _run(plan_regrasp, robot, services) == Status.SUCCESS
    plan = writer(keys.REGRASP).get(keys.REGRASP)
    assert (plan.object_pose.x, plan.object_pose.y) == pytest.approx(TABLE.center)
    assert plan.support.height == pytest.approx(0.45)
    route = writer(keys.CARRY_ROUTE).get(keys.CARRY_ROUTE)
    assert route is plan.put_down and route.poses[0].distance_to(START) < 1e-9
    # Grasped again facing the crossing, carried on to the drop pose.
    assert abs(plan.stance.base_pose.yaw) < 1e-6
    assert plan.carry.poses[-1] == drop_pose_for(CROSSING, plan.stance.object_ahead)


def test_without_a_support_there_is_no_regrasp_and_the_carry_fails_for_want_of_a_route() -> None:
    services = _corridor(())
    assert _run(PlanRegrasp(), FakeRobot(START), services) == Status.FAILURE
    error = writer(keys.ERROR).get(keys.ERROR)
    assert error.code == ErrorCode.NO_CARRY_ROUTE and "0 support(s)" in error.message


def test_only_boxes_of_a_height_the_object_can_be_pinched_from_are_supports() -> None:
    boxes = [MapBox((1.0, 1.0), (0.4, 0.4, h)) for h in (0.1, 0.45, 0.55, 1.2)]
    assert [s.height for s in map_supports(boxes, 0.03, GraspConfig())] == [0.45, 0.55]


def test_the_object_put_down_becomes_the_target_once_it_is_seen_there() -> None:
    services = _corridor((TABLE,))
    robot = FakeRobot(START)
    assert _run(PlanRegrasp(), robot, services) == Status.SUCCESS
    client = writer(keys.CANDIDATES, keys.TARGET_CANDIDATE_ID)
    client.set(keys.TARGET_CANDIDATE_ID, 7)
    client.set(keys.CANDIDATES, [_candidate(7, 1.0, 0.8, at=(0.85, 2.0))])  # still where it was
    see = SeeObjectAgain(budget_s=2.0)
    assert _run(see, robot, services) == Status.FAILURE
    assert writer(keys.ERROR).get(keys.ERROR).code == ErrorCode.NO_TARGET
    client.set(keys.CANDIDATES, [_candidate(3, 0.4, 0.4, at=(6.6, 2.4)), _candidate(7, 1.0, 0.8, at=(6.55, 2.45))])
    assert _run(SeeObjectAgain(), robot, services) == Status.SUCCESS
    assert writer(keys.TARGET_CANDIDATE_ID).get(keys.TARGET_CANDIDATE_ID) == 7
    assert writer(keys.TARGET).get(keys.TARGET).center_xy == (6.55, 2.45)
    assert np.isfinite(robot.base_pose().x)


@pytest.mark.parametrize(("height", "passes"), [(0.45, True), (0.75, False)])
def test_the_load_passes_above_furniture_lower_than_it(height: float, passes: bool) -> None:
    # Held facing the crossing, the board (bottom 0.585 m) passes over a 0.45 m bench along
    # the north wall (0.9 m left beside it: room for the base, not for the 1 m load); a
    # 0.75 m desk there leaves the loaded robot no room.
    services = _corridor((MapBox((6.6, 2.45), (0.4, 1.0, height)),))
    assert _run(PlanCarry(), FakeRobot(Pose2D(3.0, 2.0, 0.0)), services) == (
        Status.SUCCESS if passes else Status.FAILURE
    )


@pytest.mark.parametrize(("boxes", "cleared"), [((TABLE,), True), ((), False)])
def test_an_object_lifted_off_map_furniture_leaves_no_obstacle_behind(boxes: tuple[MapBox, ...], cleared: bool) -> None:
    # Lying on the table it was seen as an obstacle (its overhang too); held now, the cells
    # are free. Lifted off a perceived pedestal, the obstacle there is the pedestal too.
    services = _corridor(boxes)
    held = GraspedObject(
        _candidate(7, 1.0, 0.8, at=TABLE.center),
        OrientedBox((AHEAD, 0.0, 0.6), (1.0, 0.8, 0.03)),
        {JointGroup.LEFT_GRIPPER: 0.16, JointGroup.RIGHT_GRIPPER: 0.16},
        AHEAD,
    )
    services.costmap.obstacles[services.costmap.grid.world_to_cell(6.6, 2.1)] = True  # the overhang, seen
    behaviour = PlanCarry()
    setup(behaviour, FakeRobot(START), services)
    planning = lifted_off(behaviour, services.costmap, held)
    assert planning.obstacles[services.costmap.grid.world_to_cell(6.6, 2.1)] == (not cleared)
    assert services.costmap.obstacles[services.costmap.grid.world_to_cell(6.6, 2.1)]  # the shared map keeps it
