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

Units: metres, radians. Poses in the world frame; footprint polygons in the base frame.
"""

from __future__ import annotations

import itertools
import logging
import math
from dataclasses import dataclass, field, replace

import numpy as np

from bt_envtool.errors import GoalOccupied, StartOccupied, UnreachableDropPose
from bt_envtool.geometry import BoolGrid, FloatArray, Pose2D
from bt_envtool.robot import ArmKinematics, JointGroup
from bt_envtool.skills.map.costmap import LayeredCostmap
from bt_envtool.skills.map.footprint import Footprint, pose_is_free
from bt_envtool.skills.navigation.footprint_planner import plan_footprint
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
    """

    poses: tuple[Pose2D, ...]
    footprint: Footprint
    load_exempt: BoolGrid | None = field(default=None, compare=False)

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
    back_out: float = 0.3,
) -> CarryRoute:
    """A route for the loaded robot (``footprint``) from ``start`` to ``goal`` (the drop
    pose, reached at its exact heading); see the module docstring.

    Raises:
        StartOccupied: the loaded footprint does not fit at the start, nor behind it.
        UnreachableDropPose: the loaded footprint does not fit at the drop pose.
        NoPathFound: no route without crossing an obstruction (e.g. nowhere to turn).
        PlanningTimeout: the planner's budget ran out.
    """
    config = carry_config(planner, footprint)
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
    try:
        plan = plan_footprint(costmap, free_start, (goal.x, goal.y), config, goal.yaw, load_exempt)
    except GoalOccupied as exc:
        raise UnreachableDropPose(
            f"the drop pose ({goal.x:.2f}, {goal.y:.2f}): no lattice configuration of the loaded robot fits there",
            x=goal.x,
            y=goal.y,
        ) from exc
    prefix = (start,) if free_start != start else ()
    poses = (*prefix, *plan.poses)
    _log.debug("carry route: %d poses, %.2f m, %d expansions", len(poses), plan.length_m, plan.expansions)
    return CarryRoute(poses=poses, footprint=footprint, load_exempt=load_exempt)


def arms_floor_points(kinematics: ArmKinematics, arm_q: dict[JointGroup, FloatArray], torso: float) -> FloatArray:
    """The xy [m] (N, 2), base frame, of every vertex of the arms' collision hulls at the
    joint positions ``arm_q`` (per arm group) and ``torso`` [m]: the arms' shadow on the
    floor. Holding a wide object, the elbows stand out beside the base and the object."""
    out = []
    for group, q in arm_q.items():
        poses = kinematics.link_poses(group, np.asarray(q, dtype=float), torso)
        for link, hulls in kinematics.link_hulls(group).items():
            pose = poses.get(link)
            if pose is None:
                continue
            for vertices in hulls:
                v = np.asarray(vertices, dtype=float)
                out.append(v @ pose[:3, :3].T[:, :2] + pose[:2, 3])
    return np.vstack(out) if out else np.zeros((0, 2))


def loaded_outline(load: FloatArray, arm_points: FloatArray | None = None) -> FloatArray:
    """The convex outline (counter-clockwise, base frame [m]) of the load's polygon and the
    arms holding it (``arm_points``: :func:`arms_floor_points`): the part of the loaded
    footprint above the floor, beside the base body."""
    points = load if arm_points is None or len(arm_points) == 0 else np.vstack([load, arm_points])
    return convex_hull_xy(points)


def load_polygon(length: float, width: float, ahead: float, hand_clearance: float = 0.06) -> FloatArray:
    """The carried object's rectangle in the base frame: ``length`` along x centred
    ``ahead`` of the base centre, ``width`` across plus the hands outside its edges [m]."""
    hx, hy = length / 2, width / 2 + hand_clearance
    return np.array([[ahead - hx, -hy], [ahead + hx, -hy], [ahead + hx, hy], [ahead - hx, hy]])
