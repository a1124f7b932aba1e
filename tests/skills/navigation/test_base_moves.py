"""Short straight base moves beside objects: backing off, and shifting to a refined drop pose."""

from __future__ import annotations

import numpy as np
import pytest

from bt_envtool.geometry import Pose2D, rectangle_corners
from bt_envtool.skills.map.costmap import LayeredCostmap
from bt_envtool.skills.map.grid import GridSpec
from bt_envtool.skills.navigation.base_moves import free_backing_distance, shift_clear

GRID = GridSpec.covering(6.0, 4.0, 0.05)
START = Pose2D(2.0, 2.0, 0.0)  # the base's rectangle spans x 1.67 .. 2.33
HOLE = rectangle_corners((3.05, 2.0), (0.5, 3.9), 0.0)  # x 2.8 .. 3.3


def _floor(*obstacles_xy: tuple[float, float]) -> LayeredCostmap:
    costmap = LayeredCostmap(GRID, np.zeros(GRID.shape, dtype=bool))
    costmap.scanned[:] = True
    for x, y in obstacles_xy:
        costmap.obstacles[GRID.world_to_cell(x, y)] = True
    return costmap


def test_a_short_shift_over_free_floor_is_clear_and_one_into_the_obstruction_is_not() -> None:
    costmap = _floor()
    assert shift_clear(costmap, START, Pose2D(2.3, 2.0, 0.0), HOLE)  # front at 2.63 + 2 cm
    assert not shift_clear(costmap, START, Pose2D(2.5, 2.0, 0.0), HOLE)  # front at 2.83: in the hole


def test_what_the_base_stands_beside_now_does_not_stop_it_and_what_lies_ahead_does() -> None:
    costmap = _floor((2.32, 2.0), (2.55, 2.0))  # one under its front edge now, one 0.2 m ahead
    assert shift_clear(costmap, START, Pose2D(1.9, 2.0, 0.0), HOLE)  # back, away from both
    assert not shift_clear(costmap, START, Pose2D(2.25, 2.0, 0.0), HOLE)


def test_backing_off_stops_short_of_an_obstacle_behind() -> None:
    costmap = _floor((1.2, 2.0))
    assert free_backing_distance(costmap, START, 1.0) == pytest.approx(0.4, abs=0.051)
