"""The robot's self filter: its boxes cover the base, a carried board and the arms between,
and nothing beyond."""

from __future__ import annotations

import numpy as np
import pytest

from bt_envtool.geometry import Pose2D
from bt_envtool.skills.perception.boxes import OrientedBox, inside_any_box
from bt_envtool.skills.perception.self_filter import robot_self_filter


def test_robot_self_filter_covers_the_base_a_carried_board_and_the_arms_between() -> None:
    base = Pose2D(2.0, 3.0, 0.5)

    def world(x: float, y: float, z: float) -> tuple[float, float, float]:
        wx, wy = base.to_world((x, y))
        return (float(wx), float(wy), z)

    (body,) = robot_self_filter(base)
    assert body.contains(world(0.3, -0.3, 0.35)) and body.contains(world(-0.1, 0.2, 1.3))  # base top, head
    assert not body.contains(world(0.5, 0.0, 0.0)) and not body.contains(world(0.0, 0.0, 1.6))
    held = world(0.9, 0.0, 0.6)
    carried = OrientedBox(held, (0.8, 1.0, 0.03), base.yaw)
    boxes = robot_self_filter(base, carried)
    inside = inside_any_box(np.array([held, world(0.9, 0.55, 0.6), world(0.5, 0.3, 0.8), world(0.9, 0.0, 0.68)]), boxes)
    assert inside.all()  # the board, a gripper on its edge, a forearm, a wrist above it
    assert not inside_any_box(np.array([world(0.9, 0.0, 0.0), world(1.5, 0.0, 0.6)]), boxes).any()  # floor, beyond


def test_a_box_of_negative_size_is_refused() -> None:
    with pytest.raises(ValueError):
        OrientedBox((0.0, 0.0, 0.0), (-1.0, 1.0, 1.0))


def test_a_carried_boards_drooping_far_end_is_the_robot_and_the_floor_under_it_is_not() -> None:
    """gen_s1_0017: pinched at its near corners, a 0.98 m board held at 0.69 m showed its far
    end at 0.59 m and lower while driving; those points, outside the box grown by the grip
    margin alone, became obstacles on the drop stance, under the board where the camera
    never sees the floor again."""
    base = Pose2D(3.875, 4.5, -1.5708)

    def world(x: float, y: float, z: float) -> tuple[float, float, float]:
        wx, wy = base.to_world((x, y))
        return (float(wx), float(wy), z)

    carried = OrientedBox(world(0.92, 0.0, 0.69), (0.98, 0.9, 0.035), base.yaw)
    boxes = robot_self_filter(base, carried)
    far_end = np.array([world(1.40, 0.0, z) for z in (0.59, 0.55, 0.50)])  # drooped 0.10-0.19 m
    assert inside_any_box(far_end, boxes).all()
    under = np.array([world(1.3, 0.0, 0.02), world(1.3, 0.3, 0.25)])  # floor, a low obstacle under it
    assert not inside_any_box(under, boxes).any()
    # the arms' box still starts at the held board's bottom: a 0.45 m obstacle in front of the base is seen
    assert not inside_any_box(np.array([world(0.40, 0.0, 0.45)]), boxes).any()
