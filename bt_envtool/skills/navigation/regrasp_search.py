"""Where to put the object down to grasp it again (a regrasp), when the loaded robot cannot
reach the crossing at the heading it needs (issue 12: "a door or corridor too narrow to
turn in").

The object is held at one end, ahead of the base; where the robot can turn nowhere, the
end it holds decides which way the object points for the rest of the carry. A regrasp puts
the object down on a support and picks it up again from a stance that faces the other
way. :func:`find_regrasp` searches the put-down places: every support (a table of pedestal
height in the map, a perceived box) at each of ``yaws`` headings, with the object's centre
over the support's centre. A place is taken when

1. the loaded robot can carry the object there (:func:`plan_carry_route` to the put-down
   pose: the base ``object_ahead`` behind the support's centre, the load over the
   support);
2. from the object lying there, a grasp stance exists (``stances_for``: the caller's
   grasp geometry, e.g. both ends of the length axis with a clear dock) whose carry route
   reaches the drop pose at the crossing's heading;
3. the bare robot can walk from the put-down pose to that stance's approach pose.

Places are ranked by whether the carry there keeps the wheels on seen floor (the robot
drives it looking at the load, often backwards), then by the total path length (the carry
there, the walk, the carry on).
One plan, found by search; nothing about a particular building.

Pure. Units: metres, radians; world frame.
"""

from __future__ import annotations

import logging
import math
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

import numpy as np

from bt_envtool.errors import SkillError
from bt_envtool.geometry import BoolGrid, Pose2D, points_in_convex_polygon, rectangle_corners, wrap_angle
from bt_envtool.skills.map.costmap import LayeredCostmap
from bt_envtool.skills.map.footprint import Footprint, bare_base, pose_is_free
from bt_envtool.skills.navigation.carry_planning import CarryRoute, back_out_pose, plan_carry_route
from bt_envtool.skills.navigation.footprint_planner import plan_footprint
from bt_envtool.skills.navigation.planner_types import PlannerConfig

_log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Support:
    """A surface an object can be put down on and grasped from again (world frame).

    Attributes:
        center: centre of its top face [m]; size: its top face's extents (x, y) [m] in its
        own frame; yaw: its heading [rad]; height: its top's height above the floor [m].
    """

    center: tuple[float, float]
    size: tuple[float, float]
    yaw: float
    height: float

    def corners(self) -> np.ndarray:
        """Its top face's corners (4, 2) [m]."""
        return rectangle_corners(self.center, self.size, self.yaw)


@dataclass(frozen=True)
class RegraspStance:
    """A stance from which the put-down object can be grasped again (the caller's grasp
    geometry): the base pose of the grasp, the approach pose behind it, and how far ahead
    of the base centre the object's centre is then held [m]."""

    base_pose: Pose2D
    approach_pose: Pose2D
    object_ahead: float


# The caller's grasp geometry: the stances with a clear dock for the object's centre and
# length-axis heading given as a Pose2D on this costmap.
StancesFor = Callable[[LayeredCostmap, Pose2D], Sequence[RegraspStance]]


@dataclass(frozen=True)
class RegraspPlan:
    """One regrasp: put the object down, walk round, grasp it again, carry it on.

    Attributes:
        support: where it is put down.
        object_pose: the object's centre once put down and its length axis' heading.
        put_down: the carry route to the put-down pose (its last pose).
        stance: the stance it is grasped from again.
        walk_m: the bare robot's path from the put-down pose to the stance's approach pose [m].
        carry: the carry route from the stance to the drop pose.
        object_size: the object's length and width [m].
    """

    support: Support
    object_pose: Pose2D
    put_down: CarryRoute
    stance: RegraspStance
    walk_m: float
    carry: CarryRoute
    object_size: tuple[float, float] = (0.0, 0.0)

    @property
    def length_m(self) -> float:
        """Total path length [m]: carry there, walk round, carry on."""
        return self.put_down.length_m + self.walk_m + self.carry.length_m


def put_down_pose(object_pose: Pose2D, object_ahead: float) -> Pose2D:
    """The base pose that holds the object's centre over ``object_pose``, facing its heading."""
    return Pose2D(
        object_pose.x - object_ahead * math.cos(object_pose.yaw),
        object_pose.y - object_ahead * math.sin(object_pose.yaw),
        object_pose.yaw,
    )


def polygon_cells(costmap: LayeredCostmap, polygon: np.ndarray) -> BoolGrid:
    """The cells whose centres lie in the convex world ``polygon``."""
    xs, ys = costmap.grid.cell_centers()
    inside = points_in_convex_polygon(np.column_stack([xs.ravel(), ys.ravel()]), polygon)
    return np.asarray(inside, dtype=bool).reshape(costmap.grid.shape)


@dataclass(frozen=True)
class RegraspSearch:
    """The fixed inputs of one search (see :func:`find_regrasp`).

    Attributes:
        footprint: the loaded robot (margin included), as for the carry.
        object_size: the object's length and width [m] (length along the held axis).
        object_ahead: how far ahead of the base centre it is held now [m].
        drop_for: the drop pose (at the heading the crossing needs) for a grasp that holds
            the object ``object_ahead`` [m] ahead of the base centre.
        planner: the carry planner's settings.
        load_exempt: cells the load may pass above on the carry there (its old place).
        furniture_exempt: cells the load may pass above on every carry (furniture lower
            than the carried object).
        exempt_margin: the object's own cells grow by this for the new place [m] (as the
            carry from a grasp has them: the object's place and its support).
        yaws: headings tried per support (evenly spaced from the support's own).
        com_inset: the object's centre stays this far inside the support's edges [m].
        place_step: the grid over the support's top the object's centre is tried on [m].
        tries_per_heading: at each heading, this many object poses with a clear dock are
            tried (nearest the support's middle first, each at least two place steps from
            those tried before) before the heading is given up.
    """

    footprint: Footprint
    object_size: tuple[float, float]
    object_ahead: float
    drop_for: Callable[[float], Pose2D]
    planner: PlannerConfig
    load_exempt: BoolGrid | None = None
    furniture_exempt: BoolGrid | None = None
    exempt_margin: float = 0.1
    yaws: int = 36
    com_inset: float = 0.05
    place_step: float = 0.05
    tries_per_heading: int = 3


# Why put-down places were given up (find_regrasp's tally), in words for a failure message.
REJECTIONS = {
    "no_fit": "headings where the loaded robot fits nowhere over the support",
    "no_stance": "headings with no clear dock at either end",
    "no_carry_on": "places with no carry on from the other end",
    "no_carry_there": "places the loaded robot cannot carry it to",
    "no_walk": "places the bare robot cannot walk round",
}


def describe_rejections(tally: Counter[str]) -> str:
    """The tally of :func:`find_regrasp` as one clause, e.g. "3 places with no carry on"."""
    return "; ".join(f"{n} {REJECTIONS[k]}" for k, n in sorted(tally.items()) if n) or "no support to try"


def find_regrasp(
    costmap: LayeredCostmap,
    start: Pose2D,
    supports: Sequence[Support],
    stances_for: StancesFor,
    search: RegraspSearch,
    tally: Counter[str] | None = None,
) -> RegraspPlan | None:
    """The shortest regrasp (see the module docstring) from the loaded robot at ``start``,
    or None when no put-down place leads to the drop pose. Each support is tried at
    ``search.yaws`` headings; at each, the object's centre goes to the points of the
    support's top (inset by ``search.com_inset``) where the loaded robot fits
    (:func:`put_down_places`) and a stance has a clear dock, nearest the middle first, up
    to ``search.tries_per_heading`` of them until one leads on; the checks run cheapest
    first (a stance with a carry on, the carry there, the walk). ``tally`` (if given)
    counts why places were given up (keys of :data:`REJECTIONS`)."""
    best: RegraspPlan | None = None
    tally = Counter() if tally is None else tally
    for support in supports:
        places = put_down_places(costmap, support, search)
        tally["no_fit"] += search.yaws - len(places)
        for poses, exempt in places:
            tried: list[Pose2D] = []
            for object_pose in poses:
                if any(object_pose.distance_to(t) < 2 * search.place_step for t in tried):
                    continue  # a neighbour of a place that failed fails the same way
                if not stances_for(costmap, object_pose):
                    continue
                plan = _try_place(costmap, start, support, object_pose, exempt, stances_for, search, tally)
                tried.append(object_pose)
                if plan is not None:
                    if best is None or _rank(plan) < _rank(best):
                        best = plan
                    break
                if len(tried) >= search.tries_per_heading:
                    break
            if not tried:
                tally["no_stance"] += 1
    if best is not None:
        o = best.object_pose
        _log.info(
            "regrasp: put it down at (%.2f, %.2f, %.0f deg), grasp it again facing %.0f deg: %.1f m in all",
            o.x,
            o.y,
            math.degrees(o.yaw),
            math.degrees(best.stance.base_pose.yaw),
            best.length_m,
        )
    else:
        _log.info(
            "regrasp: none of %d support(s) is a put-down place that leads on (%s)",
            len(supports),
            describe_rejections(tally),
        )
    return best


def put_down_places(costmap: LayeredCostmap, support: Support, s: RegraspSearch) -> list[tuple[list[Pose2D], BoolGrid]]:
    """Per heading (``s.yaws`` of them, from the support's own) where any fits, the object
    poses over ``support`` (on a ``s.place_step`` grid over its top inset by
    ``s.com_inset``: the object's centre of mass stays on it), nearest its middle first,
    at which the loaded robot fits, the load above the support and its own old place; with
    the cells its load may pass above there. A support against a wall leaves room only off its middle for the
    elbows beside a wide object."""
    old = np.zeros(costmap.grid.shape, dtype=bool) if s.load_exempt is None else s.load_exempt
    exempt = old | polygon_cells(
        costmap, rectangle_corners(support.center, (support.size[0] + 0.1, support.size[1] + 0.1), support.yaw)
    )
    hx = max(0.0, support.size[0] / 2 - s.com_inset)
    hy = max(0.0, support.size[1] / 2 - s.com_inset)
    offsets = [
        (u, v)
        for u in np.arange(-hx, hx + 1e-9, s.place_step).tolist() or [0.0]
        for v in np.arange(-hy, hy + 1e-9, s.place_step).tolist() or [0.0]
    ]
    offsets.sort(key=lambda o: (math.hypot(*o), o))
    c, n = math.cos(support.yaw), math.sin(support.yaw)
    out = []
    for k in range(s.yaws):
        yaw = wrap_angle(support.yaw + 2.0 * math.pi * k / s.yaws)
        poses = [Pose2D(support.center[0] + c * u - n * v, support.center[1] + n * u + c * v, yaw) for u, v in offsets]
        fits = [p for p in poses if pose_is_free(costmap, s.footprint, put_down_pose(p, s.object_ahead), False, exempt)]
        if fits:
            out.append((fits, exempt))
    return out


def _try_place(
    costmap: LayeredCostmap,
    start: Pose2D,
    support: Support,
    object_pose: Pose2D,
    there_exempt: BoolGrid,
    stances_for: StancesFor,
    s: RegraspSearch,
    tally: Counter[str],
) -> RegraspPlan | None:
    """The regrasp that puts the object down at ``object_pose`` on ``support``, or None
    (counted in ``tally`` by the check that failed)."""
    length, width = s.object_size
    size = (length + 2 * s.exempt_margin, width + 2 * s.exempt_margin)
    where = polygon_cells(costmap, rectangle_corners((object_pose.x, object_pose.y), size, object_pose.yaw))
    down = put_down_pose(object_pose, s.object_ahead)
    carry_on = _best_carry_on(costmap, object_pose, where, stances_for, s)
    if carry_on is None:
        tally["no_carry_on"] += 1
        return None
    stance, carry = carry_on
    try:
        put_down = plan_carry_route(  # the route driven: over seen floor where it can (as PlanCarry's)
            costmap, start, down, s.footprint, s.planner, load_exempt=there_exempt, seen_floor_first=True
        )
    except SkillError as exc:
        _log.debug("regrasp at (%.2f, %.2f): no carry there: %s", object_pose.x, object_pose.y, exc)
        tally["no_carry_there"] += 1
        return None
    walk = _walk_length(costmap, down, stance.approach_pose, where, s.planner)
    if walk is None:
        tally["no_walk"] += 1
        return None
    return RegraspPlan(support, object_pose, put_down, stance, walk, carry, s.object_size)


def _rank(plan: RegraspPlan) -> tuple[bool, float]:
    """Places whose carry there keeps the wheels on seen floor first (the robot drives it
    looking at the load: floor not seen before may never be), then the shortest in all."""
    return (not plan.put_down.over_seen_floor, plan.length_m)


def _best_carry_on(
    costmap: LayeredCostmap, object_pose: Pose2D, where: BoolGrid, stances_for: StancesFor, s: RegraspSearch
) -> tuple[RegraspStance, CarryRoute] | None:
    """Of the stances for the object at ``object_pose`` at its other end (the one it was
    not held by), the one with the shortest carry route to the drop pose, and that route;
    None when none has one."""
    best: tuple[RegraspStance, CarryRoute] | None = None
    if s.furniture_exempt is not None:
        where = where | s.furniture_exempt
    for stance in stances_for(costmap, object_pose):
        if abs(wrap_angle(stance.base_pose.yaw - object_pose.yaw)) < math.pi / 2:
            continue  # the end it held: no regrasp, only a carry by way of the support
        try:
            route = plan_carry_route(
                costmap, stance.base_pose, s.drop_for(stance.object_ahead), s.footprint, s.planner, load_exempt=where
            )
        except SkillError as exc:
            _log.debug("regrasp stance (%.2f, %.2f): no carry on: %s", stance.base_pose.x, stance.base_pose.y, exc)
            continue
        if best is None or route.length_m < best[1].length_m:
            best = (stance, route)
    return best


def _walk_length(
    costmap: LayeredCostmap, start: Pose2D, goal: Pose2D, occupied: BoolGrid, planner: PlannerConfig
) -> float | None:
    """The bare robot's path length [m] from ``start`` (where it put the object down, its
    front at the object's support) to ``goal`` round the object lying on ``occupied``
    cells; None when there is none. The start backs out first, as a carry's does."""
    walled = costmap.copy()
    walled.obstacles |= occupied
    footprint = bare_base(planner.footprint.margin if planner.footprint is not None else 0.04)
    config = replace(planner, footprint=footprint, obstructions_hard=True, goal_tolerance=0.0)
    free = back_out_pose(walled, footprint, start, 0.8, config.unscanned_is_lethal, None)
    if free is None:
        return None
    try:
        path = plan_footprint(walled, free, (goal.x, goal.y), config, goal.yaw)
    except SkillError as exc:
        _log.debug("regrasp walk to (%.2f, %.2f): %s", goal.x, goal.y, exc)
        return None
    return start.distance_to(free) + path.length_m
