"""Short straight base moves next to objects, where ordinary planning cannot go: backing
off after a drop, shifting to a refined drop pose. (Docking at a grasp stance, and
choosing which end of an object to dock at, are :mod:`bt_envtool.skills.manipulation.grasp_stance`.)

The global planner keeps the body disc (0.47 m + padding) off every obstacle, but the
grasp stance puts the base front 4.6 cm from the board; these checks use the base's real
rectangle instead, along a straight segment. Pure; units metres, radians, world frame.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from bt_envtool.geometry import FloatArray, Pose2D, convex_polygons_overlap, points_in_convex_polygon
from bt_envtool.robot_model import base_footprint_world
from bt_envtool.skills.map.costmap import LayeredCostmap


def free_backing_distance(
    costmap: LayeredCostmap, pose: Pose2D, distance: float, margin: float = 0.02, step: float = 0.05
) -> float:
    """How far [m] (up to ``distance``) the base can back straight out from ``pose`` with its
    rectangle (grown by ``margin``) staying off lethal cells it does not already cover
    (unscanned counts as lethal; what it stands next to now, a docked edge, does not)."""
    cells = _lethal_not_under(costmap, pose, margin)
    if not len(cells):
        return distance
    free = 0.0
    for back in np.arange(step, distance + 1e-9, step):
        p = Pose2D(pose.x - back * math.cos(pose.yaw), pose.y - back * math.sin(pose.yaw), pose.yaw)
        if points_in_convex_polygon(cells, base_footprint_world(p, margin)).any():
            break
        free = float(back)
    return free


def shift_clear(costmap: LayeredCostmap, start: Pose2D, goal: Pose2D, avoid: ArrayLike, margin: float = 0.02) -> bool:
    """Whether the base's rectangle (grown by ``margin``) at ``goal``, a short shift from
    ``start``, stays off lethal cells it does not cover at ``start`` (unscanned counts)
    and off the convex polygon ``avoid`` [m] (an obstruction it must not stand in)."""
    footprint = base_footprint_world(goal, margin)
    cells = _lethal_not_under(costmap, start, margin)
    if len(cells) and points_in_convex_polygon(cells, footprint).any():
        return False
    return not convex_polygons_overlap(footprint, np.asarray(avoid, dtype=float))


def _lethal_not_under(costmap: LayeredCostmap, pose: Pose2D, margin: float) -> FloatArray:
    """Lethal cell centres [m] (unscanned included) outside the base's rectangle at ``pose``:
    what the base stands next to now, a docked edge, does not stop it moving away."""
    cells = costmap.lethal_points()
    return cells[~points_in_convex_polygon(cells, base_footprint_world(pose, margin))] if len(cells) else cells
