"""Grasp stance: where the base stands to pinch a board, and which end of it to dock at."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from bt_envtool.errors import InvalidCandidate
from bt_envtool.skills.manipulation.grasp_geometry import BoxEstimate, GraspConfig
from bt_envtool.skills.manipulation.grasp_stance import approach_yaws, choose_stance, grasp_stance, stance_options
from bt_envtool.skills.map.costmap import LayeredCostmap
from bt_envtool.skills.map.grid import GridSpec

BOARD = BoxEstimate(center_xy=(3.5, 5.5), yaw=math.pi / 2, length=1.0, width=0.8, thickness=0.03, top_height=0.48)
GRID = GridSpec.covering(8.0, 10.0, 0.05)


def _scanned_floor(*obstacles_xy: tuple[float, float]) -> LayeredCostmap:
    """An empty, fully scanned floor with one obstacle cell at each of ``obstacles_xy``."""
    costmap = LayeredCostmap(GRID, np.zeros(GRID.shape, dtype=bool))
    costmap.scanned[:] = True
    for x, y in obstacles_xy:
        costmap.obstacles[GRID.world_to_cell(x, y)] = True
    return costmap


def test_base_faces_along_the_length_with_the_near_edge_clear_of_the_base_front():
    stance = grasp_stance(BOARD, math.pi / 2)
    c = GraspConfig()
    base = stance.base_pose
    assert base.yaw == pytest.approx(math.pi / 2)
    # The base centre stands on the board's axis, near_edge_ahead before its near edge (y = 5.0).
    assert base.x == pytest.approx(3.5)
    assert base.y == pytest.approx(5.0 - c.near_edge_ahead)
    assert base.y + 0.334 < 5.0  # the base front stays short of the board
    assert stance.approach_pose.y == pytest.approx(base.y - c.approach_distance)
    assert stance.object_ahead == pytest.approx(c.near_edge_ahead + 0.5)


def test_both_ends_of_the_length_axis_are_offered():
    a, b = approach_yaws(BOARD)
    assert abs(math.remainder(a - b, 2 * math.pi)) == pytest.approx(math.pi)


def test_the_end_whose_dock_is_blocked_is_not_chosen():
    # The dock to the lower end runs from y = 4.02 to 4.62 on x = 3.5; a crate stands on it.
    stance = choose_stance(_scanned_floor((3.5, 4.3)), BOARD, crossing_yaw=math.pi / 2)
    assert stance.base_pose.yaw == pytest.approx(-math.pi / 2)
    assert stance.base_pose.y == pytest.approx(6.0 + GraspConfig().near_edge_ahead)


def test_with_both_docks_clear_the_end_facing_the_crossing_is_chosen():
    for crossing_yaw in (math.pi / 2, -math.pi / 2):
        stance = choose_stance(_scanned_floor(), BOARD, crossing_yaw)
        assert stance.base_pose.yaw == pytest.approx(crossing_yaw)


def _distance_said(message: str, what: str, end: str) -> float:
    """The distance [m] the message gives for ``what`` beyond ``end``."""
    found = re.search(rf"{what} ([0-9.]+) m beyond the {end} end", message)
    assert found, message
    return float(found.group(1))


def test_with_both_docks_blocked_no_stance_is_chosen_and_the_message_says_what_blocks_each_end():
    # The board spans y = 5.0 (south end) .. 6.0 (north end); obstacle cells centred at
    # y = 4.275 and 6.725.
    with pytest.raises(InvalidCandidate, match="both ends blocked") as caught:
        choose_stance(_scanned_floor((3.525, 4.275), (3.525, 6.725)), BOARD, crossing_yaw=None)
    message = str(caught.value)
    assert _distance_said(message, "an obstacle", "south") == pytest.approx(0.725, abs=0.006)
    assert _distance_said(message, "an obstacle", "north") == pytest.approx(0.725, abs=0.006)
    assert caught.value.details["verdict"] == "no_stance"


def test_a_wall_and_unseen_floor_are_named_as_such():
    costmap = _scanned_floor((3.525, 6.725))  # an obstacle beyond the north end, and nearer:
    costmap.static[GRID.world_to_cell(3.525, 4.525)] = True
    costmap.scanned[GRID.world_to_cell(3.625, 6.275)] = False
    with pytest.raises(InvalidCandidate) as caught:
        choose_stance(costmap, BOARD, crossing_yaw=0.0)
    message = str(caught.value)
    assert _distance_said(message, "a wall or mapped furniture", "south") == pytest.approx(0.475, abs=0.006)
    assert _distance_said(message, "floor not seen yet", "north") == pytest.approx(0.275, abs=0.006)


def test_an_end_blocked_only_by_floor_not_seen_yet_is_a_stance_when_no_end_is_clear():
    # A strip beside the board no view has covered yet: the approach will look at it and
    # the dock checks again; refusing the board for it would give up a good object.
    costmap = _scanned_floor()
    costmap.static[GRID.world_to_cell(3.525, 4.525)] = True  # the south end: a wall
    costmap.scanned[GRID.world_to_cell(3.625, 6.275)] = False
    stance = choose_stance(costmap, BOARD, crossing_yaw=math.pi / 2)
    assert stance.base_pose.yaw == pytest.approx(-math.pi / 2)  # docks at the north end


def test_a_clear_end_is_preferred_to_one_over_floor_not_seen_yet():
    costmap = _scanned_floor()
    costmap.scanned[GRID.world_to_cell(3.625, 4.725)] = False  # under the south dock
    stance = choose_stance(costmap, BOARD, crossing_yaw=math.pi / 2)  # the south end faces the crossing
    assert stance.base_pose.yaw == pytest.approx(-math.pi / 2)  # but the north end is seen clear


def test_stances_are_ranked_by_the_carry_they_lead_to_before_the_turn() -> None:
    # Both docks clear; the south end faces the crossing, but only the north one leads on.
    costmap = _scanned_floor()
    stance = choose_stance(costmap, BOARD, math.pi / 2, leads_on=lambda s: s.base_pose.yaw < 0)
    assert stance.base_pose.yaw == pytest.approx(-math.pi / 2)
    # Where both lead on (or neither does), the turn decides as before.
    for leads in (True, False):
        stance = choose_stance(costmap, BOARD, math.pi / 2, leads_on=lambda s, leads=leads: leads)
        assert stance.base_pose.yaw == pytest.approx(math.pi / 2)


def test_stance_options_are_both_ends_with_a_clear_dock() -> None:
    assert len(stance_options(_scanned_floor(), BOARD)) == 2
    (only,) = stance_options(_scanned_floor((3.5, 4.3)), BOARD)  # a crate on the south dock
    assert only.base_pose.yaw == pytest.approx(-math.pi / 2)
    assert stance_options(_scanned_floor(), BoxEstimate((3.5, 5.5), 0.0, 3.0, 0.8, 0.03, 0.48)) == []  # too long


def test_with_both_ends_blocked_a_side_stance_pinches_the_ends_of_the_length() -> None:
    """gen_s1_0018: a board whose width spans the crossing too, a wall beyond one end and a
    crate beyond the other: the base stands at a side, facing across the board, and the
    hands pinch the ends of its length (1.0 m apart, within the 1.0 m they can hold)."""
    from bt_envtool.skills.manipulation.grasp_geometry import hand_poses, turned

    costmap = _scanned_floor((3.525, 4.275), (3.525, 6.725))
    with pytest.raises(InvalidCandidate, match="both ends blocked"):
        choose_stance(costmap, BOARD, crossing_yaw=None)
    stance = choose_stance(costmap, BOARD, crossing_yaw=0.0, side_config=GraspConfig())
    assert stance.across
    assert stance.base_pose.yaw == pytest.approx(0.0)  # facing east, across the board's length (north)
    c = GraspConfig()
    assert stance.object_ahead == pytest.approx(c.near_edge_ahead + BOARD.width / 2)
    assert stance.base_pose.x == pytest.approx(3.5 - stance.object_ahead) and stance.base_pose.y == pytest.approx(5.5)
    hands = hand_poses(turned(BOARD), stance.base_pose)
    left, right = (hands.grasp[a][:3, 3] for a in sorted(hands.grasp, key=lambda g: g.value))
    assert abs(left[1] - right[1]) == pytest.approx(BOARD.length - 2 * c.grip_inset, abs=1e-6)
    assert hands.held_box.size[:2] == pytest.approx((BOARD.width, BOARD.length))


def test_the_ends_come_before_the_sides_unless_only_a_side_leads_to_a_carry() -> None:
    costmap = _scanned_floor()
    end = choose_stance(costmap, BOARD, crossing_yaw=0.0, side_config=GraspConfig())
    assert not end.across  # both ends clear: an end, even though a side faces the crossing
    side = choose_stance(costmap, BOARD, 0.0, leads_on=lambda s: s.across, side_config=GraspConfig())
    assert side.across and side.base_pose.yaw == pytest.approx(0.0)


def test_a_board_too_long_to_hold_across_has_no_side_stance() -> None:
    long_board = BoxEstimate((3.5, 5.5), math.pi / 2, 1.3, 0.8, 0.03, 0.48)  # 1.3 m between the hands: too wide
    costmap = _scanned_floor((3.525, 4.125), (3.525, 6.875))
    with pytest.raises(InvalidCandidate, match="both ends blocked"):
        choose_stance(costmap, long_board, crossing_yaw=None, side_config=GraspConfig())


def test_the_hands_pinch_across_the_axis_nearest_the_base_heading() -> None:
    from bt_envtool.geometry import wrap_angle
    from bt_envtool.skills.manipulation.grasp_geometry import nearest_axis

    assert nearest_axis(BOARD, math.pi / 2 + 0.3) is BOARD  # facing along its length
    side = nearest_axis(BOARD, 0.2)  # facing across it
    assert (side.length, side.width) == (BOARD.width, BOARD.length)
    assert abs(wrap_angle(side.yaw - BOARD.yaw)) == pytest.approx(math.pi / 2)
