"""Navigation: am I there, the constraint-relaxed plan to the goal (paper IV-B), is it
sound, and following a path with the head looking where the base goes.

Replanning policy of :class:`RelaxedPlan` (a replan takes one tick in deterministic mode):

* *pre-empting* (returns RUNNING until the new plan is there, so nothing downstream acts on
  a stale plan): no plan yet; the goal changed; the traversable layer changed (an object
  was placed: the world the plan was made for is gone); the plan is sound and the path
  ahead of the robot became blocked (new lethal cells, or an obstruction on it); the plan
  is sound and the robot is far off it.
* *in the background* (returns SUCCESS with the old plan; the new one replaces it on the
  next tick): any other change of ``/map/version`` (obstacles seen or cleared, an
  obstruction grew). A running tool-use branch is then not interrupted unless the new plan
  changes the decision (e.g. it is sound: a detour opened).

When planning fails (no path even across obstructions, the start or goal blocked), the
failure stands, FAILURE every tick with its code, until the map, the goal or the robot's
position changes: retrying each tick would make the branch RUNNING every other tick and
keep restarting whatever runs below it.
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
from bt_envtool.behaviours.base import Job, RobotBehaviour, result_or_error, stop_base
from bt_envtool.behaviours.path_checks import distance_to_path, plan_path, remaining_path_problem
from bt_envtool.errors import ErrorCode
from bt_envtool.geometry import Pose2D, wrap_angle
from bt_envtool.robot import JointGroup
from bt_envtool.robot_model import PR2_BASE, PR2_HEAD
from bt_envtool.skills.navigation.head_scan import head_angles_to_look_at
from bt_envtool.skills.navigation.path_following import FollowCommand, FollowerConfig, PathFollower, free_distance_ahead
from bt_envtool.skills.navigation.relaxed_planner import PlannerConfig
from bt_envtool.skills.navigation.relaxed_planner import RelaxedPlan as Plan

_log = logging.getLogger(__name__)

# The planner keeps this much more than the body radius from lethal cells: the follower
# cuts corners by up to ~4 cm, and the footprint check ahead uses the bare body radius.
BODY_PADDING = 0.06  # [m]
DEFAULT_PLANNER = PlannerConfig(
    body_radius=PR2_BASE.body_radius + BODY_PADDING,
    support_half_extents=PR2_BASE.support_half_extents,
    unscanned_is_lethal=False,
)


class AtGoal(RobotBehaviour):
    """SUCCESS when the base is within the goal tolerance and has stopped.

    Inputs:
        /task/goal (tuple[float, float]) [m], /task/goal_tolerance (float) [m],
        /perception/base_pose (Pose2D), /perception/base_velocity (ndarray (3,)).
    """

    def __init__(self, name: str = "AtGoal?", stopped_speed: float = 0.05) -> None:
        super().__init__(name)
        self.stopped_speed = stopped_speed
        self.reads(keys.GOAL, keys.GOAL_TOLERANCE, keys.BASE_POSE, keys.BASE_VELOCITY)

    def update(self) -> Status:
        goal = self.read(keys.GOAL)
        pose: Pose2D | None = self.read(keys.BASE_POSE)
        if goal is None or pose is None:
            self.feedback_message = "no goal or pose yet"
            return Status.FAILURE
        distance = math.hypot(goal[0] - pose.x, goal[1] - pose.y)
        velocity = np.asarray(self.read(keys.BASE_VELOCITY, np.zeros(3)), dtype=float)
        speed = float(math.hypot(velocity[0], velocity[1]))
        tolerance = float(self.read(keys.GOAL_TOLERANCE, 0.3))
        self.feedback_message = f"{distance:.2f} m from the goal (tolerance {tolerance:.2f} m)"
        return Status.SUCCESS if distance <= tolerance and speed <= self.stopped_speed else Status.FAILURE


class RelaxedPlan(RobotBehaviour):
    """Keep a constraint-relaxed plan from the robot to the goal for the current costmap
    (paper IV-B; the replanning policy is in the module docstring). Unscanned space counts
    as free here (optimistic); the follower refuses to enter it.

    Inputs:
        /task/goal (tuple[float, float]) [m], /perception/base_pose (Pose2D),
        /map/costmap (LayeredCostmap), /map/version (int), /map/traversable_version (int).
    Outputs:
        /plan/relaxed (RelaxedPlan | None), /plan/path (tuple[Pose2D, ...]),
        /plan/version (int), /plan/map_version (int),
        /plan/obstructions_to_resolve (tuple[int, ...]), /plan/violations (tuple[Violation, ...]).
    Failure codes: the planner's (``no_path_found``, ``start_occupied``, ``goal_occupied``,
        ``planning_timeout``) when no plan can be had; ``no_goal``.
    """

    def __init__(
        self,
        name: str = "RelaxedPlan",
        config: PlannerConfig = DEFAULT_PLANNER,
        fallback_body_radius: float | None = PR2_BASE.body_radius,
        off_path_distance: float = 0.75,
    ) -> None:
        super().__init__(name)
        self.config = config
        self.fallback_body_radius = fallback_body_radius
        self.off_path_distance = off_path_distance
        self.reads(keys.GOAL, keys.BASE_POSE, keys.COSTMAP, keys.MAP_VERSION, keys.TRAVERSABLE_VERSION)
        self.writes(
            keys.PLAN,
            keys.PLAN_PATH,
            keys.PLAN_VERSION,
            keys.PLAN_MAP_VERSION,
            keys.OBSTRUCTIONS_TO_RESOLVE,
            keys.VIOLATIONS,
        )
        self._job: Job[tuple[Plan, PlannerConfig]] = Job()
        self._job_preempts = False
        self._job_reason = ""
        self._job_inputs: tuple[int, int, tuple[float, float]] = (-1, -1, (math.nan, math.nan))
        self._plan_inputs: tuple[int, int, tuple[float, float]] = (-1, -1, (math.nan, math.nan))
        self._attempted_map_version = -1
        self._checked_map_version = -1
        self._used_config = config
        self._job_start_xy = (math.nan, math.nan)
        self._failure: tuple[tuple[int, int, tuple[float, float]], tuple[float, float], ErrorCode, str] | None = None

    def update(self) -> Status:
        goal = self.read(keys.GOAL)
        pose: Pose2D | None = self.read(keys.BASE_POSE)
        if goal is None or pose is None:
            return self.fail(ErrorCode.NO_GOAL, "no goal (or no odometry) on the blackboard")
        goal_xy = (float(goal[0]), float(goal[1]))
        finished = self._job.poll()
        if finished is not None:
            status = self._finish(finished)
            if status is not None:
                return status
        if self._job.running:
            if self._job_preempts:
                self.feedback_message = f"planning ({self._job_reason})"
                return Status.RUNNING
            self.feedback_message = f"replanning in the background ({self._job_reason})"
            return Status.SUCCESS
        plan: Plan | None = self.read(keys.PLAN)
        standing = self._standing_failure(pose, goal_xy) if plan is None else None
        if standing is not None:
            return standing
        reason, preempt = self._replan_reason(plan, pose, goal_xy)
        if reason is not None:
            self._start(pose, goal_xy, reason, preempt)
            if preempt or plan is None:
                self.feedback_message = f"planning ({reason})"
                return Status.RUNNING
            self.feedback_message = f"replanning in the background ({reason})"
            return Status.SUCCESS
        assert plan is not None
        self.feedback_message = self._describe(plan)
        return Status.SUCCESS

    def _standing_failure(self, pose: Pose2D, goal_xy: tuple[float, float]) -> Status | None:
        """FAILURE again (with a fresh error) while nothing changed since planning failed."""
        if self._failure is None:
            return None
        inputs, start_xy, code, message = self._failure
        now = (int(self.read(keys.MAP_VERSION, 0)), int(self.read(keys.TRAVERSABLE_VERSION, 0)), goal_xy)
        if now == inputs and math.hypot(pose.x - start_xy[0], pose.y - start_xy[1]) < 0.2:
            return self.fail(code, message)
        self._failure = None
        return None

    def _replan_reason(self, plan: Plan | None, pose: Pose2D, goal_xy: tuple[float, float]) -> tuple[str | None, bool]:
        map_version = int(self.read(keys.MAP_VERSION, 0))
        traversable_version = int(self.read(keys.TRAVERSABLE_VERSION, 0))
        if plan is None:
            return "no plan yet", True
        if self._plan_inputs[2] != goal_xy:
            return "the goal changed", True
        if self._plan_inputs[1] != traversable_version:
            return "the traversable layer changed", True
        if plan.is_sound:
            if map_version != self._checked_map_version:
                self._checked_map_version = map_version
                problem = remaining_path_problem(
                    self.read(keys.COSTMAP), plan.poses, (pose.x, pose.y), self._used_config
                )
                if problem is not None:
                    return problem, True
            if distance_to_path(plan.poses, (pose.x, pose.y)) > self.off_path_distance:
                return "the robot is off the path", True
        if map_version != self._attempted_map_version:
            return "the map changed", False
        return None, False

    def _start(self, pose: Pose2D, goal_xy: tuple[float, float], reason: str, preempt: bool) -> None:
        costmap = self.read(keys.COSTMAP)
        inputs = (int(self.read(keys.MAP_VERSION, 0)), int(self.read(keys.TRAVERSABLE_VERSION, 0)), goal_xy)
        self._job_inputs = inputs
        self._job_start_xy = (pose.x, pose.y)
        self._attempted_map_version = inputs[0]
        self._job_preempts = preempt
        self._job_reason = reason
        self._job.start(
            self.services,
            plan_path,
            costmap.copy(),
            pose,
            goal_xy,
            self.config,
            self.fallback_body_radius,
            self.services.timings,
        )
        _log.debug("%s: planning (%s, %s)", self.name, reason, "pre-empting" if preempt else "background")

    def _finish(self, finished: object) -> Status | None:
        result, error = result_or_error(finished)  # type: ignore[arg-type]
        if result is not None:
            plan, used = result
            self._adopt(plan, used)
            return None
        assert error is not None
        if self._job_preempts or self.read(keys.PLAN) is None:
            self._clear()
            self._failure = (self._job_inputs, self._job_start_xy, error.code, str(error))
            return self.fail_from(error)
        _log.info("%s: background replan failed (%s); keeping the current plan", self.name, error)
        return None

    def _adopt(self, plan: Plan, used: PlannerConfig) -> None:
        self._failure = None
        self._plan_inputs = self._job_inputs
        self._checked_map_version = self._job_inputs[0]
        self._used_config = used
        self.write(keys.PLAN, plan)
        self.write(keys.PLAN_PATH, plan.poses)
        self.write(keys.PLAN_MAP_VERSION, self._job_inputs[0])
        self.write(keys.OBSTRUCTIONS_TO_RESOLVE, plan.obstruction_ids)
        self.write(keys.VIOLATIONS, plan.violations)
        self.increment(keys.PLAN_VERSION)

    def _clear(self) -> None:
        self.write(keys.PLAN, None)
        self.write(keys.PLAN_PATH, ())
        self.write(keys.OBSTRUCTIONS_TO_RESOLVE, ())
        self.write(keys.VIOLATIONS, ())
        self._plan_inputs = (-1, -1, (math.nan, math.nan))
        self.increment(keys.PLAN_VERSION)

    @staticmethod
    def _describe(plan: Plan) -> str:
        if plan.is_sound:
            return f"sound path, {plan.length_m:.1f} m"
        ids = ", ".join(str(i) for i in plan.obstruction_ids)
        return f"{plan.length_m:.1f} m path crosses obstruction {ids}"

    def terminate(self, new_status: Status) -> None:
        # INVALID also comes when a finished parent restarts; only a pre-empted planning
        # tick (RUNNING) drops its job. A background replan keeps going.
        if new_status == Status.INVALID and self.status == Status.RUNNING and self._job.running:
            self._job.cancel()
            self._attempted_map_version = -1


class PathIsSound(RobotBehaviour):
    """SUCCESS when the relaxed plan crosses no obstruction (it can be driven as it is).

    Inputs: /plan/relaxed (RelaxedPlan | None).
    """

    def __init__(self, name: str = "PathIsSound?") -> None:
        super().__init__(name)
        self.reads(keys.PLAN)

    def update(self) -> Status:
        plan: Plan | None = self.read(keys.PLAN)
        if plan is None:
            self.feedback_message = "no plan"
            return Status.FAILURE
        if plan.is_sound:
            self.feedback_message = "no obstruction on the path"
            return Status.SUCCESS
        self.feedback_message = f"crosses obstruction {', '.join(str(i) for i in plan.obstruction_ids)}"
        return Status.FAILURE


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
