"""CarryToCrossing (the carry along a planned route) against a fake robot holding a board."""

from __future__ import annotations

import numpy as np
from py_trees.common import Status

from bt_envtool.behaviours import keys
from bt_envtool.behaviours.carry import CarryToCrossing
from bt_envtool.behaviours.motion import GraspedObject
from bt_envtool.errors import ErrorCode
from bt_envtool.geometry import Pose2D
from bt_envtool.robot import JointGroup
from bt_envtool.skills.map.footprint import footprint_mask, loaded_base
from bt_envtool.skills.navigation.carry_planning import CarryRoute, load_polygon
from bt_envtool.skills.perception.boxes import OrientedBox
from tests.behaviours.fakes import FakeRobot, scan_everything, services_for, setup, task, tick, writer
from tests.behaviours.test_tool_use import _candidate

AHEAD = 0.88  # [m] the held board's centre ahead of the base centre
START = Pose2D(1.0, 2.0, 0.0)


class HoldingRobot(FakeRobot):
    """The fingers stay on the board (no slip)."""

    def gripper_in_contact(self, group: JointGroup) -> bool:
        return True


def test_a_carry_stopped_by_floor_it_cannot_see_gives_that_floor_up_and_says_so() -> None:
    """Carrying, the load hides the floor ahead; floor the camera never sees stops the base
    for good. As FollowPath does, after its patience the unscanned floor round the cell
    counts as blocked (never the floor under the robot), so that the carry planned next
    (CarryWithReplans) goes round it instead of stopping before it again."""
    robot, services = HoldingRobot(START), services_for()
    task(services)
    scan_everything(services)
    costmap = services.costmap
    xs, ys = costmap.grid.cell_centers()
    costmap.scanned[(xs > 2.6) & (xs < 3.0) & (np.abs(ys - 2.0) < 0.3)] = False  # a patch on the route
    footprint = loaded_base(load_polygon(1.0, 0.8, AHEAD))
    held = GraspedObject(
        _candidate(7, 1.0, 0.8, at=(START.x + AHEAD, START.y)),
        OrientedBox((AHEAD, 0.0, 0.6), (1.0, 0.8, 0.03)),
        {JointGroup.LEFT_GRIPPER: 0.0, JointGroup.RIGHT_GRIPPER: 0.0},
        AHEAD,
    )
    client = writer(keys.HELD, keys.CARRY_ROUTE)
    client.set(keys.HELD, held)
    client.set(keys.CARRY_ROUTE, CarryRoute(tuple(Pose2D(1.0 + 0.05 * i, 2.0, 0.0) for i in range(61)), footprint))
    carry = CarryToCrossing(blocked_timeout_s=2.0)
    setup(carry, robot, services)
    for _ in range(600):
        if tick(carry, robot, services) != Status.RUNNING:
            break
    error = writer(keys.ERROR).get(keys.ERROR)
    assert carry.status == Status.FAILURE and error.code == ErrorCode.PATH_BLOCKED, error
    assert "taken as blocked" in error.message
    assert costmap.obstacles[(xs > 2.6) & (xs < 3.0) & (np.abs(ys - 2.0) < 0.3)].any()
    under = footprint_mask(costmap.grid, footprint.parts()[0], (robot.base_pose(),))
    assert not costmap.obstacles[under].any()
    assert writer(keys.MAP_VERSION).get(keys.MAP_VERSION) >= 1
