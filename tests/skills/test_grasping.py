"""Grasp geometry: where the base stands and where the hands go, from a perceived box."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bt_envtool.errors import InvalidCandidate
from bt_envtool.robot import JointGroup
from bt_envtool.skills.grasping import BoxEstimate, GraspConfig, approach_yaws, grasp_geometry

BOARD = BoxEstimate(center_xy=(3.5, 5.5), yaw=math.pi / 2, length=1.0, width=0.8, thickness=0.03, top_height=0.48)


def test_base_faces_along_the_length_with_the_near_edge_clear_of_the_base_front():
    g = grasp_geometry(BOARD, math.pi / 2)
    c = GraspConfig()
    assert g.base_pose_world.yaw == pytest.approx(math.pi / 2)
    # The base centre stands on the board's axis, near_edge_ahead before its near edge (y = 5.0).
    assert g.base_pose_world.x == pytest.approx(3.5)
    assert g.base_pose_world.y == pytest.approx(5.0 - c.near_edge_ahead)
    # Base front (0.334 ahead) stays short of the board.
    assert g.base_pose_world.y + 0.334 < 5.0
    # The approach pose lies straight behind.
    assert g.approach_pose_world.y == pytest.approx(g.base_pose_world.y - c.approach_distance)


def test_hands_pinch_the_side_edges_at_mid_thickness_pointing_forward():
    g = grasp_geometry(BOARD, math.pi / 2)
    for arm, side in ((JointGroup.LEFT_ARM, 1.0), (JointGroup.RIGHT_ARM, -1.0)):
        grasp, pre, lift = g.grasp[arm], g.pregrasp[arm], g.lift[arm]
        assert side * grasp[1, 3] == pytest.approx(0.4 - 0.025)  # inside the edge
        assert side * pre[1, 3] > 0.4 + 0.05  # 5+ cm outside the edge
        assert grasp[2, 3] == pytest.approx(0.465)  # middle of the 3 cm board
        assert lift[2, 3] - grasp[2, 3] == pytest.approx(0.15)
        np.testing.assert_allclose(grasp[:3, 0], [1, 0, 0])  # pointing forward
        np.testing.assert_allclose(grasp[:3, 1], [0, 0, 1])  # jaws vertical
    assert g.object_ahead == pytest.approx(GraspConfig().near_edge_ahead + 0.5)


def test_both_ends_of_the_length_axis_are_offered():
    a, b = approach_yaws(BOARD)
    assert abs(math.remainder(a - b, 2 * math.pi)) == pytest.approx(math.pi)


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
        grasp_geometry(box, 0.0)
