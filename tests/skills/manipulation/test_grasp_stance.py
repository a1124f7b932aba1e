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
