"""Planning the base while it carries an object: the footprint grows (issue: "planning uses
the footprint with the object").

Held in front, a 1 m board makes the robot 1.7 m long, so no rotation-invariant footprint
fits a corridor. The carry is planned by the footprint planner
(:mod:`~bt_envtool.skills.navigation.footprint_planner`) with the loaded footprint
(:func:`~bt_envtool.skills.map.footprint.loaded_base`: the base's rectangle and the load's
rectangle ahead of it): the loaded robot turns wherever its swept footprint fits (in
place, or spread along the way where there is room), the load passes above the cells of
the support it came from (``load_exempt``), obstructions are hard (never carried across),
and the route ends at the drop pose at its exact heading (the crossing direction).

The robot has just docked at the object's support, closer than the planner's margin
allows: when the start is blocked, the route first backs straight out to the nearest pose
behind it where the footprint fits.

Where the loaded robot does not fit at the drop pose (a crossing beside a wall, the elbows
holding a wide board), :func:`slide_drop_pose` slides the crossing sideways, along the
obstruction's edge, to the nearest place where it fits and the crossing is no longer.

Units: metres, radians. Poses in the world frame; footprint polygons in the base frame.
"""

from __future__ import annotations

import itertools
import logging
import math
from dataclasses import dataclass, field, replace

import numpy as np

from bt_envtool.errors import GoalOccupied, NoPathFound, PlanningTimeout, StartOccupied, UnreachableDropPose
from bt_envtool.geometry import BoolGrid, FloatArray, Pose2D
from bt_envtool.skills.map.costmap import LayeredCostmap
from bt_envtool.skills.map.footprint import Footprint, footprint_mask, pose_is_free
from bt_envtool.skills.navigation.footprint_planner import plan_footprint, start_lattice_poses
from bt_envtool.skills.navigation.planner_types import PlannerConfig
from bt_envtool.skills.perception.polygons import convex_hull_xy

_log = logging.getLogger(__name__)


@dataclass(frozen=True)
class CarryRoute:
    """A route for the loaded robot.

    Attributes:
        poses: the path, each pose with the heading to hold there (a footprint path:
            a turn in place is a run of poses at one position); the last is the drop pose.
        footprint: the loaded footprint it was planned for (margin included).
        load_exempt: the cells the load may pass above (None: none).
        over_seen_floor: planned with the wheels on seen floor only (``seen_floor_first``).
    """

    poses: tuple[Pose2D, ...]
    footprint: Footprint
    load_exempt: BoolGrid | None = field(default=None, compare=False)
    over_seen_floor: bool = False

    @property
    def length_m(self) -> float:
        """Length [m] of the polyline through the poses."""
        return sum(a.distance_to(b) for a, b in itertools.pairwise(self.poses))

    @property
    def turns_in_place(self) -> int:
        """How many times the route turns standing (runs of poses at one position)."""
        p = self.poses
        same = [a.distance_to(b) < 1e-9 for a, b in itertools.pairwise(p)]
        return sum(1 for i, s in enumerate(same) if s and (i == 0 or not same[i - 1]))


def carry_config(planner: PlannerConfig, footprint: Footprint) -> PlannerConfig:
    """``planner`` set for carrying ``footprint``: obstructions hard, the goal exact."""
    return replace(planner, footprint=footprint, obstructions_hard=True, goal_tolerance=0.0)


def _settle_start(
    costmap: LayeredCostmap, footprint: Footprint, start: Pose2D, config: PlannerConfig, load_exempt: BoolGrid | None
) -> tuple[LayeredCostmap, BoolGrid]:
    """Where the loaded robot stands now: a copy of ``costmap`` without the seen obstacles
    its body covers at ``start`` and at the lattice states the planner starts from (the
    start's cell centre at the two headings bracketing its yaw: a long load swings 0.3 m
    at its far end over half a heading step), and ``load_exempt`` grown by the cells its
    load covers there. The robot stands where its body is (what the body covers is floor);
    what the load covers there is the object's own old place or the arms leaking past the
    self-filter, which the load may pass above but the body may not enter (the board's old
    place on a pedestal is where the pedestal stands). The follower checks the real motion
    against the real cells. The static map is kept."""
    out = costmap.copy()
    grid = out.grid
    exempt = np.zeros(grid.shape, dtype=bool) if load_exempt is None else load_exempt.copy()
    poses = start_lattice_poses(grid, start, config.headings)
    body, *load = footprint.parts()
    out.obstacles &= ~footprint_mask(grid, body, poses)
    for part in load:
        exempt |= footprint_mask(grid, part, poses)
    return out, exempt


def back_out_pose(
    costmap: LayeredCostmap,
    footprint: Footprint,
    start: Pose2D,
    distance: float,
    unscanned_is_lethal: bool,
    load_exempt: BoolGrid | None,
) -> Pose2D | None:
    """The first pose straight behind ``start`` (within ``distance`` [m], half-cell steps)
    where ``footprint`` fits, or None."""
    for back in np.arange(0.0, distance + 1e-9, costmap.grid.resolution / 2).tolist():
        p = Pose2D(start.x - back * math.cos(start.yaw), start.y - back * math.sin(start.yaw), start.yaw)
        if pose_is_free(costmap, footprint, p, unscanned_is_lethal, load_exempt):
            return p
    return None


def plan_carry_route(
    costmap: LayeredCostmap,
    start: Pose2D,
    goal: Pose2D,
    footprint: Footprint,
    planner: PlannerConfig,
    load_exempt: BoolGrid | None = None,
    back_out: float = 0.6,
    seen_floor_first: bool = False,
) -> CarryRoute:
    """A route for the loaded robot (``footprint``) from ``start`` to ``goal`` (the drop
    pose, reached at its exact heading); see the module docstring.

    ``seen_floor_first``: first look for a route whose wheels stay on floor the robot has
    seen (but for where it stands now), and only when there is none for one over unscanned
    floor. Carrying, the load hides the floor just ahead of the body from the head camera,
    so unscanned floor the body must cross there can never be seen: the path guard stops
    before it and the carry ends path_blocked (generated gen_s1_0003, gen_s1_0021: the
    floor beside the support the board came from, under where it lay).

    Raises:
        StartOccupied: the loaded footprint does not fit at the start, nor within
            ``back_out`` [m] straight behind it (the first free pose is taken: a robot
            docked at its support backs 5-10 cm; one stopped on its way with its load
            over what it saw since, further: gen_s1_0003's load was over a board's corner
            on a pedestal at its stop, free 0.33 m behind).
        UnreachableDropPose: the loaded footprint does not fit at the drop pose.
        NoPathFound: no route without crossing an obstruction (e.g. nowhere to turn).
        PlanningTimeout: the planner's budget ran out.
    """
    config = carry_config(planner, footprint)
    if seen_floor_first and not config.unscanned_is_lethal:
        seen = costmap.copy()  # the floor it stands on counts as seen
        seen.scanned |= footprint_mask(
            seen.grid, footprint.parts()[0], start_lattice_poses(seen.grid, start, config.headings)
        )
        try:
            route = _carry_route(
                seen, start, goal, footprint, replace(config, unscanned_is_lethal=True), load_exempt, back_out
            )
        except (StartOccupied, UnreachableDropPose, NoPathFound, PlanningTimeout) as exc:
            _log.debug("no carry route over seen floor (%s): over unscanned floor then", exc)
        else:
            return replace(route, over_seen_floor=True)
    return _carry_route(costmap, start, goal, footprint, config, load_exempt, back_out)


def _carry_route(
    costmap: LayeredCostmap,
    start: Pose2D,
    goal: Pose2D,
    footprint: Footprint,
    config: PlannerConfig,
    load_exempt: BoolGrid | None,
    back_out: float,
) -> CarryRoute:
    unscanned = config.unscanned_is_lethal
    if not pose_is_free(costmap, footprint, goal, unscanned, load_exempt):
        raise UnreachableDropPose(
            f"the drop pose ({goal.x:.2f}, {goal.y:.2f}): the robot with its load does not fit there",
            x=goal.x,
            y=goal.y,
        )
    free_start = back_out_pose(costmap, footprint, start, back_out, unscanned, load_exempt)
    if free_start is None:
        raise StartOccupied(
            f"carry start ({start.x:.2f}, {start.y:.2f}): the loaded footprint overlaps an obstacle there "
            f"and within {back_out:.2f} m behind",
            x=start.x,
            y=start.y,
        )
    exempt = load_exempt
    try:
        try:
            plan = plan_footprint(costmap, free_start, (goal.x, goal.y), config, goal.yaw, exempt)
        except StartOccupied:
            settled, exempt = _settle_start(costmap, footprint, free_start, config, load_exempt)
            plan = plan_footprint(settled, free_start, (goal.x, goal.y), config, goal.yaw, exempt)
    except GoalOccupied as exc:
        raise UnreachableDropPose(
            f"the drop pose ({goal.x:.2f}, {goal.y:.2f}): no lattice configuration of the loaded robot fits there",
            x=goal.x,
            y=goal.y,
        ) from exc
    prefix = (start,) if free_start != start else ()
    poses = (*prefix, *plan.poses)
    _log.debug("carry route: %d poses, %.2f m, %d expansions", len(poses), plan.length_m, plan.expansions)
    return CarryRoute(poses=poses, footprint=footprint, load_exempt=exempt)


def loaded_outline(load: FloatArray, arm_points: FloatArray | None = None) -> FloatArray:
    """The convex outline (counter-clockwise, base frame [m]) of the load's polygon and the
    arms holding it (``arm_points``: :func:`bt_envtool.robot.arms_floor_points`): the part of the loaded
    footprint above the floor, beside the base body."""
    points = load if arm_points is None or len(arm_points) == 0 else np.vstack([load, arm_points])
    return convex_hull_xy(points)


def load_polygon(length: float, width: float, ahead: float, hand_clearance: float = 0.06) -> FloatArray:
    """The carried object's rectangle in the base frame: ``length`` along x centred
    ``ahead`` of the base centre, ``width`` across plus the hands outside its edges [m]."""
    hx, hy = length / 2, width / 2 + hand_clearance
    return np.array([[ahead - hx, -hy], [ahead + hx, -hy], [ahead + hx, hy], [ahead - hx, hy]])


def chord_length(polygon: FloatArray, point: tuple[float, float], yaw: float) -> float:
    """The length [m] of the line through ``point`` at heading ``yaw`` [rad] from where it
    first enters the polygon to where it last leaves it (0 when it misses)."""
    p = np.asarray(polygon, dtype=float)
    u = np.array([math.cos(yaw), math.sin(yaw)])
    n = np.array([-u[1], u[0]])
    rel = p - np.asarray(point, dtype=float)
    side, along = rel @ n, rel @ u
    ts = []
    for i in range(len(p)):
        j = (i + 1) % len(p)
        if (side[i] > 0.0) == (side[j] > 0.0):
            continue
        f = side[i] / (side[i] - side[j])
        ts.append(along[i] + f * (along[j] - along[i]))
    return float(max(ts) - min(ts)) if len(ts) >= 2 else 0.0


def slide_drop_pose(
    costmap: LayeredCostmap,
    footprint: Footprint,
    drop: Pose2D,
    obstruction: FloatArray,
    max_slide: float = 0.6,
    step: float = 0.05,
    length_slack: float = 0.01,
    load_exempt: BoolGrid | None = None,
) -> float | None:
    """The sideways slide [m] (left of the drop heading positive) of the drop pose to the
    nearest place within ``max_slide`` where the loaded ``footprint`` fits (unscanned floor
    not lethal, as the carry planner has it) and the crossing of the ``obstruction``
    polygon is no longer than at the drop pose itself (+ ``length_slack``): 0 when it fits
    where it is, None when it fits nowhere within reach."""
    if pose_is_free(costmap, footprint, drop, unscanned_is_lethal=False, load_exempt=load_exempt):
        return 0.0
    n = np.array([-math.sin(drop.yaw), math.cos(drop.yaw)])
    limit = chord_length(obstruction, (drop.x, drop.y), drop.yaw) + length_slack
    for k in range(1, int(max_slide / step + 1e-9) + 1):
        for slide in (k * step, -k * step):
            pose = Pose2D(drop.x + slide * n[0], drop.y + slide * n[1], drop.yaw)
            if not 0.0 < chord_length(obstruction, (pose.x, pose.y), pose.yaw) <= limit:
                continue
            if pose_is_free(costmap, footprint, pose, unscanned_is_lethal=False, load_exempt=load_exempt):
                return slide
    return None
