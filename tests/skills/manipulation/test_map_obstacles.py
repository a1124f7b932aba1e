"""The static map's walls and furniture near the base, as the arms' obstacles (base frame)."""

from __future__ import annotations

import math

import pytest

from bt_envtool.geometry import Pose2D
from bt_envtool.scenario import MapBox, Wall
from bt_envtool.skills.manipulation.map_obstacles import map_obstacles_near


def test_walls_within_reach_are_clipped_to_it_and_put_in_the_base_frame() -> None:
    base = Pose2D(1.0, 5.0, math.pi / 2)  # facing +y: the base's left is world -x
    walls = [
        Wall((0.0, 0.0), (0.0, 10.0), 0.1),  # 1 m to the left: the 2.24 m of it within reach
        Wall((5.0, 0.0), (5.0, 10.0), 0.1),  # 4 m away: left out
    ]
    (wall,) = map_obstacles_near(base, walls, [], 1.2, reach=1.5)
    assert wall.center == pytest.approx((0.0, 1.0, 0.6))  # straight to the left, at half height
    assert wall.size == pytest.approx((2 * math.sqrt(1.5**2 - 1.0**2), 0.1, 1.2))
    assert abs(math.sin(wall.yaw)) < 1e-9  # along the base's heading


def test_map_boxes_near_the_base_are_kept_and_far_ones_left_out() -> None:
    base = Pose2D(0.0, 0.0, 0.0)
    near, far = MapBox((1.0, 0.5), (0.4, 0.4, 0.75), 0.3), MapBox((6.0, 0.0), (0.9, 0.9, 0.75))
    (box,) = map_obstacles_near(base, [], [near, far], 1.2)
    assert box.center == pytest.approx((1.0, 0.5, 0.375)) and box.size == pytest.approx((0.4, 0.4, 0.75))
    assert box.yaw == pytest.approx(0.3)
