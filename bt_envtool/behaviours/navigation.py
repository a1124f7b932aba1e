"""Navigation decisions: am I there, the constraint-relaxed plan to the goal (paper IV-B),
and is it sound. Driving along a path is :mod:`bt_envtool.behaviours.following`.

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
keep restarting whatever runs below it. A goal that no configuration within its tolerance
can reach, even across obstructions (inside a wall, boxed in: the planner's
``goal_occupied`` or ``no_path_found``), fails with ``unreachable_goal``, which ends the
run with that outcome.

The planner is the footprint planner (:data:`DEFAULT_PLANNER`: the PR2's square base grown
by :data:`BASE_MARGIN`, over (cell, heading)); the plan's poses carry the heading to hold.
"""

from __future__ import annotations

import logging
import math
from dataclasses import replace

import numpy as np
from py_trees.common import Status

from bt_envtool.behaviours import keys
from bt_envtool.behaviours.base import Job, RobotBehaviour, look_at, result_or_error
from bt_envtool.errors import ErrorCode, GoalOccupied, NoPathFound, ObstaclesBlockTheWay, SkillError
from bt_envtool.geometry import Pose2D
from bt_envtool.robot_model import PR2_BASE
from bt_envtool.skills.map.footprint import bare_base
from bt_envtool.skills.navigation.relaxed_planner import PlannerConfig, RelaxedPath
from bt_envtool.skills.navigation.replanning import distance_to_path, plan_path, remaining_path_problem

_log = logging.getLogger(__name__)

# The planner grows the base's square by this on every side: the follower cuts corners by
# ~1.5-2.5 cm and holds its heading within a few degrees (2 deg turns a corner of the
# square by 1.6 cm), while the footprint check ahead uses the bare square. A 0.75 m door
# leaves 4.1 cm on each side of the bare base, so the margin must stay below that.
BASE_MARGIN = 0.03  # [m]
DEFAULT_PLANNER = PlannerConfig(
    footprint=bare_base(BASE_MARGIN),
    unscanned_is_lethal=False,
    time_budget_s=10.0,  # a runaway guard only: max_expansions is the deterministic bound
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

    The plan ends at the goal configuration nearest the goal point within
    /task/goal_tolerance, at any heading.

    Inputs:
        /task/goal (tuple[float, float]) [m], /task/goal_tolerance (float) [m],
        /perception/base_pose (Pose2D), /map/costmap (LayeredCostmap), /map/version (int),
        /map/traversable_version (int).
    Outputs:
        /plan/relaxed (RelaxedPath | None), /plan/path (tuple[Pose2D, ...]),
        /plan/version (int), /plan/map_version (int),
        /plan/obstructions_to_resolve (tuple[int, ...]), /plan/violations (tuple[Violation, ...]).
    Failure codes: ``unreachable_goal`` (the planner's ``goal_occupied`` or
        ``no_path_found``: no configuration within the tolerance can be reached even across
        obstructions; at once when the building's static map is why, after
        ``obstacle_wait_s`` [s] of waiting, looking at them and replanning as the map
        changes, when only obstacles the robot has seen block the way), the planner's
        ``start_occupied`` and ``planning_timeout``; ``no_goal``.
    """

    def __init__(
        self,
        name: str = "RelaxedPlan",
        config: PlannerConfig = DEFAULT_PLANNER,
        fallback_body_radius: float | None = PR2_BASE.body_radius,
        off_path_distance: float = 0.75,
        obstacle_wait_s: float = 15.0,
    ) -> None:
        super().__init__(name)
        self.config = config
        self.obstacle_wait_s = obstacle_wait_s
        self.fallback_body_radius = fallback_body_radius
        self.off_path_distance = off_path_distance
        self.reads(
            keys.GOAL, keys.GOAL_TOLERANCE, keys.BASE_POSE, keys.COSTMAP, keys.MAP_VERSION, keys.TRAVERSABLE_VERSION
        )
        self.writes(
            keys.PLAN,
            keys.PLAN_PATH,
            keys.PLAN_VERSION,
            keys.PLAN_MAP_VERSION,
            keys.OBSTRUCTIONS_TO_RESOLVE,
            keys.VIOLATIONS,
        )
        self._job: Job[tuple[RelaxedPath, PlannerConfig]] = Job()
        self._job_preempts = False
        self._job_reason = ""
        self._job_inputs: tuple[int, int, tuple[float, float]] = (-1, -1, (math.nan, math.nan))
        self._plan_inputs: tuple[int, int, tuple[float, float]] = (-1, -1, (math.nan, math.nan))
        self._attempted_map_version = -1
        self._checked_map_version = -1
        self._used_config = config
        self._job_start_xy = (math.nan, math.nan)
        self._failure: tuple[tuple[int, int, tuple[float, float]], tuple[float, float], ErrorCode, str] | None = None
        # Waiting at seen obstacles that block every way: since when [s], where to look [m], why.
        self._blocked: tuple[float, tuple[float, float] | None, str] | None = None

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
        plan: RelaxedPath | None = self.read(keys.PLAN)
        if plan is None and self._blocked is not None:
            waiting = self._still_blocked(pose, goal_xy)
            if waiting is not None:
                return waiting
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

    def _replan_reason(
        self, plan: RelaxedPath | None, pose: Pose2D, goal_xy: tuple[float, float]
    ) -> tuple[str | None, bool]:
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
        tolerance = float(self.read(keys.GOAL_TOLERANCE, self.config.goal_tolerance))
        self._job.start(
            self.services,
            plan_path,
            costmap.copy(),
            pose,
            goal_xy,
            replace(self.config, goal_tolerance=tolerance),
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
            if isinstance(error, ObstaclesBlockTheWay):
                return self._wait_at_obstacles(error)
            code, message = self._failure_of(error)
            self._failure = (self._job_inputs, self._job_start_xy, code, message)
            return self.fail(code, message)
        _log.info("%s: background replan failed (%s); keeping the current plan", self.name, error)
        return None

    def _wait_at_obstacles(self, error: ObstaclesBlockTheWay) -> Status:
        """Seen obstacles block every way the map leaves: wait for them (RUNNING, looking at
        the first) up to ``obstacle_wait_s`` of simulated time, replanning whenever the map
        changes (a board seen while it jumped is seen flat again; a box may be taken away);
        then ``unreachable_goal``."""
        since = self.robot.time if self._blocked is None else self._blocked[0]
        self._blocked = (since, error.details.get("look_xy"), str(error))
        return self._still_blocked(self.read(keys.BASE_POSE), self._job_inputs[2], replanned=True) or Status.RUNNING

    def _still_blocked(self, pose: Pose2D, goal_xy: tuple[float, float], replanned: bool = False) -> Status | None:
        """While waiting at seen obstacles: RUNNING (looking at them) until the map changes
        (None: replan) or the wait is over (FAILURE, ``unreachable_goal``)."""
        assert self._blocked is not None
        since, look_xy, why = self._blocked
        waited = self.robot.time - since
        if waited >= self.obstacle_wait_s:
            self._blocked = None
            x, y = goal_xy
            message = f"the goal ({x:.2f}, {y:.2f}) cannot be reached: {why}, for {waited:.0f} s"
            self._failure = (self._job_inputs, self._job_start_xy, ErrorCode.UNREACHABLE_GOAL, message)
            return self.fail(ErrorCode.UNREACHABLE_GOAL, message)
        now = (int(self.read(keys.MAP_VERSION, 0)), int(self.read(keys.TRAVERSABLE_VERSION, 0)), goal_xy)
        if not replanned and now != self._job_inputs:
            return None
        if look_xy is not None:
            look_at(self, pose, (look_xy[0], look_xy[1], 0.0))
        self.feedback_message = f"seen obstacles block every way; waiting for them ({waited:.0f} s)"
        return Status.RUNNING

    def _failure_of(self, error: SkillError) -> tuple[ErrorCode, str]:
        """The code and message a planning failure ends in: ``unreachable_goal`` (naming the
        goal) when no goal configuration is free or none can be reached."""
        if isinstance(error, GoalOccupied | NoPathFound):
            x, y = self._job_inputs[2]
            tolerance = float(self.read(keys.GOAL_TOLERANCE, self.config.goal_tolerance))
            return ErrorCode.UNREACHABLE_GOAL, (
                f"the goal ({x:.2f}, {y:.2f}) cannot be reached within its {tolerance:.2f} m tolerance: {error}"
            )
        return error.code, str(error)

    def _adopt(self, plan: RelaxedPath, used: PlannerConfig) -> None:
        self._failure = None
        self._blocked = None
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
    def _describe(plan: RelaxedPath) -> str:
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

    Inputs: /plan/relaxed (RelaxedPath | None).
    """

    def __init__(self, name: str = "PathIsSound?") -> None:
        super().__init__(name)
        self.reads(keys.PLAN)

    def update(self) -> Status:
        plan: RelaxedPath | None = self.read(keys.PLAN)
        if plan is None:
            self.feedback_message = "no plan"
            return Status.FAILURE
        if plan.is_sound:
            self.feedback_message = "no obstruction on the path"
            return Status.SUCCESS
        self.feedback_message = f"crosses obstruction {', '.join(str(i) for i in plan.obstruction_ids)}"
        return Status.FAILURE
