"""Grasp geometry: where the hands go for the edge pinch, from a perceived box, and which
boxes the arms cannot pinch."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bt_envtool.errors import InvalidCandidate, ManipulationError
from bt_envtool.geometry import Pose2D
from bt_envtool.robot import JointGroup
from bt_envtool.skills.manipulation.grasp_geometry import BoxEstimate, GraspConfig, hand_poses
from bt_envtool.skills.manipulation.grasp_stance import grasp_stance

BOARD = BoxEstimate(center_xy=(3.5, 5.5), yaw=math.pi / 2, length=1.0, width=0.8, thickness=0.03, top_height=0.48)


def test_hands_pinch_the_side_edges_at_mid_thickness_pointing_forward():
    base = grasp_stance(BOARD, math.pi / 2).base_pose
    hands = hand_poses(BOARD, base)
    for arm, side in ((JointGroup.LEFT_ARM, 1.0), (JointGroup.RIGHT_ARM, -1.0)):
        grasp, pre, lift = hands.grasp[arm], hands.pregrasp[arm], hands.lift[arm]
        assert side * grasp[1, 3] == pytest.approx(0.4 - 0.025)  # inside the edge
        assert side * pre[1, 3] > 0.4 + 0.05  # 5+ cm outside the edge
        assert grasp[0, 3] == pytest.approx(GraspConfig().near_edge_ahead + GraspConfig().grip_along)
        assert grasp[2, 3] == pytest.approx(0.465)  # middle of the 3 cm board
        assert lift[2, 3] - grasp[2, 3] == pytest.approx(0.15)
        np.testing.assert_allclose(grasp[:3, 0], [1, 0, 0], atol=1e-12)  # pointing forward
        np.testing.assert_allclose(grasp[:3, 1], [0, 0, 1], atol=1e-12)  # jaws vertical


def test_hands_follow_the_object_when_the_base_docked_off_its_mark():
    base = grasp_stance(BOARD, math.pi / 2).base_pose
    off = Pose2D(base.x + 0.02, base.y - 0.01, base.yaw + math.radians(3))
    hands = hand_poses(BOARD, off)
    for arm in (JointGroup.LEFT_ARM, JointGroup.RIGHT_ARM):
        # Back in the world the grasp point still sits just inside the board's side edge.
        g = hands.grasp[arm][:3, 3]
        world = off.to_world(g[:2])
        assert abs(abs(world[0] - 3.5) - (0.4 - 0.025)) < 1e-9
        assert world[1] == pytest.approx(5.0 + GraspConfig().grip_along)
        # and the pads point along the board, whatever the base heading.
        direction = np.arctan2(hands.grasp[arm][1, 0], hands.grasp[arm][0, 0]) + off.yaw
        assert math.remainder(direction - math.pi / 2, 2 * math.pi) == pytest.approx(0.0, abs=1e-9)


def test_no_pinch_is_planned_across_the_length_of_a_board_the_base_stands_beside():
    # The stance faced along what a first, partial view took for the length (here the
    # board's width); seen whole from the stance, the length axis lies across the base.
    beside = Pose2D(BOARD.center_xy[0] - 0.8, BOARD.center_xy[1], 0.0)
    with pytest.raises(ManipulationError, match="90 deg off the base heading"):
        hand_poses(BOARD, beside)
    # Docked 10 degrees off the length axis, the hands still go to the side edges.
    stance = grasp_stance(BOARD, math.pi / 2).base_pose
    turned = Pose2D(stance.x, stance.y, stance.yaw + math.radians(10.0))
    hands = hand_poses(BOARD, turned)
    for arm, side in ((JointGroup.LEFT_ARM, -1.0), (JointGroup.RIGHT_ARM, 1.0)):  # left is west here
        world = turned.to_world(hands.grasp[arm][:2, 3])
        assert side * (world[0] - 3.5) == pytest.approx(0.4 - 0.025)


@pytest.mark.parametrize(
    ("box", "fragment"),
    [
        (BoxEstimate((1, 1), 0.0, 1.0, 0.8, 0.03, 0.03), "too low"),
        (BoxEstimate((1, 1), 0.0, 1.0, 1.4, 0.03, 0.48), "too wide"),
        (BoxEstimate((1, 1), 0.0, 2.5, 0.8, 0.03, 0.48), "too long"),
        (BoxEstimate((1, 1), 0.0, 0.4, 0.35, 0.30, 0.60), "too thick"),
        (BoxEstimate((1, 1), 0.0, 0.0, 0.8, 0.03, 0.48), "degenerate"),
        (BoxEstimate((1, 1), 0.0, float("nan"), 0.8, 0.03, 0.48), "non-finite"),
    ],
)
def test_objects_out_of_reach_are_refused_with_a_reason(box, fragment):
    with pytest.raises(InvalidCandidate, match=fragment):
        grasp_stance(box, 0.0)
