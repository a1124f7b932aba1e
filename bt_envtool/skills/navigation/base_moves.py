"""Short straight base moves next to objects, where ordinary planning cannot go: docking at
a grasp stance, backing off, and choosing which end of an object to dock at.

The global planner keeps the body disc (0.47 m + padding) off every obstacle, but the
grasp stance puts the base front 4.6 cm from the board; these checks use the base's real
rectangle instead, along a straight segment. Pure; units metres, radians, world frame.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from bt_envtool.errors import InvalidCandidate
from bt_envtool.geometry import BoolGrid, FloatArray, Pose2D, points_in_convex_polygon, rectangle_corners, wrap_angle
from bt_envtool.robot_model import base_footprint_world
from bt_envtool.skills.manipulation.grasp_geometry import (
    BoxEstimate,
    GraspConfig,
    GraspStance,
    approach_yaws,
    grasp_stance,
)
from bt_envtool.skills.map.costmap import LayeredCostmap
from bt_envtool.skills.map.grid import GridSpec
from bt_envtool.skills.perception.types import TopFaceBox


def cells_inside(grid: GridSpec, polygon: ArrayLike) -> BoolGrid:
    """Cells whose centres lie in a convex world polygon."""
    xs, ys = grid.cell_centers()
    return points_in_convex_polygon(np.column_stack([xs.ravel(), ys.ravel()]), polygon).reshape(grid.shape)


def object_cells(grid: GridSpec, box: TopFaceBox, margin: float) -> BoolGrid:
    """The cells of an object's footprint grown by ``margin`` [m] (its own cells, and its
    support's, which the base may approach or the carried object pass over)."""
    return cells_inside(
        grid, rectangle_corners(box.center_xy, (box.length + 2 * margin, box.width + 2 * margin), box.yaw)
    )


def _lethal_points(costmap: LayeredCostmap, exempt: BoolGrid | None) -> FloatArray:
    lethal = costmap.lethal(True)
    if exempt is not None:
        lethal = lethal & ~exempt
    xs, ys = costmap.grid.cell_centers()
    return np.column_stack([xs[lethal], ys[lethal]])


def straight_move_clear(
    costmap: LayeredCostmap,
    start: Pose2D,
    end: Pose2D,
    exempt: BoolGrid | None = None,
    margin: float = 0.03,
    step: float = 0.05,
) -> bool:
    """The base rectangle (grown by ``margin``) swept along the segment stays off lethal
    cells (unscanned counts) except the ``exempt`` ones."""
    cells = _lethal_points(costmap, exempt)
    if not len(cells):
        return True
    steps = max(2, math.ceil(start.distance_to(end) / step) + 1)
    for a in np.linspace(0.0, 1.0, steps):
        p = Pose2D(start.x + a * (end.x - start.x), start.y + a * (end.y - start.y), end.yaw)
        if points_in_convex_polygon(cells, base_footprint_world(p, margin)).any():
            return False
    return True


def free_backing_distance(
    costmap: LayeredCostmap, pose: Pose2D, distance: float, margin: float = 0.02, step: float = 0.05
) -> float:
    """How far [m] (up to ``distance``) the base can back straight out from ``pose`` with its
    rectangle (grown by ``margin``) staying off lethal cells it does not already cover
    (unscanned counts as lethal; what it stands next to now, a docked edge, does not)."""
    cells = _lethal_points(costmap, None)
    if not len(cells):
        return distance
    cells = cells[~points_in_convex_polygon(cells, base_footprint_world(pose, margin))]
    free = 0.0
    for back in np.arange(step, distance + 1e-9, step):
        p = Pose2D(pose.x - back * math.cos(pose.yaw), pose.y - back * math.sin(pose.yaw), pose.yaw)
        if points_in_convex_polygon(cells, base_footprint_world(p, margin)).any():
            break
        free = float(back)
    return free


def choose_stance(
    costmap: LayeredCostmap, box: BoxEstimate, crossing_yaw: float | None, config: GraspConfig | None = None
) -> GraspStance:
    """Of the two ends of the object's length axis, the one whose straight dock is clear;
    when both are, the one facing closer to the crossing direction (less turning with the
    load). Raises InvalidCandidate when the object cannot be pinched or neither end can be
    docked at."""
    exempt = object_cells(costmap.grid, box, 0.075)
    options = []
    for yaw in approach_yaws(box):
        stance = grasp_stance(box, yaw, config)
        if straight_move_clear(costmap, stance.approach_pose, stance.base_pose, exempt):
            turn = 0.0 if crossing_yaw is None else abs(wrap_angle(yaw - crossing_yaw))
            options.append((turn, stance))
    if not options:
        raise InvalidCandidate("neither end of the object can be docked at (something stands where the base would go)")
    return min(options, key=lambda o: o[0])[1]
