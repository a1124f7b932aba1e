"""Following a path: :class:`FollowPath` drives the base along a path with the head
looking where it goes (or at unscanned floor that stops it), and :class:`PathStillValid`
is the eternal-guard condition that stops it once the path ahead became invalid.

The paths come from the footprint planner: the follower holds each pose's planned heading
(``track_heading``), and both the look-ahead check and the validity check use the base's
real square at those headings.
"""

from __future__ import annotations

import logging
import math
from dataclasses import replace

import numpy as np
from py_trees.blackboard import Client
from py_trees.common import Status

from bt_envtool.behaviours import keys
from bt_envtool.behaviours.base import RobotBehaviour, look_at, stop_base
from bt_envtool.behaviours.navigation import DEFAULT_PLANNER
from bt_envtool.errors import ErrorCode
from bt_envtool.geometry import Pose2D
from bt_envtool.skills.map.costmap import give_up_unseen
from bt_envtool.skills.map.footprint import Footprint, bare_base, footprint_mask
from bt_envtool.skills.navigation.guarded_following import GuardConfig, GuardedFollower
from bt_envtool.skills.navigation.path_following import FollowerConfig
from bt_envtool.skills.navigation.replanning import remaining_path_problem

_log = logging.getLogger(__name__)


class FollowPath(RobotBehaviour):
    """Drive along the path at ``path_key`` with the guarded follower
    (:mod:`~bt_envtool.skills.navigation.guarded_following`), holding each pose's planned
    heading and checking ``footprint`` (the bare base) ahead: where the floor ahead is
    unscanned the base stops short of it and the head looks there (the robot never enters
    space it has not seen free); otherwise the head looks ``look_ahead`` [m] ahead along
    the path. A standing base turns towards unscanned floor more than ``turn_to_look``
    [rad] off its heading (the camera sees the floor over the base's front from ~0.4 m,
    not beside it past the tucked arms). A new path version restarts the follower on it.

    Inputs:
        ``path_key`` (tuple[Pose2D, ...]), ``version_key`` (int), /map/costmap,
        /perception/base_pose (Pose2D), /perception/base_velocity (ndarray (3,)).
    Commands: the base twist, the head's pan and tilt.
    Failure codes: ``no_path``; ``path_blocked`` when it got no further along the path for
        the guard's ``stall_timeout_s``, or stood still in front of unscanned floor for
        ``blocked_timeout_s`` [s] of simulated time; the unscanned floor within
        ``give_up_radius`` [m] of the cell it waited for then counts as a seen obstacle
        (:func:`~bt_envtool.skills.map.costmap.give_up_unseen`; /map/version +1).
    """

    def __init__(
        self,
        name: str = "FollowPath",
        path_key: str = keys.PLAN_PATH,
        version_key: str = keys.PLAN_VERSION,
        follower: FollowerConfig | None = None,
        footprint: Footprint | None = None,
        look_ahead: float = 1.8,
        extra_check: float = 0.3,
        blocked_timeout_s: float = 20.0,
        turn_to_look: float = 0.6,
        turn_rate: float = 0.6,
        give_up_radius: float = 0.2,
    ) -> None:
        super().__init__(name)
        self.path_key, self.version_key = path_key, version_key
        self.give_up_radius = give_up_radius
        self.follower_config = follower or FollowerConfig(track_heading=True)
        self.guard = GuardConfig(
            footprint=footprint or bare_base(),
            extra_check=extra_check,
            blocked_timeout_s=blocked_timeout_s,
            look_ahead=look_ahead,
            turn_to_look=turn_to_look,
            turn_rate=turn_rate,
        )
        self._follower = GuardedFollower(self.follower_config, self.guard)
        self._following: object = None
        self.reads(path_key, version_key, keys.COSTMAP, keys.BASE_POSE, keys.BASE_VELOCITY)
        self.writes(keys.MAP_VERSION)

    def initialise(self) -> None:
        self._following = None  # restart on (re-)entry: the robot may have moved meanwhile

    def update(self) -> Status:
        path: tuple[Pose2D, ...] = tuple(self.read(self.path_key, ()))
        if not path:
            return self.fail(ErrorCode.NO_PATH, f"nothing to follow at {self.path_key}")
        version = self.read(self.version_key)
        if version != self._following or self._following is None:
            self._follower.start(path)
            self._following = version
        pose: Pose2D = self.read(keys.BASE_POSE)
        cmd = self._follower.step(
            self.read(keys.COSTMAP),
            pose,
            self.read(keys.BASE_VELOCITY, np.zeros(3)),
            self.services.control_dt,
            self.robot.time,
        )
        self.robot.set_base_velocity(cmd.vx, cmd.vy, cmd.wz)
        if cmd.look_xy is not None and math.hypot(cmd.look_xy[0] - pose.x, cmd.look_xy[1] - pose.y) >= 0.3:
            look_at(self, pose, (cmd.look_xy[0], cmd.look_xy[1], 0.0))  # (nearer: the path's end; keep the head)
        if cmd.done:
            stop_base(self.robot)
            self.feedback_message = "arrived"
            return Status.SUCCESS
        if cmd.stalled:
            stop_base(self.robot)
            return self.fail(ErrorCode.PATH_BLOCKED, _stall_message(pose, self.guard.stall_timeout_s))
        if cmd.blocking_xy is None:
            self.feedback_message = f"{cmd.follow.distance_remaining:.1f} m to go"
            return Status.RUNNING
        x, y = cmd.blocking_xy
        if cmd.timed_out:
            stop_base(self.robot)
            # What it could not see in all that time is blocked for the plans that follow.
            costmap = self.services.costmap
            row, col = costmap.grid.world_to_cell(x, y)
            if costmap.static[row, col] or costmap.obstacles[row, col]:
                what = f"an obstacle at ({x:.2f}, {y:.2f}) blocked the path for {self.guard.blocked_timeout_s:.0f} s"
                return self.fail(ErrorCode.PATH_BLOCKED, what)
            # Not under the robot, nor under it moved to its cell's centre (where plans start).
            row, col = costmap.grid.world_to_cell(pose.x, pose.y)
            centre = Pose2D(*costmap.grid.cell_to_world(row, col), pose.yaw)
            under = footprint_mask(costmap.grid, self.guard.footprint.parts()[0], (pose, centre))
            if give_up_unseen(costmap, (x, y), self.give_up_radius, stands_on=under):
                self.increment(keys.MAP_VERSION)
            return self.fail(
                ErrorCode.PATH_BLOCKED,
                f"unscanned floor at ({x:.2f}, {y:.2f}) stayed unseen for {self.guard.blocked_timeout_s:.0f} s "
                f"(unscanned floor within {self.give_up_radius:.2f} m of it, not under the robot, taken as blocked)",
            )
        self.feedback_message = f"looking at unscanned floor at ({x:.2f}, {y:.2f})"
        return Status.RUNNING

    def terminate(self, new_status: Status) -> None:
        if self.status == Status.RUNNING and self._robot is not None:
            stop_base(self.robot)
        if new_status == Status.INVALID:
            self._following = None


def _stall_message(pose: Pose2D, timeout_s: float) -> str:
    return (
        f"no progress along the path for {timeout_s:.0f} s at ({pose.x:.2f}, {pose.y:.2f}) though nothing seen stops it"
    )


class PathStillValid:
    """The eternal-guard condition of a FollowPath: the path ahead of the robot has no new
    lethal cells (for ``footprint``, the bare base, at each pose's heading) and runs into
    no obstruction it did not mean to cross. Re-evaluated only when the map or the path
    changed.

    Reads: ``path_key``, ``version_key``, /map/costmap, /map/version, /perception/base_pose,
    ``allowed_key`` (tuple[int, ...]: obstructions the path may cross) when given.
    """

    def __init__(
        self, path_key: str, version_key: str, allowed_key: str | None = None, footprint: Footprint | None = None
    ) -> None:
        self.path_key, self.version_key, self.allowed_key = path_key, version_key, allowed_key
        self.config = replace(DEFAULT_PLANNER, footprint=footprint or bare_base(), clearance_weight=0.0)
        self._cache: tuple[object, object, bool] | None = None

    @property
    def keys(self) -> set[str]:
        out = {self.path_key, self.version_key, keys.COSTMAP, keys.MAP_VERSION, keys.BASE_POSE}
        if self.allowed_key:
            out.add(self.allowed_key)
        return out

    def __call__(self, blackboard: Client) -> bool:
        def get(name: str) -> object:
            return blackboard.get(name) if blackboard.exists(name) else None

        map_version, path_version = get(keys.MAP_VERSION), get(self.version_key)
        if self._cache is not None and self._cache[:2] == (map_version, path_version):
            return self._cache[2]
        path = get(self.path_key)
        pose = get(keys.BASE_POSE)
        costmap = get(keys.COSTMAP)
        if not path or not isinstance(pose, Pose2D) or costmap is None:
            return True  # nothing to judge yet: FollowPath reports a missing path itself
        allowed_value = get(self.allowed_key) if self.allowed_key else None
        allowed = tuple(allowed_value) if isinstance(allowed_value, tuple | list) else ()
        problem = remaining_path_problem(costmap, path, (pose.x, pose.y), self.config, allowed)  # type: ignore[arg-type]
        if problem is not None:
            _log.info("path at %s no longer valid: %s", self.path_key, problem)
        self._cache = (map_version, path_version, problem is None)
        return problem is None
