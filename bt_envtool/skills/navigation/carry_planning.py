"""Planning the base while it carries an object: the footprint grows (issue: "planning uses
the footprint with the object").

Held in front, a 1 m board makes the robot 1.7 m long: its circumscribed disc (1.4 m
radius) fits no corridor, so a rotation-invariant footprint cannot work. The PR2's base is
holonomic, so while carrying it *translates at a fixed heading* and turns only in place
where the swept circle is free:

* a translation leg is planned for the exact footprint at that heading: the base rectangle
  against every lethal cell, the object's rectangle against lethal cells except those it is
  lifted above (the support it came from), each a binary dilation with the footprint's
  cell kernel (exact for a fixed heading);
* a rotation happens at a *turn spot*: a cell where the disc swept by the whole footprint is
  free, reachable from the start at the start heading and leading to the goal at the goal
  heading; the spot minimising the straight-line detour is chosen.

Units: metres, radians. Poses in the world frame; footprint polygons in the base frame.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

from bt_envtool.errors import NoPathFound, StartOccupied, UnreachableDropPose
from bt_envtool.geometry import BoolGrid, FloatArray, Pose2D, wrap_angle
from bt_envtool.skills.map.costmap import LayeredCostmap
from bt_envtool.skills.map.grid import GridSpec
from bt_envtool.skills.map.kernels import disc_kernel, footprint_kernel
from bt_envtool.skills.navigation.relaxed_planner import PlannerConfig, RelaxedPath, plan_relaxed

_log = logging.getLogger(__name__)


@dataclass(frozen=True)
class CarryFootprint:
    """The robot with its load, in the base frame.

    Attributes:
        base: polygon (N, 2) of the base body (and arms) [m].
        load: polygon (M, 2) of the carried object [m].
        margin: grown by this on every side when checking [m].
    """

    base: tuple[tuple[float, float], ...]
    load: tuple[tuple[float, float], ...]
    margin: float = 0.05

    @property
    def sweep_radius(self) -> float:
        """Radius [m] of the disc the footprint sweeps turning in place."""
        pts = np.array(self.base + self.load, dtype=float)
        return float(np.max(np.hypot(pts[:, 0], pts[:, 1]))) + self.margin


@dataclass(frozen=True)
class CarryLeg:
    """One leg of a carry route: a translation at a fixed heading, or a turn in place."""

    kind: str  # "translate" | "turn"
    yaw: float  # heading held during a translation, or reached by a turn [rad]
    poses: tuple[Pose2D, ...]  # the path (translate) or the single turn pose


@dataclass(frozen=True)
class CarryRoute:
    legs: tuple[CarryLeg, ...]

    @property
    def length_m(self) -> float:
        total = 0.0
        for leg in self.legs:
            for a, b in zip(leg.poses[:-1], leg.poses[1:], strict=True):
                total += a.distance_to(b)
        return total


def _dilate(mask: BoolGrid, kernel: NDArray[np.uint8]) -> BoolGrid:
    out = cv2.dilate(mask.astype(np.uint8), kernel, borderType=cv2.BORDER_CONSTANT, borderValue=1)
    return out.astype(bool)


def blocked_at_heading(
    costmap: LayeredCostmap,
    footprint: CarryFootprint,
    yaw: float,
    load_exempt: BoolGrid | None = None,
    unscanned_is_lethal: bool = True,
) -> BoolGrid:
    """Configurations whose footprint at heading ``yaw`` overlaps what it may not: the base
    against every lethal cell, the load against lethal cells outside ``load_exempt``."""
    res = costmap.grid.resolution
    lethal = costmap.lethal(unscanned_is_lethal)
    blocked = _dilate(lethal, footprint_kernel(footprint.base, yaw, res, footprint.margin))
    load_lethal = lethal if load_exempt is None else lethal & ~load_exempt
    return blocked | _dilate(load_lethal, footprint_kernel(footprint.load, yaw, res, footprint.margin))


def turn_spots(
    costmap: LayeredCostmap,
    footprint: CarryFootprint,
    load_exempt: BoolGrid | None = None,
    unscanned_is_lethal: bool = True,
) -> BoolGrid:
    """Cells where the footprint can turn in place through any angle."""
    res = costmap.grid.resolution
    lethal = costmap.lethal(unscanned_is_lethal)
    if load_exempt is not None:
        lethal = lethal & ~load_exempt
    return ~_dilate(lethal, disc_kernel(footprint.sweep_radius, res))


def _component_of(free: BoolGrid, cell: tuple[int, int]) -> BoolGrid:
    labels, _ = ndimage.label(free, structure=np.ones((3, 3), dtype=bool))
    lab = labels[cell]
    return labels == lab if lab else np.zeros_like(free)


def _back_out(grid: GridSpec, blocked: BoolGrid, start: Pose2D, distance: float) -> Pose2D | None:
    """The first pose straight behind ``start`` (within ``distance`` [m]) whose cell is free."""
    for back in np.arange(0.0, distance + 1e-9, grid.resolution / 2):
        p = Pose2D(start.x - back * math.cos(start.yaw), start.y - back * math.sin(start.yaw), start.yaw)
        cell = grid.world_to_cell(p.x, p.y)
        if grid.in_bounds(*cell) and not blocked[cell]:
            return p
    return None


def plan_carry_route(
    costmap: LayeredCostmap,
    start: Pose2D,
    goal: Pose2D,
    footprint: CarryFootprint,
    planner: PlannerConfig,
    load_exempt: BoolGrid | None = None,
    heading_tolerance: float = math.radians(2.0),
    back_out: float = 0.3,
) -> CarryRoute:
    """A route for the loaded robot from ``start`` to ``goal`` (both poses with heading):
    translate at the start heading to a turn spot, turn, translate at the goal heading.

    The robot has just docked at the object's support, closer than the planner's margins
    allow: when the start is blocked, the route first backs straight out (up to
    ``back_out`` [m]) to the nearest free pose behind it. Crossing an obstruction while
    carrying is never allowed (the plan must be sound).

    Raises:
        StartOccupied: the loaded footprint does not fit at the start, nor behind it.
        UnreachableDropPose: the loaded footprint does not fit at the goal (the drop pose).
        NoPathFound: no route (no reachable turn spot, or a leg needs an obstruction).
    """
    grid = costmap.grid
    unscanned = planner.unscanned_is_lethal
    b_start = blocked_at_heading(costmap, footprint, start.yaw, load_exempt, unscanned)
    free_start = _back_out(grid, b_start, start, back_out)
    if free_start is None:
        raise StartOccupied(
            f"carry start ({start.x:.2f}, {start.y:.2f}): the loaded footprint overlaps an obstacle there "
            f"and within {back_out:.2f} m behind",
            x=start.x,
            y=start.y,
        )
    prefix = (start,) if free_start != start else ()
    same_heading = abs(wrap_angle(goal.yaw - start.yaw)) <= heading_tolerance
    b_goal = b_start if same_heading else blocked_at_heading(costmap, footprint, goal.yaw, load_exempt, unscanned)
    g_cell = grid.world_to_cell(goal.x, goal.y)
    if not grid.in_bounds(*g_cell) or b_goal[g_cell]:
        raise UnreachableDropPose(
            f"the drop pose ({goal.x:.2f}, {goal.y:.2f}): the robot with its load does not fit there",
            x=goal.x,
            y=goal.y,
        )
    if same_heading:
        leg = _translate(costmap, free_start, goal, start.yaw, b_start, planner, prefix)
        return CarryRoute((leg,))
    clear = costmap.active_obstructions() == 0
    reach_start = _component_of(~b_start & clear, grid.world_to_cell(free_start.x, free_start.y))
    reach_goal = _component_of(~b_goal & clear, g_cell)
    spots = turn_spots(costmap, footprint, load_exempt, unscanned) & reach_start & reach_goal
    if not spots.any():
        raise NoPathFound(
            "no place to turn the carried object around on the way "
            f"from ({start.x:.2f}, {start.y:.2f}) to ({goal.x:.2f}, {goal.y:.2f})"
        )
    spot = _best_spot(grid, spots, start, goal)
    first = _translate(costmap, free_start, Pose2D(spot[0], spot[1], start.yaw), start.yaw, b_start, planner, prefix)
    turn = CarryLeg("turn", goal.yaw, (Pose2D(spot[0], spot[1], goal.yaw),))
    last = _translate(costmap, Pose2D(spot[0], spot[1], goal.yaw), goal, goal.yaw, b_goal, planner)
    return CarryRoute((first, turn, last))


def _best_spot(grid: GridSpec, spots: BoolGrid, start: Pose2D, goal: Pose2D) -> tuple[float, float]:
    xs, ys = grid.cell_centers()
    cost = np.hypot(xs - start.x, ys - start.y) + np.hypot(xs - goal.x, ys - goal.y)
    cost = np.where(spots, cost, np.inf)
    r, c = np.unravel_index(int(np.argmin(cost)), cost.shape)
    return grid.cell_to_world(int(r), int(c))


def _translate(
    costmap: LayeredCostmap,
    start: Pose2D,
    goal: Pose2D,
    yaw: float,
    blocked: BoolGrid,
    planner: PlannerConfig,
    prefix: tuple[Pose2D, ...] = (),
) -> CarryLeg:
    plan: RelaxedPath = plan_relaxed(costmap, start, (goal.x, goal.y), planner, blocked=blocked)
    if not plan.is_sound:
        raise NoPathFound(
            f"carrying from ({start.x:.2f}, {start.y:.2f}) to ({goal.x:.2f}, {goal.y:.2f}) would "
            f"cross obstruction(s) {list(plan.obstruction_ids)}"
        )
    poses = tuple(Pose2D(p.x, p.y, yaw) for p in (*prefix, *plan.poses))
    return CarryLeg("translate", yaw, poses)


def load_polygon(length: float, width: float, ahead: float, hand_clearance: float = 0.06) -> FloatArray:
    """The carried object's rectangle in the base frame: ``length`` along x centred
    ``ahead`` of the base centre, ``width`` across plus the hands outside its edges [m]."""
    hx, hy = length / 2, width / 2 + hand_clearance
    return np.array([[ahead - hx, -hy], [ahead + hx, -hy], [ahead + hx, hy], [ahead - hx, hy]])
