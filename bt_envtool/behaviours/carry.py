"""Carrying the object to the obstruction: the route with the load's footprint, and driving
it while watching for slips (paper V-B).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, replace

import numpy as np
from py_trees.common import Status

from bt_envtool.behaviours import keys
from bt_envtool.behaviours.base import Job, RobotBehaviour, look_at, result_or_error, stop_base
from bt_envtool.behaviours.motion import GraspedObject, box_estimate, to_world_box
from bt_envtool.errors import ErrorCode, NoPathFound, ObjectSlipped, SkillError, StartOccupied
from bt_envtool.geometry import FloatArray, Pose2D
from bt_envtool.robot import ARMS, GRIPPERS, ArmKinematics, JointGroup, arms_floor_points
from bt_envtool.skills.manipulation.grasp_geometry import BoxEstimate, turned
from bt_envtool.skills.manipulation.grasp_stance import GraspStance, object_cells
from bt_envtool.skills.map.costmap import LayeredCostmap
from bt_envtool.skills.map.footprint import Footprint, loaded_base
from bt_envtool.skills.map.furniture import furniture_below, on_furniture
from bt_envtool.skills.navigation.carry_planning import (
    CarryRoute,
    load_polygon,
    loaded_outline,
    plan_carry_route,
    slide_drop_pose,
)
from bt_envtool.skills.navigation.guarded_following import GuardConfig, GuardedFollower
from bt_envtool.skills.navigation.path_following import FollowerConfig
from bt_envtool.skills.navigation.relaxed_planner import PlannerConfig
from bt_envtool.skills.perception.boxes import OrientedBox
from bt_envtool.skills.perception.slip_monitor import HeldObjectMonitor

_log = logging.getLogger(__name__)

# The loaded footprint is grown by this on every side when planning (the follower's
# corner cutting and heading error, larger at the load's far end 1.4 m ahead).
CARRY_MARGIN = 0.04  # [m]
# The held object's bottom (the fingers under its edges) passes this far above furniture [m].
LOAD_CLEARANCE = 0.08
# Unscanned floor is planned through optimistically, as for the global plan;
# CarryToCrossing stops short of it and looks (over the board) until it is seen.
CARRY_PLANNER = PlannerConfig(unscanned_is_lethal=False, time_budget_s=20.0)


# --- carry ---------------------------------------------------------------------------------------
def drop_pose_for(crossing: Pose2D, object_ahead: float) -> Pose2D:
    """The base pose that holds the object's centre over the crossing centre, heading along it."""
    return Pose2D(
        crossing.x - object_ahead * math.cos(crossing.yaw),
        crossing.y - object_ahead * math.sin(crossing.yaw),
        crossing.yaw,
    )


def held_footprint(
    behaviour: RobotBehaviour, held: GraspedObject, arm_q: Mapping[JointGroup, FloatArray] | None = None
) -> Footprint:
    """The loaded footprint (grown by :data:`CARRY_MARGIN`) of the robot holding ``held``:
    the base, the load and the arms holding it at joint positions ``arm_q`` (default: where
    they are now)."""
    robot = behaviour.robot
    torso = float(robot.joint_positions(JointGroup.TORSO)[0])
    q = dict(arm_q) if arm_q is not None else {g: robot.joint_positions(g) for g in ARMS}
    return loaded_footprint(robot.kinematics, held.box_base, q, torso, behaviour.name)


def loaded_footprint(
    kinematics: ArmKinematics, box_base: OrientedBox, arm_q: Mapping[JointGroup, FloatArray], torso: float, who: str
) -> Footprint:
    """:func:`held_footprint` for the held box (base frame) and the arms at ``arm_q``."""
    b = box_base
    arms = arms_floor_points(kinematics, dict(arm_q), torso)
    load = loaded_outline(load_polygon(b.size[0], b.size[1], b.center[0]), arms)
    _log.info(
        "%s: the load with the arms holding it spans x [%.2f, %.2f], y [%.2f, %.2f] m (base frame)",
        who,
        load[:, 0].min(),
        load[:, 0].max(),
        load[:, 1].min(),
        load[:, 1].max(),
    )
    return loaded_base(load, CARRY_MARGIN)


def carry_leads_on(
    costmap: LayeredCostmap, box: BoxEstimate, crossing: Pose2D, planner: PlannerConfig | None = None
) -> Callable[[GraspStance], bool]:
    """Whether a carry route leads from a grasp stance at ``box`` to the drop pose at
    ``crossing`` (for ranking stances by the carry they lead to, before the grasp): the
    loaded footprint estimated from the box alone (the arms are not known yet)."""
    config = planner or CARRY_PLANNER
    exempt = object_cells(costmap.grid, box, 0.1)

    def leads_on(stance: GraspStance) -> bool:
        held = turned(box) if stance.across else box  # its extents along and across the base
        footprint = loaded_base(load_polygon(held.length, held.width, stance.object_ahead), CARRY_MARGIN)
        drop = drop_pose_for(crossing, stance.object_ahead)
        try:
            plan_carry_route(costmap, stance.base_pose, drop, footprint, config, load_exempt=exempt)
        except SkillError:
            return False
        return True

    return leads_on


def low_furniture_cells(behaviour: RobotBehaviour, costmap: LayeredCostmap, held: GraspedObject) -> np.ndarray:
    """The cells of the static map's boxes that the held object passes above
    (:func:`furniture_below`, ``LOAD_CLEARANCE`` under its bottom)."""
    bottom = held.box_base.center[2] - held.box_base.size[2] / 2
    return furniture_below(costmap.grid, behaviour.services.map_boxes, bottom, LOAD_CLEARANCE)


def lifted_off(behaviour: RobotBehaviour, costmap: LayeredCostmap, held: GraspedObject) -> LayeredCostmap:
    """A copy of ``costmap`` for planning the carry. Where the held object was lifted off
    map furniture (its centre over a map box), the obstacle cells seen where it lay are the
    object's own (the furniture is in the static layer): they are cleared, so the base may
    pass under where its overhang was. Lifted off a perceived support, they stay (they
    hold the support too)."""
    out = costmap.copy()
    c = held.candidate
    if on_furniture(c.center_xy, behaviour.services.map_boxes):
        out.obstacles &= ~object_cells(costmap.grid, box_estimate(c), 0.1)
    return out


def violated_polygon(behaviour: RobotBehaviour) -> FloatArray | None:
    """The polygon of the obstruction the carry resolves (/manipulation/violation's, among
    /perception/obstructions), or None."""
    violation = behaviour.read(keys.VIOLATION)
    track = next(
        (t for t in behaviour.read(keys.OBSTRUCTIONS, []) if violation and t.report_id == violation.obstruction_id),
        None,
    )
    return None if track is None else np.asarray(track.polygon, dtype=float)


@dataclass(frozen=True)
class CarryProblem:
    """What a carry of the held object is planned on (the blackboard read once): the
    costmap with the object lifted off, the cells the load may pass above, the crossing
    and the base's start."""

    costmap: LayeredCostmap
    exempt: np.ndarray
    crossing: Pose2D
    start: Pose2D
    obstruction: FloatArray | None


def carry_problem(behaviour: RobotBehaviour, held: GraspedObject, crossing: Pose2D) -> CarryProblem:
    """PlanCarry's problem for ``held`` carried to ``crossing`` from where the base stands."""
    costmap = lifted_off(behaviour, behaviour.read(keys.COSTMAP), held)
    exempt = object_cells(costmap.grid, box_estimate(held.candidate), 0.1)  # its old place and support
    exempt |= low_furniture_cells(behaviour, costmap, held)
    return CarryProblem(costmap, exempt, crossing, behaviour.read(keys.BASE_POSE), violated_polygon(behaviour))


def carry_check(behaviour: RobotBehaviour, held: GraspedObject) -> Callable[[Mapping[JointGroup, FloatArray]], bool]:
    """Whether the robot holding ``held`` with its arms at given joint positions has a carry
    route from where it stands to the crossing (/manipulation/crossing_pose): PlanCarry's
    problem, read now, planned for the footprint those arms make (the grasp's choice of arm
    posture, :func:`~bt_envtool.skills.manipulation.grasp_planning.plan_grasp`). Always
    True without a crossing."""
    crossing: Pose2D | None = behaviour.read(keys.CROSSING_POSE)
    if crossing is None:
        return lambda _arms: True
    problem = carry_problem(behaviour, held, crossing)
    goal = drop_pose_for(crossing, held.object_ahead)
    kinematics, torso = behaviour.robot.kinematics, float(behaviour.robot.joint_positions(JointGroup.TORSO)[0])

    def carries(arm_q: Mapping[JointGroup, FloatArray]) -> bool:  # runs in the planning job
        footprint = loaded_footprint(kinematics, held.box_base, arm_q, torso, behaviour.name)
        drop, _, _ = slid_goal(behaviour, problem, footprint, goal)
        try:
            _plan_carry_job(problem, drop, footprint, CARRY_PLANNER)
        except SkillError:
            return False
        return True

    return carries


def slid_goal(
    behaviour: RobotBehaviour, problem: CarryProblem, footprint: Footprint, goal: Pose2D
) -> tuple[Pose2D, Pose2D, float]:
    """Where the loaded robot (``footprint``) does not fit at the drop pose ``goal``, the
    drop pose and the crossing slid sideways along the obstruction to the nearest place
    where it does (``slide_drop_pose``); with the slide [m] (left +)."""
    slide = None
    if problem.obstruction is not None:
        slide = slide_drop_pose(problem.costmap, footprint, goal, problem.obstruction, load_exempt=problem.exempt)
    if not slide:
        return goal, problem.crossing, 0.0
    _log.info(
        "%s: the loaded robot does not fit at the drop pose; the crossing slides %.2f m sideways", behaviour.name, slide
    )
    nx, ny = -math.sin(goal.yaw), math.cos(goal.yaw)
    c = problem.crossing
    return (
        Pose2D(goal.x + slide * nx, goal.y + slide * ny, goal.yaw),
        Pose2D(c.x + slide * nx, c.y + slide * ny, c.yaw),
        slide,
    )


def _plan_carry_job(problem: CarryProblem, goal: Pose2D, footprint: Footprint, planner: PlannerConfig) -> CarryRoute:
    return plan_carry_route(
        problem.costmap, problem.start, goal, footprint, planner, load_exempt=problem.exempt, seen_floor_first=True
    )


class PlanCarry(RobotBehaviour):
    """Plan the carry to the drop pose (the object's centre over the crossing centre,
    heading along the crossing) with the footprint of the robot and its load
    (:func:`~bt_envtool.skills.navigation.carry_planning.plan_carry_route`: the footprint
    planner; the loaded robot turns where its swept footprint fits, never across an
    obstruction, and ends at the exact drop heading).

    Where the loaded robot (its load and the arms holding it) does not fit at the drop pose,
    the crossing slides sideways along the obstruction to the nearest place where it does
    (:func:`~bt_envtool.skills.navigation.carry_planning.slide_drop_pose`).

    Inputs: /manipulation/held (GraspedObject), /manipulation/crossing_pose (Pose2D),
        /map/costmap, /perception/base_pose, /manipulation/violation,
        /perception/obstructions.
    Outputs: /manipulation/carry_route (CarryRoute), /manipulation/drop_pose (Pose2D),
        /manipulation/crossing_pose (slid), /manipulation/drop_slide (float) [m].
    Failure codes: ``no_carry_route`` (no route without crossing an obstruction, or the
        loaded robot cannot move off its stance; the tool-use loop may try again, where the
        task's own ``no_path_found`` and ``start_occupied`` are final),
        ``unreachable_drop_pose``, ``planning_timeout``, ``no_held_object``.

    ``drop_offset`` [m] moves the drop pose along the crossing (an experiment's knob: a
    deliberately misplaced drop; 0 in normal runs).
    """

    def __init__(self, name: str = "PlanCarry", planner: PlannerConfig | None = None, drop_offset: float = 0.0) -> None:
        super().__init__(name)
        self.drop_offset = drop_offset
        self.planner = planner or CARRY_PLANNER
        self.reads(keys.HELD, keys.CROSSING_POSE, keys.COSTMAP, keys.BASE_POSE, keys.VIOLATION, keys.OBSTRUCTIONS)
        self.writes(keys.CARRY_ROUTE, keys.DROP_POSE, keys.CROSSING_POSE, keys.DROP_SLIDE)
        self._job: Job[CarryRoute] = Job()
        self._goal: Pose2D | None = None
        self._crossing: Pose2D | None = None
        self._slide = 0.0

    def initialise(self) -> None:
        held: GraspedObject | None = self.read(keys.HELD)
        crossing: Pose2D | None = self.read(keys.CROSSING_POSE)
        if held is None or crossing is None:
            return
        footprint = held_footprint(self, held)
        problem = carry_problem(self, held, crossing)
        goal = drop_pose_for(crossing, held.object_ahead - self.drop_offset)
        self._goal, self._crossing, self._slide = slid_goal(self, problem, footprint, goal)
        self._job.start(self.services, _plan_carry_job, problem, self._goal, footprint, self.planner)

    def update(self) -> Status:
        if self._goal is None:
            return self.fail(ErrorCode.NO_HELD_OBJECT, "nothing held, or no crossing to carry it to")
        done = self._job.poll()
        if done is None:
            self.feedback_message = "planning the carry with the load's footprint"
            return Status.RUNNING
        route, error = result_or_error(done)
        if isinstance(error, NoPathFound):  # the carry's, not the task's: the loop may try again
            return self.fail(ErrorCode.NO_CARRY_ROUTE, f"no route for the robot with its load: {error}")
        if isinstance(error, StartOccupied):  # hemmed in with the load where it grasped: the world's doing
            return self.fail(ErrorCode.NO_CARRY_ROUTE, f"the robot with its load cannot move off its stance: {error}")
        if error is not None:
            return self.fail_from(error)
        assert route is not None
        self.write(keys.CARRY_ROUTE, route)
        self.write(keys.DROP_POSE, self._goal)
        self.write(keys.CROSSING_POSE, self._crossing)
        self.write(keys.DROP_SLIDE, self._slide)
        self.feedback_message = f"carry route: {route.length_m:.1f} m, {route.turns_in_place} turn(s) in place"
        return Status.SUCCESS

    def terminate(self, new_status: Status) -> None:
        if new_status == Status.INVALID:
            self._job.cancel()


class CarryToCrossing(RobotBehaviour):
    """Drive the carry route with the guarded follower, holding the route's headings and
    checking the loaded footprint ahead, while watching the object: the fingers every tick, the camera every frame
    (paper V-B's slips). The head looks at unscanned floor the base will need along the
    route (where it stops before it, or before it gets there: carried backwards, the
    route's floor is behind the camera), else past the load's far end (over the board: the
    floor ~2.5 m ahead shows above its far edge).

    Inputs: /manipulation/carry_route, /manipulation/held, /map/costmap,
        /perception/base_pose, /perception/base_velocity, /perception/frame,
        /perception/frame_seq.
    Outputs: /manipulation/held_object_box (OrientedBox, world, every tick), /task/slips.
    Failure codes: ``object_slipped`` (with the last seen pose); ``path_blocked`` when it
        stood still in front of unscanned floor or an obstacle (named in the message) for
        ``blocked_timeout_s`` [s], or got no
        further along the route for the guard's ``stall_timeout_s``.
    """

    def __init__(self, name: str = "CarryToCrossing", speed: float = 0.3, blocked_timeout_s: float = 20.0) -> None:
        super().__init__(name)
        self.config = FollowerConfig(max_speed=speed, track_heading=True)
        self.guard = GuardConfig(blocked_timeout_s=blocked_timeout_s, look_ahead=None, turn_to_look=None)
        self.reads(
            keys.CARRY_ROUTE, keys.HELD, keys.BASE_POSE, keys.BASE_VELOCITY, keys.FRAME, keys.FRAME_SEQ, keys.COSTMAP
        )
        self.writes(keys.HELD_OBJECT_BOX, keys.SLIPS)
        self._started = False
        self._follower = GuardedFollower(self.config, self.guard)
        self._monitor: HeldObjectMonitor | None = None
        self._seq = 0

    def initialise(self) -> None:
        held: GraspedObject = self.read(keys.HELD)
        self._monitor = HeldObjectMonitor(held.box_base, held.hold_angles)
        self._started = False
        self._seq = int(self.read(keys.FRAME_SEQ, 0))

    def _start(self, route: CarryRoute) -> None:
        self._follower.guard = replace(self.guard, footprint=route.footprint.with_margin(0.0))
        self._follower.start(route.poses, load_exempt=route.load_exempt)
        self._started = True

    def update(self) -> Status:
        route: CarryRoute = self.read(keys.CARRY_ROUTE)
        held: GraspedObject = self.read(keys.HELD)
        pose: Pose2D = self.read(keys.BASE_POSE)
        assert self._monitor is not None
        self.write(keys.HELD_OBJECT_BOX, to_world_box(pose, held.box_base))
        try:
            self._watch(held)
        except ObjectSlipped as exc:
            stop_base(self.robot)
            self.increment(keys.SLIPS)
            return self.fail_from(exc)
        if not self._started:
            self._start(route)
        cmd = self._follower.step(
            self.read(keys.COSTMAP),
            pose,
            self.read(keys.BASE_VELOCITY, np.zeros(3)),
            self.services.control_dt,
            self.robot.time,
        )
        self.robot.set_base_velocity(cmd.vx, cmd.vy, cmd.wz)
        if cmd.look_xy is not None:  # floor it must see: stopped before it, or further along
            look_at(self, pose, (cmd.look_xy[0], cmd.look_xy[1], 0.0))
        else:
            far = pose.to_world((held.box_base.center[0] + held.box_base.size[0] / 2 + 1.0, 0.0))
            look_at(self, pose, (float(far[0]), float(far[1]), 0.0))
        if cmd.stalled:
            stop_base(self.robot)
            return self.fail(
                ErrorCode.PATH_BLOCKED,
                f"no progress along the carry route for {self.guard.stall_timeout_s:.0f} s "
                f"at ({pose.x:.2f}, {pose.y:.2f})",
            )
        if cmd.blocking_xy is not None and cmd.timed_out:
            stop_base(self.robot)
            x, y = cmd.blocking_xy
            costmap: LayeredCostmap = self.read(keys.COSTMAP)
            row, col = costmap.grid.world_to_cell(x, y)
            what = "an obstacle" if costmap.obstacles[row, col] or costmap.static[row, col] else "unscanned floor"
            return self.fail(
                ErrorCode.PATH_BLOCKED,
                f"{what} at ({x:.2f}, {y:.2f}) blocked the carry route for "
                f"{self.guard.blocked_timeout_s:.0f} s while carrying",
            )
        if cmd.done:
            stop_base(self.robot)
            self.feedback_message = "at the drop pose"
            return Status.SUCCESS
        self.feedback_message = f"carrying: {cmd.follow.distance_remaining:.1f} m to go" + (
            "" if cmd.blocking_xy is None else ", looking at unscanned floor ahead"
        )
        return Status.RUNNING

    def _watch(self, held: GraspedObject) -> None:
        assert self._monitor is not None
        r = self.robot
        self._monitor.check_grip(
            {g: float(r.joint_positions(g)[0]) for g in GRIPPERS}, {g: r.gripper_in_contact(g) for g in GRIPPERS}
        )
        seq = int(self.read(keys.FRAME_SEQ, 0))
        if seq != self._seq:
            self._seq = seq
            self._monitor.check_view(self.read(keys.FRAME))

    def terminate(self, new_status: Status) -> None:
        if self.status == Status.RUNNING and self._robot is not None:
            stop_base(self.robot)
