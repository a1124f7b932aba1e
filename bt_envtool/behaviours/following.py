"""Following a path: :class:`FollowPath` drives the base along a path with the head
looking where it goes (or at unscanned floor that stops it), and :class:`PathStillValid`
is the eternal-guard condition that stops it once the path ahead became invalid.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import replace

import numpy as np
from py_trees.blackboard import Client
from py_trees.common import Status

from bt_envtool.behaviours import keys
from bt_envtool.behaviours.base import RobotBehaviour, stop_base
from bt_envtool.behaviours.navigation import DEFAULT_PLANNER
from bt_envtool.errors import ErrorCode
from bt_envtool.geometry import Pose2D, wrap_angle
from bt_envtool.robot import JointGroup
from bt_envtool.robot_model import PR2_BASE, PR2_HEAD
from bt_envtool.skills.navigation.head_scan import head_angles_to_look_at
from bt_envtool.skills.navigation.path_clearance import free_distance_ahead
from bt_envtool.skills.navigation.path_following import FollowCommand, FollowerConfig, PathFollower
from bt_envtool.skills.navigation.replanning import remaining_path_problem

_log = logging.getLogger(__name__)


def point_along(path: Sequence[Pose2D], s: float) -> tuple[float, float]:
    """The point [m] at arc length ``s`` [m] along the path (clamped to its ends)."""
    xy = np.array([(p.x, p.y) for p in path], dtype=float)
    if len(xy) == 1:
        return float(xy[0, 0]), float(xy[0, 1])
    arc = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))])
    s = min(max(s, 0.0), float(arc[-1]))
    return float(np.interp(s, arc, xy[:, 0])), float(np.interp(s, arc, xy[:, 1]))


class FollowPath(RobotBehaviour):
    """Drive along the path at ``path_key`` with the holonomic follower. Where the floor
    ahead is unscanned the base stops short of it and the head looks there (the robot never
    enters space it has not seen free); otherwise the head looks ahead along the path.
    A new path version restarts the follower on it. The camera cannot see the floor right
    beside the base past the tucked arms, so when the unscanned floor that stops it lies
    more than ``turn_to_look`` [rad] off the base's heading the base turns in place towards
    it (the camera then looks over the base's front, where it sees from ~0.4 m).

    Inputs:
        ``path_key`` (tuple[Pose2D, ...]), ``version_key`` (int), /map/costmap,
        /perception/base_pose (Pose2D), /perception/base_velocity (ndarray (3,)).
    Commands: the base twist, the head's pan and tilt.
    Failure codes: ``no_path``; ``path_blocked`` when it stood still in front of unscanned
        floor for ``blocked_timeout_s`` [s] of simulated time.
    """

    def __init__(
        self,
        name: str = "FollowPath",
        path_key: str = keys.PLAN_PATH,
        version_key: str = keys.PLAN_VERSION,
        follower: FollowerConfig | None = None,
        check_radius: float = PR2_BASE.body_radius,
        look_ahead: float = 1.8,
        extra_check: float = 0.3,
        blocked_timeout_s: float = 20.0,
        turn_to_look: float = 0.6,
        turn_rate: float = 0.6,
    ) -> None:
        super().__init__(name)
        self.path_key, self.version_key = path_key, version_key
        self.follower_config = follower or FollowerConfig()
        self.check_radius = check_radius
        self.look_ahead = look_ahead
        self.extra_check = extra_check
        self.blocked_timeout_s = blocked_timeout_s
        self.turn_to_look, self.turn_rate = turn_to_look, turn_rate
        self._follower = PathFollower(self.follower_config)
        self._following: object = None
        self._index = 0
        self._blocked_since: float | None = None
        self.reads(path_key, version_key, keys.COSTMAP, keys.BASE_POSE, keys.BASE_VELOCITY)

    def initialise(self) -> None:
        self._following = None  # restart on (re-)entry: the robot may have moved meanwhile

    def update(self) -> Status:
        path: tuple[Pose2D, ...] = tuple(self.read(self.path_key, ()))
        if not path:
            return self.fail(ErrorCode.NO_PATH, f"nothing to follow at {self.path_key}")
        version = self.read(self.version_key)
        if version != self._following or self._following is None:
            self._follower.start(path)
            self._following, self._index, self._blocked_since = version, 0, None
        pose: Pose2D = self.read(keys.BASE_POSE)
        velocity = self.read(keys.BASE_VELOCITY, np.zeros(3))
        free, first = free_distance_ahead(
            self.read(keys.COSTMAP),
            path,
            self._index,
            self._follower.check_distance + self.extra_check,
            self.check_radius,
            (pose.x, pose.y),
        )
        cmd = self._follower.command(
            pose,
            velocity,
            self.services.control_dt,
            clear_ahead=first is None,
            clear_distance=None if first is None else free,
        )
        self._index = cmd.path_index
        turn = self._turn_to_look(pose, cmd, first)
        self.robot.set_base_velocity(cmd.vx, cmd.vy, cmd.wz if turn is None else turn)
        self._point_head(pose, path, cmd, first)
        if cmd.done:
            stop_base(self.robot)
            self.feedback_message = "arrived"
            return Status.SUCCESS
        return self._running(cmd, first)

    def _turn_to_look(self, pose: Pose2D, cmd: FollowCommand, first: tuple[float, float] | None) -> float | None:
        """A yaw rate [rad/s] that turns the standing base towards unscanned floor far off
        its heading, or None (let the follower steer)."""
        if first is None or math.hypot(cmd.vx, cmd.vy) > 1e-3:
            return None
        bearing = wrap_angle(math.atan2(first[1] - pose.y, first[0] - pose.x) - pose.yaw)
        if abs(bearing) <= self.turn_to_look:
            return None
        return float(np.clip(1.5 * bearing, -self.turn_rate, self.turn_rate))

    def _running(self, cmd: FollowCommand, first: tuple[float, float] | None) -> Status:
        now = self.robot.time
        if first is None:
            self._blocked_since = None
            self.feedback_message = f"{cmd.distance_remaining:.1f} m to go"
            return Status.RUNNING
        stopped = math.hypot(cmd.vx, cmd.vy) < 1e-3
        if not stopped:
            self._blocked_since = None
        elif self._blocked_since is None:
            self._blocked_since = now
        elif now - self._blocked_since > self.blocked_timeout_s:
            stop_base(self.robot)
            return self.fail(
                ErrorCode.PATH_BLOCKED,
                f"unscanned floor at ({first[0]:.2f}, {first[1]:.2f}) stayed unseen for {self.blocked_timeout_s:.0f} s",
            )
        self.feedback_message = f"looking at unscanned floor at ({first[0]:.2f}, {first[1]:.2f})"
        return Status.RUNNING

    def _point_head(
        self, pose: Pose2D, path: Sequence[Pose2D], cmd: FollowCommand, first: tuple[float, float] | None
    ) -> None:
        target = first if first is not None else point_along(path, cmd.path_s + self.look_ahead)
        if math.hypot(target[0] - pose.x, target[1] - pose.y) < 0.3:
            return  # too close to point at (the end of the path): keep the head where it is
        torso = float(self.robot.joint_positions(JointGroup.TORSO)[0])
        pan, tilt = head_angles_to_look_at(pose, (target[0], target[1], 0.0), PR2_HEAD.tilt_axis_height(torso))
        self.robot.set_joint_targets(JointGroup.HEAD, np.array([pan, tilt]))

    def terminate(self, new_status: Status) -> None:
        if self.status == Status.RUNNING and self._robot is not None:
            stop_base(self.robot)
        if new_status == Status.INVALID:
            self._following = None


class PathStillValid:
    """The eternal-guard condition of a FollowPath: the path ahead of the robot has no new
    lethal cells (for the bare body radius) and runs into no obstruction it did not mean
    to cross. Re-evaluated only when the map or the path changed.

    Reads: ``path_key``, ``version_key``, /map/costmap, /map/version, /perception/base_pose,
    ``allowed_key`` (tuple[int, ...]: obstructions the path may cross) when given.
    """

    def __init__(
        self, path_key: str, version_key: str, allowed_key: str | None = None, body_radius: float = PR2_BASE.body_radius
    ) -> None:
        self.path_key, self.version_key, self.allowed_key = path_key, version_key, allowed_key
        self.config = replace(DEFAULT_PLANNER, body_radius=body_radius)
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
