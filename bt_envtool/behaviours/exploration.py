"""Exploring for a candidate object (paper IV-C): the next exploration waypoint, a sound
path to it, a look around with the head, and giving up on a waypoint that cannot be
reached. Each look-around counts one exploration pose (the paper needed 43 on average).
"""

from __future__ import annotations

import logging
import math
from dataclasses import replace

import numpy as np
from py_trees.common import Status

from bt_envtool.behaviours import keys
from bt_envtool.behaviours.base import Job, RobotBehaviour, result_or_error, stop_base
from bt_envtool.behaviours.navigation import DEFAULT_PLANNER
from bt_envtool.errors import ErrorCode
from bt_envtool.geometry import Pose2D
from bt_envtool.robot import CameraFrame, JointGroup
from bt_envtool.robot_model import PR2_BASE
from bt_envtool.services import TimingRecorder
from bt_envtool.skills.map.costmap import LayeredCostmap
from bt_envtool.skills.navigation.exploration import ExplorationConfig, ExplorationWaypoint, plan_exploration
from bt_envtool.skills.navigation.floor_coverage import coverage
from bt_envtool.skills.navigation.head_scan import scan_sequence
from bt_envtool.skills.navigation.relaxed_planner import PlannerConfig, RelaxedPath
from bt_envtool.skills.navigation.replanning import plan_path

_log = logging.getLogger(__name__)

EXPLORE_COVERAGE = "/explore/coverage"  # float in [0, 1]: seen share of the searchable floor
# Exploration's reachability stays the rotation-invariant disc (its waypoints are places
# to turn round and look), padded as the disc planner's body was.
DEFAULT_EXPLORATION = ExplorationConfig(body_radius=PR2_BASE.body_radius + 0.06)


def _plan_waypoints(
    costmap: LayeredCostmap,
    pose: Pose2D,
    config: ExplorationConfig,
    visited: list[tuple[float, float]],
    timings: TimingRecorder,
) -> tuple[list[ExplorationWaypoint], float]:
    with timings.measure("exploration_planning"):
        waypoints = plan_exploration(costmap, pose, config, visited)
        seen = coverage(costmap, (pose.x, pose.y), config.body_radius, config.support_radius, visited)
    return waypoints, seen


class NextExplorationWaypoint(RobotBehaviour):
    """Plan exploration waypoints covering the reachable floor from where the robot is
    (rotations, wall following, frontiers; never through an obstruction) and take the
    first one in travel order.

    Inputs: /map/costmap, /perception/base_pose (Pose2D), /explore/visited
        (list[tuple[float, float]] [m]), /explore/attempts (int).
    Outputs: /explore/waypoint (ExplorationWaypoint), /explore/attempts (int, +1),
        /explore/coverage (float in [0, 1]).
    Failure codes: ``exploration_exhausted`` when nothing is left worth a look, or after
        ``max_attempts`` waypoints.
    """

    def __init__(
        self,
        name: str = "NextExplorationWaypoint",
        config: ExplorationConfig = DEFAULT_EXPLORATION,
        max_attempts: int = 40,
    ) -> None:
        super().__init__(name)
        self.config = config
        self.max_attempts = max_attempts
        self._job: Job[tuple[list[ExplorationWaypoint], float]] = Job()
        self.reads(keys.COSTMAP, keys.BASE_POSE, keys.VISITED)
        self.writes(keys.WAYPOINT, keys.EXPLORE_ATTEMPTS, EXPLORE_COVERAGE)

    def initialise(self) -> None:
        self._job.cancel()

    def update(self) -> Status:
        finished = self._job.poll()
        if finished is not None:
            waypoints, seen = finished.result()
            self.write(EXPLORE_COVERAGE, seen)
            if not waypoints:
                return self.fail(
                    ErrorCode.EXPLORATION_EXHAUSTED,
                    f"the reachable floor is explored ({100 * seen:.0f} % of it seen) and no object fits",
                )
            waypoint = waypoints[0]
            self.write(keys.WAYPOINT, waypoint)
            attempt = self.increment(keys.EXPLORE_ATTEMPTS)
            self.feedback_message = (
                f"waypoint {attempt}: {waypoint.kind} at ({waypoint.pose.x:.2f}, "
                f"{waypoint.pose.y:.2f}), {waypoint.gain_m2:.1f} m^2 new, "
                f"{len(waypoints) - 1} more"
            )
            return Status.SUCCESS
        if self._job.running:
            self.feedback_message = "planning exploration waypoints"
            return Status.RUNNING
        attempts = int(self.read(keys.EXPLORE_ATTEMPTS, 0))
        if attempts >= self.max_attempts:
            return self.fail(
                ErrorCode.EXPLORATION_EXHAUSTED, f"the budget of {self.max_attempts} exploration waypoints is spent"
            )
        pose: Pose2D = self.read(keys.BASE_POSE)
        visited = list(self.read(keys.VISITED, []))
        costmap: LayeredCostmap = self.read(keys.COSTMAP)
        self._job.start(
            self.services, _plan_waypoints, costmap.copy(), pose, self.config, visited, self.services.timings
        )
        self.feedback_message = "planning exploration waypoints"
        return Status.RUNNING

    def terminate(self, new_status: Status) -> None:
        if new_status == Status.INVALID and self.status == Status.RUNNING:
            self._job.cancel()


class PlanPathToWaypoint(RobotBehaviour):
    """A sound path (relaxed planner, unscanned space optimistic) from the robot to the
    exploration waypoint, ending at the waypoint's yaw.

    Inputs: /explore/waypoint (ExplorationWaypoint), /perception/base_pose, /map/costmap.
    Outputs: /explore/path (tuple[Pose2D, ...]), /explore/path_version (int, +1).
    Failure codes: ``waypoint_unreachable`` (only across an obstruction), or the planner's.
    """

    def __init__(
        self,
        name: str = "PlanPathToWaypoint",
        config: PlannerConfig = DEFAULT_PLANNER,
        goal_tolerance: float = 0.2,
        fallback_body_radius: float | None = PR2_BASE.body_radius,
    ) -> None:
        super().__init__(name)
        self.config = replace(config, goal_tolerance=goal_tolerance)
        self.fallback_body_radius = fallback_body_radius
        self._job: Job[tuple[RelaxedPath, PlannerConfig]] = Job()
        self.reads(keys.WAYPOINT, keys.BASE_POSE, keys.COSTMAP)
        self.writes(keys.WAYPOINT_PATH, keys.WAYPOINT_PATH_VERSION)

    def initialise(self) -> None:
        self._job.cancel()
        waypoint: ExplorationWaypoint | None = self.read(keys.WAYPOINT)
        if waypoint is None:
            return
        pose: Pose2D = self.read(keys.BASE_POSE)
        costmap: LayeredCostmap = self.read(keys.COSTMAP)
        self._job.start(
            self.services,
            plan_path,
            costmap.copy(),
            pose,
            (waypoint.pose.x, waypoint.pose.y),
            self.config,
            self.fallback_body_radius,
            self.services.timings,
            "waypoint_planning",
            waypoint.pose.yaw,
        )

    def update(self) -> Status:
        waypoint: ExplorationWaypoint | None = self.read(keys.WAYPOINT)
        if waypoint is None:
            return self.fail(ErrorCode.NO_WAYPOINT, "no exploration waypoint to plan to")
        finished = self._job.poll()
        if finished is None:
            self.feedback_message = f"planning to ({waypoint.pose.x:.2f}, {waypoint.pose.y:.2f})"
            return Status.RUNNING
        result, error = result_or_error(finished)
        if error is not None:
            return self.fail_from(error)
        assert result is not None
        plan, _ = result
        if not plan.is_sound:
            return self.fail(
                ErrorCode.WAYPOINT_UNREACHABLE,
                f"the waypoint at ({waypoint.pose.x:.2f}, {waypoint.pose.y:.2f}) "
                f"is only reachable across obstruction {plan.obstruction_ids[0]}",
            )
        self.write(keys.WAYPOINT_PATH, plan.poses)
        self.increment(keys.WAYPOINT_PATH_VERSION)
        self.feedback_message = f"{plan.length_m:.1f} m to the waypoint"
        return Status.SUCCESS

    def terminate(self, new_status: Status) -> None:
        if new_status == Status.INVALID and self.status == Status.RUNNING:
            self._job.cancel()


class LookAround(RobotBehaviour):
    """Stand still and sweep the head through the look-around poses of the waypoint's kind
    (:func:`~bt_envtool.skills.navigation.head_scan.scan_sequence`: pans all round at a near and a far
    tilt). A pose is done when the head has been within ``tolerance`` [rad] of it for a
    frame captured after at least ``settle_s`` [s], or after ``max_pose_s`` [s] anyway.
    Frames are taken and used by the Sense subtree; this only points the head.

    Inputs: /explore/waypoint (ExplorationWaypoint | None), /perception/frame (CameraFrame),
        /perception/base_pose (Pose2D).
    Outputs: /task/exploration_poses (int, +1 per completed look-around), /explore/visited
        (list[tuple[float, float]] [m], + where it looked from and the waypoint).
    """

    def __init__(
        self, name: str = "LookAround", settle_s: float = 0.5, tolerance: float = 0.05, max_pose_s: float = 3.0
    ) -> None:
        super().__init__(name)
        self.settle_s, self.tolerance, self.max_pose_s = settle_s, tolerance, max_pose_s
        self._poses: list[tuple[float, float]] = []
        self._index = 0
        self._commanded_at: float | None = None
        self.reads(keys.WAYPOINT, keys.FRAME, keys.BASE_POSE)
        self.writes(keys.EXPLORATION_POSES, keys.VISITED)

    def initialise(self) -> None:
        waypoint: ExplorationWaypoint | None = self.read(keys.WAYPOINT)
        self._poses = scan_sequence(waypoint.kind if waypoint is not None else "rotate")
        self._index = 0
        self._commanded_at = None
        stop_base(self.robot)

    def update(self) -> Status:
        now = self.robot.time
        target = self._poses[self._index]
        # Commanded every tick (a target holds only for the control period it was set in).
        self.robot.set_joint_targets(JointGroup.HEAD, np.array(target))
        if self._commanded_at is None:
            self._commanded_at = now
        head = self.robot.joint_positions(JointGroup.HEAD)
        reached = float(np.max(np.abs(head - np.asarray(target)))) <= self.tolerance
        frame: CameraFrame | None = self.read(keys.FRAME)
        settled_frame = frame is not None and frame.stamp >= self._commanded_at + self.settle_s
        if (reached and settled_frame) or now - self._commanded_at > self.max_pose_s:
            self._index += 1
            self._commanded_at = None
            if self._index == len(self._poses):
                return self._done()
        self.feedback_message = (
            f"head pose {self._index + 1}/{len(self._poses)}: pan {target[0]:+.2f}, tilt {target[1]:.2f} rad"
        )
        return Status.RUNNING

    def _done(self) -> Status:
        poses = self.increment(keys.EXPLORATION_POSES)
        pose: Pose2D = self.read(keys.BASE_POSE)
        visited = list(self.read(keys.VISITED, []))
        visited.append((pose.x, pose.y))
        waypoint: ExplorationWaypoint | None = self.read(keys.WAYPOINT)
        if waypoint is not None and math.hypot(waypoint.pose.x - pose.x, waypoint.pose.y - pose.y) > 0.05:
            visited.append((waypoint.pose.x, waypoint.pose.y))
        self.write(keys.VISITED, visited)
        self.feedback_message = f"looked around (exploration pose {poses})"
        return Status.SUCCESS


class SkipWaypoint(RobotBehaviour):
    """Give up on the current waypoint (it could not be reached): it joins the visited
    positions so the next plan leaves it out. SUCCESS, so exploration goes on.

    Inputs: /explore/waypoint (ExplorationWaypoint | None), /task/error (TaskError | None).
    Outputs: /explore/visited (list[tuple[float, float]] [m]).
    """

    def __init__(self, name: str = "SkipWaypoint") -> None:
        super().__init__(name)
        self.reads(keys.WAYPOINT)
        self.writes(keys.VISITED)

    def update(self) -> Status:
        waypoint: ExplorationWaypoint | None = self.read(keys.WAYPOINT)
        error: keys.TaskError | None = self.read(keys.ERROR)
        if waypoint is not None:
            visited = list(self.read(keys.VISITED, []))
            visited.append((waypoint.pose.x, waypoint.pose.y))
            self.write(keys.VISITED, visited)
        why = f" ({error.code})" if error is not None else ""
        self.feedback_message = "skipped the waypoint" + why
        return Status.SUCCESS
