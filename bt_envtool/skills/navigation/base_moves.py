"""Short straight base moves next to objects, where ordinary planning cannot go: backing
off after a drop. (Docking at a grasp stance, and choosing which end of an object to dock
at, are :mod:`bt_envtool.skills.manipulation.grasp_stance`.)

The global planner keeps the body disc (0.47 m + padding) off every obstacle, but the
grasp stance puts the base front 4.6 cm from the board; these checks use the base's real
rectangle instead, along a straight segment. Pure; units metres, radians, world frame.
"""

from __future__ import annotations

import math

import numpy as np

from bt_envtool.geometry import Pose2D, points_in_convex_polygon
from bt_envtool.robot_model import base_footprint_world
from bt_envtool.skills.map.costmap import LayeredCostmap


def free_backing_distance(
    costmap: LayeredCostmap, pose: Pose2D, distance: float, margin: float = 0.02, step: float = 0.05
) -> float:
    """How far [m] (up to ``distance``) the base can back straight out from ``pose`` with its
    rectangle (grown by ``margin``) staying off lethal cells it does not already cover
    (unscanned counts as lethal; what it stands next to now, a docked edge, does not)."""
    cells = costmap.lethal_points()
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
