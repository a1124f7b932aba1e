"""Regrasping (issue 12): where the loaded robot cannot reach the crossing at the heading it
needs, it puts the object down on a support, walks round it and grasps it again from the
stance that leads to the crossing (the search is
:func:`~bt_envtool.skills.navigation.regrasp_search.find_regrasp`).

The tree (``trees/escape.py``) composes: PlanRegrasp, the carry to the put-down pose
(CarryToCrossing on its route), PutDownToRegrasp, back off, tuck, SeeObjectAgain, the
grasp, PlanCarry again.
"""

from __future__ import annotations

import logging
import math
from collections import Counter
from collections.abc import Callable, Sequence

from py_trees.common import Status

from bt_envtool.behaviours import keys
from bt_envtool.behaviours.base import Job, RobotBehaviour, look_at, result_or_error
from bt_envtool.behaviours.carry import (
    CarryProblem,
    drop_pose_for,
    held_footprint,
    low_furniture_cells,
    slid_goal,
    violated_polygon,
)
from bt_envtool.behaviours.drop import DropObject
from bt_envtool.behaviours.motion import GraspedObject, box_estimate
from bt_envtool.errors import ErrorCode
from bt_envtool.geometry import Pose2D
from bt_envtool.robot import ARMS, JointGroup
from bt_envtool.scenario import MapBox
from bt_envtool.skills.manipulation.grasp_geometry import BoxEstimate, GraspConfig
from bt_envtool.skills.manipulation.grasp_planning import GraspPlanningConfig, plan_drop
from bt_envtool.skills.manipulation.grasp_stance import object_cells, stance_options
from bt_envtool.skills.manipulation.motion_scripts import ExecutionConfig, Script, drop_script
from bt_envtool.skills.map.costmap import LayeredCostmap
from bt_envtool.skills.navigation.regrasp_search import (
    RegraspPlan,
    RegraspSearch,
    RegraspStance,
    Support,
    describe_rejections,
    find_regrasp,
)
from bt_envtool.skills.navigation.relaxed_planner import PlannerConfig
from bt_envtool.skills.perception.observations import Candidate

_log = logging.getLogger(__name__)


def map_supports(boxes: Sequence[MapBox], thickness: float, grasp: GraspConfig) -> list[Support]:
    """The static map's boxes an object ``thickness`` [m] thick can lie on and be pinched
    from again: their tops between the grasp's lowest bottom and highest top."""
    out = []
    for b in boxes:
        height = float(b.size[2])
        if grasp.min_bottom_height <= height <= grasp.max_top_height - thickness:
            out.append(Support((float(b.center[0]), float(b.center[1])), (b.size[0], b.size[1]), b.yaw, height))
    return out


def stances_for_object(
    candidate: Candidate, grasp: GraspConfig
) -> Callable[[LayeredCostmap, Pose2D], list[RegraspStance]]:
    """The regrasp search's stance generator for ``candidate`` lying at another pose: both
    ends of its length axis whose dock is clear (:func:`stance_options`)."""

    def stances(costmap: LayeredCostmap, pose: Pose2D) -> list[RegraspStance]:
        box = BoxEstimate(
            (pose.x, pose.y), pose.yaw, candidate.length, candidate.width, candidate.thickness, candidate.top_height
        )
        return [
            RegraspStance(s.base_pose, s.approach_pose, s.object_ahead) for s in stance_options(costmap, box, grasp)
        ]

    return stances


def _regrasp_job(
    costmap: LayeredCostmap,
    start: Pose2D,
    supports: list[Support],
    stances: Callable[[LayeredCostmap, Pose2D], list[RegraspStance]],
    search: RegraspSearch,
) -> tuple[RegraspPlan | None, Counter[str]]:
    tally: Counter[str] = Counter()
    return find_regrasp(costmap, start, supports, stances, search, tally), tally


class PlanRegrasp(RobotBehaviour):
    """Find where to put the held object down and grasp it again so that a carry route
    reaches the drop pose (PlanCarry found none from the grasp it holds): the map's boxes
    of a height the object can be pinched from (:func:`map_supports`) at four headings,
    ranked by total path length.

    Inputs: /manipulation/held, /manipulation/crossing_pose, /map/costmap,
        /perception/base_pose, /manipulation/violation, /perception/obstructions (the
        crossing slides where the loaded robot does not fit, as PlanCarry has it).
    Outputs: /manipulation/regrasp (RegraspPlan), /manipulation/carry_route (the carry to
        the put-down pose).
    Failure codes: ``no_carry_route`` (no put-down place leads on), ``no_held_object``.
    """

    def __init__(
        self,
        name: str = "PlanRegrasp",
        planner: PlannerConfig | None = None,
        grasp: GraspConfig | None = None,
        drop_offset: float = 0.0,
    ) -> None:
        super().__init__(name)
        self.planner = planner or PlannerConfig(unscanned_is_lethal=False, time_budget_s=20.0)
        self.grasp = grasp or GraspConfig()
        self.drop_offset = drop_offset
        self.reads(keys.HELD, keys.CROSSING_POSE, keys.COSTMAP, keys.BASE_POSE, keys.VIOLATION, keys.OBSTRUCTIONS)
        self.writes(keys.REGRASP, keys.CARRY_ROUTE)
        self._job: Job[tuple[RegraspPlan | None, Counter[str]]] = Job()
        self._supports = 0

    def initialise(self) -> None:
        held: GraspedObject | None = self.read(keys.HELD)
        crossing: Pose2D | None = self.read(keys.CROSSING_POSE)
        if held is None or crossing is None:
            return
        costmap: LayeredCostmap = self.read(keys.COSTMAP)
        candidate = held.candidate
        supports = map_supports(self.services.map_boxes, candidate.thickness, self.grasp)
        self._supports = len(supports)
        offset = self.drop_offset
        footprint = held_footprint(self, held)
        furniture = low_furniture_cells(self, costmap, held)
        exempt = object_cells(costmap.grid, box_estimate(candidate), 0.1) | furniture
        # As PlanCarry will have it after the regrasp: slid to where the loaded robot fits.
        drop = drop_pose_for(crossing, held.object_ahead - offset)
        problem = CarryProblem(costmap, exempt, crossing, self.read(keys.BASE_POSE), violated_polygon(self))
        _, crossing, _ = slid_goal(self, problem, footprint, drop)
        search = RegraspSearch(
            footprint=footprint,
            object_size=(candidate.length, candidate.width),
            object_ahead=held.object_ahead,
            drop_for=lambda ahead: drop_pose_for(crossing, ahead - offset),
            planner=self.planner,
            load_exempt=exempt,
            furniture_exempt=furniture,
        )
        self._job.start(
            self.services,
            _regrasp_job,
            costmap.copy(),
            self.read(keys.BASE_POSE),
            supports,
            stances_for_object(candidate, self.grasp),
            search,
        )

    def update(self) -> Status:
        if not self._job.running and self.read(keys.HELD) is None:
            return self.fail(ErrorCode.NO_HELD_OBJECT, "nothing held to put down and grasp again")
        done = self._job.poll()
        if done is None:
            self.feedback_message = f"searching {self._supports} support(s) for a regrasp"
            return Status.RUNNING
        found, error = result_or_error(done)
        if error is not None:
            return self.fail_from(error)
        plan, tally = found if found is not None else (None, Counter[str]())
        if plan is None:
            return self.fail(
                ErrorCode.NO_CARRY_ROUTE,
                f"no route for the robot with its load, and none of {self._supports} support(s) is a place "
                f"to put it down and grasp it again from a stance that leads to the crossing "
                f"({describe_rejections(tally)})",
            )
        self.write(keys.REGRASP, plan)
        self.write(keys.CARRY_ROUTE, plan.put_down)
        o = plan.object_pose
        self.feedback_message = (
            f"regrasp at ({o.x:.2f}, {o.y:.2f}, {math.degrees(o.yaw):.0f} deg): {plan.length_m:.1f} m in all"
        )
        return Status.SUCCESS

    def terminate(self, new_status: Status) -> None:
        if new_status == Status.INVALID:
            self._job.cancel()


class PutDownToRegrasp(DropObject):
    """Lay the held object on the regrasp's support: lower it until its bottom is
    ``clearance`` [m] above the support's top (or as low as both arms reach above that),
    open, retract the hands, raise them; the base stays still.

    Inputs: /manipulation/held, /manipulation/regrasp. Outputs: /manipulation/held (None),
        /manipulation/held_object_box (None), /task/regrasps (+1).
    Failure codes: ``ik_failed``, ``manipulation_timeout``.
    """

    def __init__(
        self, name: str = "PutDownToRegrasp", execution: ExecutionConfig | None = None, clearance: float = 0.015
    ) -> None:
        super().__init__(name, execution)
        self.clearance = clearance
        self.reads(keys.REGRASP)
        self.writes(keys.REGRASPS)

    def plan(self) -> tuple[Callable[..., object], tuple[object, ...]]:
        plan: RegraspPlan = self.read(keys.REGRASP)
        held: GraspedObject = self.read(keys.HELD)
        height = plan.support.height + held.box_base.size[2] / 2 + self.clearance  # the tool holds mid-edge
        current = {a: self.robot.joint_positions(a) for a in ARMS}
        torso = float(self.robot.joint_positions(JointGroup.TORSO)[0])
        return plan_drop, (self.robot.kinematics, current, torso, GraspPlanningConfig(drop_height=height))

    def script(self, planned: object) -> Script:
        self.increment(keys.REGRASPS)
        return drop_script(planned, self.execution)  # type: ignore[arg-type]


class SeeObjectAgain(RobotBehaviour):
    """Look at where the object was put down until perception has it there again: a
    present candidate whose centre lies within ``tolerance`` [m] of the planned place and
    whose length is within ``tolerance`` of the held object's; it becomes the target.

    Inputs: /manipulation/regrasp, /perception/candidates, /perception/base_pose,
        /manipulation/target_candidate_id.
    Outputs: /manipulation/target_candidate_id, /manipulation/target.
    Failure codes: ``no_target`` (not seen there within ``budget_s`` [s] of simulated time).
    """

    def __init__(self, name: str = "SeeObjectAgain", tolerance: float = 0.3, budget_s: float = 15.0) -> None:
        super().__init__(name)
        self.tolerance, self.budget_s = tolerance, budget_s
        self.reads(keys.REGRASP, keys.CANDIDATES, keys.BASE_POSE, keys.TARGET_CANDIDATE_ID)
        self.writes(keys.TARGET_CANDIDATE_ID, keys.TARGET)
        self._started = 0.0

    def initialise(self) -> None:
        self._started = self.robot.time

    def update(self) -> Status:
        plan: RegraspPlan = self.read(keys.REGRASP)
        o = plan.object_pose
        look_at(self, self.read(keys.BASE_POSE), (o.x, o.y, plan.support.height))
        found = self._find(plan)
        if found is not None:
            self.write(keys.TARGET_CANDIDATE_ID, found.candidate_id)
            self.write(keys.TARGET, found)
            self.feedback_message = (
                f"candidate {found.candidate_id} seen at ({found.center_xy[0]:.2f}, {found.center_xy[1]:.2f})"
            )
            return Status.SUCCESS
        if self.robot.time - self._started > self.budget_s:
            return self.fail(ErrorCode.NO_TARGET, f"the object put down at ({o.x:.2f}, {o.y:.2f}) is not seen there")
        self.feedback_message = "looking at the object put down"
        return Status.RUNNING

    def _find(self, plan: RegraspPlan) -> Candidate | None:
        o = plan.object_pose
        length = plan.object_size[0]
        near = [
            c
            for c in self.read(keys.CANDIDATES, [])
            if math.dist(c.center_xy, (o.x, o.y)) <= self.tolerance and abs(c.length - length) <= self.tolerance
        ]
        if not near:
            return None
        wanted = self.read(keys.TARGET_CANDIDATE_ID)
        return min(near, key=lambda c: (c.candidate_id != wanted, math.dist(c.center_xy, (o.x, o.y))))


__all__ = ["PlanRegrasp", "PutDownToRegrasp", "SeeObjectAgain", "map_supports", "stances_for_object"]
