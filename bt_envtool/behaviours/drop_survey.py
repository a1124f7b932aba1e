"""Looking at the floor the base will stand on to drop the object while the hands are
free (:mod:`~bt_envtool.skills.navigation.drop_survey`): carried, the object hides it.

The escape tree runs these after InverseAffordance: DropStanceSeen? (nothing to do), else
PlanDropSurvey, the guarded follow of its path, and LookAtDropStance; a survey that cannot
be made lets the attempt go on (the carry then stops before the floor it needs, as before).
"""

from __future__ import annotations

import logging
from dataclasses import replace

import numpy as np
from py_trees.common import Status

from bt_envtool.behaviours import keys
from bt_envtool.behaviours.base import Job, RobotBehaviour, look_at, result_or_error, stop_base
from bt_envtool.behaviours.navigation import DEFAULT_PLANNER
from bt_envtool.errors import ErrorCode, SkillError
from bt_envtool.geometry import BoolGrid, Pose2D
from bt_envtool.robot_model import PR2_BASE
from bt_envtool.skills.affordance.inverse_affordance import AffordanceQuery
from bt_envtool.skills.manipulation.grasp_reach import ReachConfig
from bt_envtool.skills.map.costmap import LayeredCostmap
from bt_envtool.skills.navigation.drop_survey import DropSurveyConfig, survey_poses, unseen_drop_stance
from bt_envtool.skills.navigation.relaxed_planner import PlannerConfig, RelaxedPath
from bt_envtool.skills.navigation.replanning import plan_path

_log = logging.getLogger(__name__)


def survey_config() -> DropSurveyConfig:
    """The survey's defaults, with the grasp's standoffs (``ReachConfig.standoffs``: from the
    nearest to the farthest the robot may choose)."""
    standoffs = ReachConfig().standoffs
    return DropSurveyConfig(standoffs=(min(standoffs), max(standoffs)))


def _unseen(behaviour: RobotBehaviour, config: DropSurveyConfig) -> BoolGrid | None:
    """The drop stance's unseen floor now (None: no crossing or query on the blackboard)."""
    crossing: Pose2D | None = behaviour.read(keys.CROSSING_POSE)
    query: AffordanceQuery | None = behaviour.read(keys.QUERY)
    if crossing is None or query is None:
        return None
    return unseen_drop_stance(behaviour.read(keys.COSTMAP), crossing, _lengths(query), config)


def _lengths(query: AffordanceQuery) -> tuple[float, float]:
    return (query.min_length, max(query.max_length, query.min_length))


class DropStanceSeen(RobotBehaviour):
    """SUCCESS when the floor the base may stand on to drop the object (any object the
    query admits) holds fewer than ``min_unseen`` unseen cells, or there is no crossing.

    Inputs: /manipulation/crossing_pose, /manipulation/query, /map/costmap.
    """

    def __init__(self, name: str = "DropStanceSeen?", config: DropSurveyConfig | None = None) -> None:
        super().__init__(name)
        self.config = config or survey_config()
        self.reads(keys.CROSSING_POSE, keys.QUERY, keys.COSTMAP)

    def update(self) -> Status:
        unseen = _unseen(self, self.config)
        if unseen is None or int(unseen.sum()) < self.config.min_unseen:
            self.feedback_message = "the drop stance's floor is seen"
            return Status.SUCCESS
        self.feedback_message = f"{int(unseen.sum())} cells of the drop stance's floor unseen"
        return Status.FAILURE


def _plan_survey(
    costmap: LayeredCostmap, start: Pose2D, poses: list[Pose2D], config: PlannerConfig
) -> tuple[RelaxedPath, Pose2D]:
    """A sound path to the first of ``poses`` that has one (the last error otherwise)."""
    last: SkillError | None = None
    for pose in poses:
        try:
            plan, _ = plan_path(
                costmap.copy(), start, (pose.x, pose.y), config, PR2_BASE.body_radius, None, "", pose.yaw
            )
        except SkillError as exc:
            last = exc
            continue
        if plan.is_sound:
            return plan, pose
    if last is not None:
        raise last
    raise SkillError("every survey pose is reachable only across an obstruction")


class PlanDropSurvey(RobotBehaviour):
    """A sound path (relaxed planner, unscanned space optimistic, as exploration's) to the
    nearest pose the drop stance's floor is seen from
    (:func:`~bt_envtool.skills.navigation.drop_survey.survey_poses`).

    Inputs: /manipulation/crossing_pose, /manipulation/query, /map/costmap, /perception/base_pose.
    Outputs: /explore/drop_survey_path (tuple[Pose2D, ...]), /explore/drop_survey_path_version (+1).
    Failure codes: ``waypoint_unreachable`` (no survey pose fits, or none is reachable).
    """

    def __init__(self, name: str = "PlanDropSurvey", config: DropSurveyConfig | None = None) -> None:
        super().__init__(name)
        self.config = config or survey_config()
        self.planner = replace(DEFAULT_PLANNER, goal_tolerance=0.2)
        self.reads(keys.CROSSING_POSE, keys.QUERY, keys.COSTMAP, keys.BASE_POSE)
        self.writes(keys.SURVEY_PATH, keys.SURVEY_PATH_VERSION)
        self._job: Job[tuple[RelaxedPath, Pose2D]] = Job()
        self._poses: list[Pose2D] = []

    def initialise(self) -> None:
        self._job.cancel()
        crossing: Pose2D | None = self.read(keys.CROSSING_POSE)
        query: AffordanceQuery | None = self.read(keys.QUERY)
        self._poses = []
        if crossing is None or query is None:
            return
        costmap: LayeredCostmap = self.read(keys.COSTMAP)
        self._poses = survey_poses(costmap, crossing, _lengths(query), self.config)
        if self._poses:
            self._job.start(self.services, _plan_survey, costmap, self.read(keys.BASE_POSE), self._poses, self.planner)

    def update(self) -> Status:
        if not self._poses:
            return self.fail(ErrorCode.WAYPOINT_UNREACHABLE, "no pose to see the drop stance's floor from fits")
        done = self._job.poll()
        if done is None:
            self.feedback_message = "planning to where the drop stance's floor is seen from"
            return Status.RUNNING
        result, error = result_or_error(done)
        if error is not None or result is None:
            return self.fail(ErrorCode.WAYPOINT_UNREACHABLE, f"no way to see the drop stance's floor from: {error}")
        plan, pose = result
        self.write(keys.SURVEY_PATH, plan.poses)
        self.increment(keys.SURVEY_PATH_VERSION)
        self.feedback_message = f"{plan.length_m:.1f} m to look at the drop stance from ({pose.x:.2f}, {pose.y:.2f})"
        _log.info("%s: %s", self.name, self.feedback_message)
        return Status.SUCCESS

    def terminate(self, new_status: Status) -> None:
        if new_status == Status.INVALID:
            self._job.cancel()


class LookAtDropStance(RobotBehaviour):
    """Stand still and point the head at the drop stance's unseen floor (the centroid of
    its unseen cells, recomputed every tick) until fewer than ``min_unseen`` cells are
    unseen, or ``max_s`` [s] have passed: SUCCESS either way (what stays unseen, the carry
    stops before and looks at).

    Inputs: /manipulation/crossing_pose, /manipulation/query, /map/costmap, /perception/base_pose.
    """

    def __init__(
        self, name: str = "LookAtDropStance", config: DropSurveyConfig | None = None, max_s: float = 6.0
    ) -> None:
        super().__init__(name)
        self.config = config or survey_config()
        self.max_s = max_s
        self._started = 0.0
        self.reads(keys.CROSSING_POSE, keys.QUERY, keys.COSTMAP, keys.BASE_POSE)

    def initialise(self) -> None:
        self._started = self.robot.time
        stop_base(self.robot)

    def update(self) -> Status:
        unseen = _unseen(self, self.config)
        if unseen is None or int(unseen.sum()) < self.config.min_unseen:
            self.feedback_message = "the drop stance's floor is seen"
            return Status.SUCCESS
        if self.robot.time - self._started > self.max_s:
            self.feedback_message = f"{int(unseen.sum())} cells of the drop stance's floor stay unseen; going on"
            _log.info("%s: %s", self.name, self.feedback_message)
            return Status.SUCCESS
        costmap: LayeredCostmap = self.read(keys.COSTMAP)
        rows, cols = np.nonzero(unseen)
        g = costmap.grid
        x, y = (
            g.origin_x + (float(cols.mean()) + 0.5) * g.resolution,
            g.origin_y + (float(rows.mean()) + 0.5) * g.resolution,
        )
        look_at(self, self.read(keys.BASE_POSE), (x, y, 0.0))
        stop_base(self.robot)
        self.feedback_message = f"looking at {int(unseen.sum())} unseen cells of the drop stance's floor"
        return Status.RUNNING
