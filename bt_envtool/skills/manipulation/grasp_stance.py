"""Where the base stands to pinch an object (paper IV-D): the stance at either end of the
object's length axis (:func:`grasp_stance`, :func:`approach_yaws`), and which end to dock
at (:func:`choose_stance`).

The base faces along the object's length, ``near_edge_ahead`` (:class:`GraspConfig`) short
of its near edge, and reaches that pose by a straight dock from an approach pose behind
it. The global planner keeps the body disc (0.47 m + padding) off every obstacle, but the
stance puts the base front 4.6 cm from the board, so the dock is checked with the base's
real rectangle (:func:`base_footprint_world`) along the straight segment
(:func:`straight_move_clear`), the object's own cells and its support's exempt
(:func:`object_cells`).

Pure. Units: metres, radians; world frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from bt_envtool.errors import InvalidCandidate
from bt_envtool.geometry import BoolGrid, Pose2D, points_in_convex_polygon, rectangle_corners, wrap_angle
from bt_envtool.robot_model import base_footprint_world
from bt_envtool.skills.manipulation.grasp_geometry import BoxEstimate, GraspConfig, check_graspable
from bt_envtool.skills.map.costmap import LayeredCostmap
from bt_envtool.skills.map.grid import GridSpec


@dataclass(frozen=True)
class GraspStance:
    """Where the base stands for an edge pinch (world frame).

    Attributes:
        base_pose: the base pose for the grasp, facing along the object's length.
        approach_pose: ``approach_distance`` straight behind it: where navigation ends and
            the straight dock starts.
        object_ahead: base centre to the object's centre along the base x [m].
    """

    base_pose: Pose2D
    approach_pose: Pose2D
    object_ahead: float


def approach_yaws(box: BoxEstimate) -> tuple[float, float]:
    """The two base headings that face along the object's length axis."""
    return (wrap_angle(box.yaw), wrap_angle(box.yaw + math.pi))


def grasp_stance(box: BoxEstimate, base_yaw: float, config: GraspConfig | None = None) -> GraspStance:
    """Where to stand to pinch ``box`` with the base heading ``base_yaw`` [rad] (one of
    :func:`approach_yaws`). Raises :class:`InvalidCandidate` when it cannot be pinched."""
    c = config or GraspConfig()
    check_graspable(box, c)
    ahead = c.near_edge_ahead + box.length / 2
    u = np.array([math.cos(base_yaw), math.sin(base_yaw)])
    base_xy = np.asarray(box.center_xy) - ahead * u
    approach_xy = base_xy - c.approach_distance * u
    yaw = wrap_angle(base_yaw)
    return GraspStance(
        Pose2D(float(base_xy[0]), float(base_xy[1]), yaw),
        Pose2D(float(approach_xy[0]), float(approach_xy[1]), yaw),
        ahead,
    )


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
    cells = costmap.lethal_points(exempt)
    if not len(cells):
        return True
    steps = max(2, math.ceil(start.distance_to(end) / step) + 1)
    for a in np.linspace(0.0, 1.0, steps):
        p = Pose2D(start.x + a * (end.x - start.x), start.y + a * (end.y - start.y), end.yaw)
        if points_in_convex_polygon(cells, base_footprint_world(p, margin)).any():
            return False
    return True


def object_cells(grid: GridSpec, box: BoxEstimate, margin: float) -> BoolGrid:
    """The cells of an object's footprint grown by ``margin`` [m] (its own cells, and its
    support's, which the base may approach or the carried object pass over)."""
    return cells_inside(
        grid, rectangle_corners(box.center_xy, (box.length + 2 * margin, box.width + 2 * margin), box.yaw)
    )


def cells_inside(grid: GridSpec, polygon: ArrayLike) -> BoolGrid:
    """Cells whose centres lie in a convex world polygon."""
    xs, ys = grid.cell_centers()
    return points_in_convex_polygon(np.column_stack([xs.ravel(), ys.ravel()]), polygon).reshape(grid.shape)
