"""The look-ahead footprint check: how far the base's square (and a carried load) can go
along a path at the path's headings before it touches unscanned space, the map or an
obstacle, and which cell it touches first."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from bt_envtool.geometry import Pose2D
from bt_envtool.robot_model import PR2_BASE
from bt_envtool.skills.map.costmap import LayeredCostmap
from bt_envtool.skills.map.footprint import bare_base
from bt_envtool.skills.map.grid import GridSpec
from bt_envtool.skills.navigation.path_clearance import (
    distance_to_traversable,
    free_distance_ahead,
    lookahead_footprint_clear,
)


def _grid_path(corners: list[tuple[float, float]], step: float = 0.05) -> list[Pose2D]:
    """Poses every ``step`` [m] along the polyline, yaw along it (like a planner's output)."""
    pts: list[tuple[float, float]] = []
    for a, b in itertools.pairwise(corners):
        n = max(1, math.ceil(math.dist(a, b) / step))
        pts += [(a[0] + (b[0] - a[0]) * k / n, a[1] + (b[1] - a[1]) * k / n) for k in range(n)]
    pts.append(corners[-1])
    yaws = [math.atan2(q[1] - p[1], q[0] - p[0]) for p, q in itertools.pairwise(pts)]
    yaws.append(yaws[-1] if yaws else 0.0)
    return [Pose2D(x, y, yaw) for (x, y), yaw in zip(pts, yaws, strict=True)]


SCANNED_UP_TO = 3.0  # [m]: cells with centre x below this are scanned


def _half_scanned() -> LayeredCostmap:
    grid = GridSpec.covering(6.0, 2.0, 0.05)
    costmap = LayeredCostmap(grid, np.zeros(grid.shape, dtype=bool))
    gx, _ = grid.cell_centers()
    costmap.scanned[gx < SCANNED_UP_TO] = True
    return costmap


HALF = PR2_BASE.body_length / 2  # [m] the base square's half side


def test_footprint_check_reports_the_first_unknown_cell_and_ignores_the_robots_own_footprint() -> None:
    costmap = _half_scanned()
    path = _grid_path([(0.8, 1.0), (5.2, 1.0)])
    clear, first = lookahead_footprint_clear(costmap, path, 0, 1.0)
    assert clear and first is None
    clear, first = lookahead_footprint_clear(costmap, path, 0, 2.0)
    assert not clear and first is not None
    assert first[0] == pytest.approx(SCANNED_UP_TO + 0.025) and first[1] == pytest.approx(1.0, abs=0.35)
    free, _ = free_distance_ahead(costmap, path, 0, 2.0)
    assert free == pytest.approx(SCANNED_UP_TO - HALF - 0.8, abs=0.03)  # the square's front, not a disc
    # A wall on the path blocks it too.
    gx, gy = costmap.grid.cell_centers()
    costmap.static[(np.abs(gx - 1.8) < 0.05) & (np.abs(gy - 1.0) < 0.05)] = True
    assert not lookahead_footprint_clear(costmap, path, 0, 1.0)[0]
    # Unscanned floor under the robot itself does not block it.
    costmap = _half_scanned()
    costmap.scanned[(np.abs(gx - 0.8) < HALF) & (np.abs(gy - 1.0) < HALF)] = False
    assert not lookahead_footprint_clear(costmap, path, 0, 0.5)[0]
    assert lookahead_footprint_clear(costmap, path, 0, 0.5, robot_pose=Pose2D(0.8, 1.0, 0.0))[0]


def test_an_obstacle_the_base_overlaps_where_the_robot_stands_blocks_only_motion_toward_it() -> None:
    # Docked: an edge 1 cm inside the base's front face (the costmap's cells are coarse).
    costmap = _half_scanned()
    gx, gy = costmap.grid.cell_centers()
    edge_x = 1.5 + HALF - 0.01 + 0.025
    costmap.obstacles[(np.abs(gx - edge_x) < 0.03) & (np.abs(gy - 1.0) < 0.3)] = True
    robot = Pose2D(1.5, 1.0, 0.0)
    away = [Pose2D(p.x, p.y, 0.0) for p in _grid_path([(robot.x, robot.y), (0.6, 1.0)])]  # backing out
    free, first = free_distance_ahead(costmap, away, 0, 0.8, robot_pose=robot)
    assert first is None and free == pytest.approx(0.8)
    toward = _grid_path([(robot.x, robot.y), (2.4, 1.0)])
    free, first = free_distance_ahead(costmap, toward, 0, 0.8, robot_pose=robot)
    assert first is not None and abs(first[0] - edge_x) < 0.05 and free <= 0.05
    # Without the robot's pose, the base there already overlaps it.
    assert free_distance_ahead(costmap, away, 0, 0.8)[1] is not None


def _door(width: float) -> LayeredCostmap:
    """All scanned, a wall across x = 3 with a door of ``width`` [m] centred on y = 1 (cell-aligned)."""
    costmap = _half_scanned()
    costmap.scanned[:] = True
    gx, gy = costmap.grid.cell_centers()
    costmap.static[(np.abs(gx - 3.0) < 0.1) & (np.abs(gy - 1.0) > width / 2)] = True
    return costmap


def test_the_check_places_the_square_at_the_paths_heading() -> None:
    costmap = _door(0.75)
    along = [Pose2D(p.x, p.y, 0.0) for p in _grid_path([(2.0, 1.0), (4.0, 1.0)])]
    assert free_distance_ahead(costmap, along, 0, 2.0)[1] is None  # aligned, the square fits (4 cm a side)
    turned = [Pose2D(p.x, p.y, math.pi / 4) for p in along]
    free, first = free_distance_ahead(costmap, turned, 0, 2.0)
    assert first is not None and abs(first[0] - 3.0) < 0.15  # its diagonal (0.94 m) does not
    # The side corners reach the jambs (|y - 1| > 0.375) where the square's edge does.
    assert free == pytest.approx(2.9 - (HALF * math.sqrt(2.0) - 0.375) - 2.0, abs=0.05)


def test_a_turn_in_place_is_checked_through_its_sweep() -> None:
    costmap = _door(0.75)
    in_door = Pose2D(3.0, 1.0, 0.0)
    turn = [in_door, Pose2D(3.0, 1.0, 0.2), Pose2D(3.0, 1.0, 0.4)]
    free, first = free_distance_ahead(costmap, turn, 0, 1.0)
    assert first is not None and free == 0.0  # 0.2 rad in, a corner already hits the jamb
    assert free_distance_ahead(costmap, turn[:1], 0, 1.0)[1] is None


def test_a_carried_load_is_checked_against_obstacles_but_not_unscanned_floor_or_its_support() -> None:
    from bt_envtool.skills.map.footprint import loaded_base
    from bt_envtool.skills.navigation.carry_planning import load_polygon

    loaded = loaded_base(load_polygon(1.0, 0.8, 0.9))
    costmap = _half_scanned()
    path = [Pose2D(p.x, p.y, 0.0) for p in _grid_path([(0.6, 1.0), (1.2, 1.0)])]
    # The load reaches 1.2 + 1.4 = 2.6 m: short of the unscanned floor (x > 3), which it may
    # pass above anyway; the body's front stops at 1.53 m.
    assert free_distance_ahead(costmap, path, 0, 0.6, loaded)[1] is None
    gx, gy = costmap.grid.cell_centers()
    support = (np.abs(gx - 2.3) < 0.2) & (np.abs(gy - 1.0) < 0.2)
    costmap.obstacles[support] = True
    free, first = free_distance_ahead(costmap, path, 0, 0.6, loaded)
    assert first is not None and free < 0.25  # the load would sweep into the obstacle
    assert free_distance_ahead(costmap, path, 0, 0.6, loaded, load_exempt=support)[1] is None
    assert free_distance_ahead(costmap, path, 0, 0.6, bare_base())[1] is None  # the bare base is far from it


def test_the_base_may_sweep_unscanned_floor_beside_it_but_not_drive_ahead_into_it() -> None:
    """The camera cannot see the floor right beside the base: a turn in place sweeps the
    square's corners over it (as the disc planner's body disc did), and a move may slide the
    body sideways into it, but a move does not drive the front face into it."""
    costmap = _half_scanned()
    gx, gy = costmap.grid.cell_centers()
    robot = Pose2D(1.5, 1.0, 0.0)
    beside = (np.abs(gx - 1.5) < 0.45) & (np.abs(gy - 1.0) < 0.45)  # the disc's reach, not the square
    square = (np.abs(gx - 1.5) < HALF) & (np.abs(gy - 1.0) < HALF)
    costmap.scanned[beside & ~square] = False
    turn = [robot, Pose2D(1.5, 1.0, 0.4), Pose2D(1.5, 1.0, 0.8)]
    assert free_distance_ahead(costmap, turn, 0, 1.0, robot_pose=robot)[1] is None
    assert free_distance_ahead(costmap, turn, 0, 1.0)[1] is not None  # not where it stands
    ahead = [Pose2D(p.x, p.y, 0.0) for p in _grid_path([(1.5, 1.0), (2.5, 1.0)])]
    free, first = free_distance_ahead(costmap, ahead, 0, 1.0, robot_pose=robot)
    assert first is not None and free <= 0.05
    sideways = [Pose2D(1.5, 1.0 + 0.01 * i, 0.0) for i in range(6)]  # 5 cm to the left, heading kept
    assert free_distance_ahead(costmap, sideways, 0, 1.0, robot_pose=robot)[1] is None
    assert free_distance_ahead(costmap, sideways, 0, 1.0)[1] is not None  # not from elsewhere


def test_distance_to_traversable_is_where_the_wheels_support_first_reaches_a_placed_board() -> None:
    grid = GridSpec.covering(6.0, 3.0, 0.05)
    costmap = LayeredCostmap(grid, np.zeros(grid.shape, dtype=bool))
    path = _grid_path([(0.5, 1.5), (5.5, 1.5)])
    assert distance_to_traversable(costmap, path, 0, 3.0) is None, "no board anywhere"
    gx, _ = grid.cell_centers()
    costmap.traversable[(gx > 3.0) & (gx < 3.8)] = True
    front = PR2_BASE.support_half_extents[0]
    d = distance_to_traversable(costmap, path, 0, 4.0)
    assert d is not None and d == pytest.approx(3.0 - front - 0.5, abs=0.03)
    d_lead = distance_to_traversable(costmap, path, 0, 4.0, lead=0.1)
    assert d_lead is not None and d_lead == pytest.approx(d - 0.1, abs=0.03)
    assert distance_to_traversable(costmap, path, 0, 1.0) is None, "beyond the distance checked"
    on = Pose2D(3.2, 1.5, 0.0)
    assert distance_to_traversable(costmap, path, 54, 1.0, robot_pose=on) == 0.0, "standing on it"
