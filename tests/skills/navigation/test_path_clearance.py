"""The look-ahead footprint check: how far the body disc can go along a path before it
touches unscanned space, the map or an obstacle, and which cell it touches first."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from bt_envtool.geometry import Pose2D
from bt_envtool.robot_model import PR2_BASE
from bt_envtool.skills.map.costmap import LayeredCostmap
from bt_envtool.skills.map.grid import GridSpec
from bt_envtool.skills.navigation.path_clearance import free_distance_ahead, lookahead_footprint_clear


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


def test_footprint_check_reports_the_first_unknown_cell_and_ignores_the_robots_own_footprint() -> None:
    costmap = _half_scanned()
    path = _grid_path([(0.8, 1.0), (5.2, 1.0)])
    clear, first = lookahead_footprint_clear(costmap, path, 0, 1.0, PR2_BASE.body_radius)
    assert clear and first is None
    clear, first = lookahead_footprint_clear(costmap, path, 0, 2.0, PR2_BASE.body_radius)
    assert not clear and first is not None
    assert first[0] == pytest.approx(SCANNED_UP_TO + 0.025) and first[1] == pytest.approx(1.0, abs=0.05)
    free, _ = free_distance_ahead(costmap, path, 0, 2.0, PR2_BASE.body_radius)
    assert free == pytest.approx(SCANNED_UP_TO - PR2_BASE.body_radius - 0.8, abs=0.03)
    # A wall on the path blocks it too.
    gx, gy = costmap.grid.cell_centers()
    costmap.static[(np.abs(gx - 1.8) < 0.05) & (np.abs(gy - 1.0) < 0.05)] = True
    assert not lookahead_footprint_clear(costmap, path, 0, 1.0, PR2_BASE.body_radius)[0]
    # Unscanned floor under the robot itself does not block it.
    costmap = _half_scanned()
    costmap.scanned[(np.hypot(gx - 0.8, gy - 1.0) < 0.5)] = False
    assert not lookahead_footprint_clear(costmap, path, 0, 0.5, PR2_BASE.body_radius)[0]
    assert lookahead_footprint_clear(costmap, path, 0, 0.5, PR2_BASE.body_radius, robot_xy=(0.8, 1.0))[0]


def test_an_obstacle_the_disc_overlaps_where_the_robot_stands_blocks_only_motion_toward_it() -> None:
    # Docked: an edge 2 cm off the base's front face lies inside the (conservative) disc.
    costmap = _half_scanned()
    gx, gy = costmap.grid.cell_centers()
    edge_x = 1.5 + PR2_BASE.body_length / 2 + 0.02
    costmap.obstacles[(np.abs(gx - edge_x) < 0.03) & (np.abs(gy - 1.0) < 0.3)] = True
    robot = (1.5, 1.0)
    away = _grid_path([robot, (0.6, 1.0)])
    free, first = free_distance_ahead(costmap, away, 0, 0.8, PR2_BASE.body_radius, robot_xy=robot)
    assert first is None and free == pytest.approx(0.8)
    toward = _grid_path([robot, (2.4, 1.0)])
    free, first = free_distance_ahead(costmap, toward, 0, 0.8, PR2_BASE.body_radius, robot_xy=robot)
    assert first is not None and abs(first[0] - edge_x) < 0.05 and free <= 0.05
    # Without the robot's position, the disc there already overlaps it.
    assert free_distance_ahead(costmap, away, 0, 0.8, PR2_BASE.body_radius)[1] is not None
