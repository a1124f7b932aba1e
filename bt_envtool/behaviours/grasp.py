"""Approaching and grasping the target (paper IV-D): the stance, the straight dock, the
dual-arm edge pinch planned with IK and RRT-Connect and executed by friction, the camera's
check that it rose with the hands, and letting go after a failure.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable

import numpy as np
from py_trees.common import Status

from bt_envtool.behaviours import keys
from bt_envtool.behaviours.base import Job, RobotBehaviour, look_at, result_or_error, stop_base
from bt_envtool.behaviours.carry import carry_check, carry_leads_on
from bt_envtool.behaviours.motion import (
    GraspedObject,
    ScriptBehaviour,
    box_estimate,
    current_target,
    to_world_box,
)
from bt_envtool.behaviours.navigation import DEFAULT_PLANNER
from bt_envtool.errors import (
    ErrorCode,
    GoalOccupied,
    GraspFailed,
    InvalidCandidate,
    ManipulationError,
    ManipulationTimeout,
    NoPathFound,
    ObjectSlipped,
    SkillError,
)
from bt_envtool.geometry import Pose2D
from bt_envtool.robot import ARMS, ArmKinematics, JointGroup
from bt_envtool.robot_model import PR2_BASE
from bt_envtool.skills.affordance.inverse_affordance import AffordanceQuery
from bt_envtool.skills.manipulation.grasp_geometry import (
    GraspConfig,
    HandPoses,
    can_pinch,
    hand_poses,
    nearest_axis,
    turned,
)
from bt_envtool.skills.manipulation.grasp_planning import PlannedGrasp, plan_grasp, plan_release
from bt_envtool.skills.manipulation.grasp_reach import choose_standoff
from bt_envtool.skills.manipulation.grasp_stance import (
    GraspStance,
    choose_stance,
    dock_blocker,
    object_cells,
    straight_move_clear,
)
from bt_envtool.skills.manipulation.map_obstacles import map_obstacles_near
from bt_envtool.skills.manipulation.motion_scripts import ExecutionConfig, Script, grasp_script, release_script
from bt_envtool.skills.map.costmap import LayeredCostmap
from bt_envtool.skills.navigation.path_following import FollowerConfig, PathFollower
from bt_envtool.skills.navigation.relaxed_planner import PlannerConfig
from bt_envtool.skills.navigation.replanning import plan_path
from bt_envtool.skills.perception.boxes import OrientedBox
from bt_envtool.skills.perception.observations import Candidate
from bt_envtool.skills.perception.slip_monitor import measure_held, min_far_end_rise

_log = logging.getLogger(__name__)


# --- stance and approach ---------------------------------------------------------------
def _stance_and_path(
    costmap: LayeredCostmap,
    pose: Pose2D,
    candidate: Candidate,
    crossing: Pose2D | None,
    config: GraspConfig,
    planner: PlannerConfig,
    arms: tuple[ArmKinematics, dict[JointGroup, np.ndarray], float],
    min_length: float | None = None,
) -> tuple[GraspStance, tuple[Pose2D, ...]]:
    """The stance (with the sides where the object's width is at least ``min_length`` [m],
    the extent the crossing needs) and the path to its approach pose."""
    box = box_estimate(candidate)
    kinematics, current, torso = arms
    side = None
    if min_length is not None and box.width >= min_length:  # its width spans the crossing too
        side = choose_standoff(kinematics, turned(box), current, torso, config)
    config = choose_standoff(kinematics, box, current, torso, config)  # as far back as the arms need
    leads_on = None if crossing is None else carry_leads_on(costmap, box, crossing)  # rank by the carry
    try:
        stance = choose_stance(costmap, box, None if crossing is None else crossing.yaw, config, leads_on, side)
    except InvalidCandidate as exc:
        raise InvalidCandidate(f"candidate {candidate.candidate_id}: {exc}", **exc.details) from exc
    a = stance.approach_pose
    try:
        plan, _ = plan_path(costmap, pose, (a.x, a.y), planner, PR2_BASE.body_radius, goal_yaw=a.yaw)
    except (GoalOccupied, NoPathFound) as exc:
        raise InvalidCandidate(
            f"candidate {candidate.candidate_id}: the approach pose cannot be reached: {exc}", verdict="unreachable"
        ) from exc
    if not plan.is_sound:
        raise InvalidCandidate(
            f"candidate {candidate.candidate_id}: the way to it crosses obstruction(s) {list(plan.obstruction_ids)}",
            verdict="unreachable",
        )
    return stance, plan.poses


class PlanGraspApproach(RobotBehaviour):
    """Choose where to stand to pinch the target (the end of its length axis facing the
    crossing, unless only the other end leads to a carry route; as far behind it as the
    arms need to pinch, lift and lower it:
    :func:`~bt_envtool.skills.manipulation.grasp_reach.choose_standoff`) and plan the base
    path to the approach pose behind it.

    Inputs: /manipulation/target_candidate_id (int), /perception/candidates, /map/costmap,
        /perception/base_pose, /manipulation/crossing_pose (Pose2D).
    Outputs: /manipulation/stance (GraspStance), /manipulation/approach_path
        (tuple[Pose2D, ...], the last pose carries the approach heading),
        /manipulation/approach_path_version (int, +1).
    Failure codes: ``invalid_candidate`` (cannot be pinched, or no clear dock),
        ``no_target``, the planner's codes.
    """

    def __init__(
        self,
        name: str = "PlanGraspApproach",
        grasp: GraspConfig | None = None,
        planner: PlannerConfig = DEFAULT_PLANNER,
    ) -> None:
        super().__init__(name)
        self.grasp, self.planner = grasp or GraspConfig(), planner
        self.reads(keys.TARGET_CANDIDATE_ID, keys.TARGET, keys.CANDIDATES, keys.COSTMAP, keys.BASE_POSE)
        self.reads(keys.CROSSING_POSE, keys.QUERY)
        self.writes(keys.STANCE, keys.APPROACH_PATH, keys.APPROACH_PATH_VERSION, keys.GRASP_ATTEMPT_TICK)
        self._job: Job[tuple[GraspStance, tuple[Pose2D, ...]]] = Job()

    def initialise(self) -> None:
        self.write(keys.GRASP_ATTEMPT_TICK, int(self.read(keys.TICK, 0)))  # CountGraspFailure books what fails after
        target = current_target(self)
        if target is None:
            return
        crossing: Pose2D | None = self.read(keys.CROSSING_POSE)
        query: AffordanceQuery | None = self.read(keys.QUERY)
        current = {a: self.robot.joint_positions(a) for a in ARMS}
        arms = (self.robot.kinematics, current, float(self.robot.joint_positions(JointGroup.TORSO)[0]))
        self._job.start(
            self.services,
            _stance_and_path,
            self.read(keys.COSTMAP).copy(),
            self.read(keys.BASE_POSE),
            target,
            crossing,
            self.grasp,
            self.planner,
            arms,
            None if query is None else query.min_length,
        )

    def update(self) -> Status:
        if not self._job.running and current_target(self) is None:
            return self.fail(ErrorCode.NO_TARGET, "no target candidate to grasp")
        done = self._job.poll()
        if done is None:
            self.feedback_message = "choosing a stance and planning the approach"
            return Status.RUNNING
        result, error = result_or_error(done)
        if error is not None:
            return self.fail_from(error)
        assert result is not None
        stance, path = result
        self.write(keys.STANCE, stance)
        self.write(keys.APPROACH_PATH, path)
        self.increment(keys.APPROACH_PATH_VERSION)
        b = stance.base_pose
        self.feedback_message = f"grasp stance ({b.x:.2f}, {b.y:.2f}, {math.degrees(b.yaw):.0f} deg)"
        return Status.SUCCESS

    def terminate(self, new_status: Status) -> None:
        if new_status == Status.INVALID:
            self._job.cancel()


class Dock(RobotBehaviour):
    """Drive straight and slowly from the approach pose to the grasp stance, looking at the
    object (the last metre, where the object's own cells forbid ordinary planning).

    Inputs: /manipulation/stance (GraspStance), /perception/base_pose, /perception/base_velocity,
        /manipulation/target_candidate_id, /perception/candidates.
    Before driving in it checks the dock again with the costmap as the approach left it
    (a stance may have been chosen over floor not seen yet:
    :func:`~bt_envtool.skills.manipulation.grasp_stance.choose_stance`).

    Failure codes: ``manipulation_timeout`` (not docked within ``budget_s`` of simulated
        time); ``invalid_candidate`` (verdict ``no_stance``: something stands where the base
        would go); ``path_blocked`` when only floor not seen yet does (a failed grasp, not a
        verdict on the object: the retry plans the stance again with what was seen since;
        generated gen_s1_0017 excluded its only board for floor 0.12 m beyond its end).
    """

    def __init__(self, name: str = "Dock", speed: float = 0.15, budget_s: float = 30.0) -> None:
        super().__init__(name)
        self.budget_s = budget_s
        self._started = 0.0
        self.follower = PathFollower(FollowerConfig(max_speed=speed, face_travel=False))
        self.reads(
            keys.STANCE,
            keys.BASE_POSE,
            keys.BASE_VELOCITY,
            keys.TARGET_CANDIDATE_ID,
            keys.TARGET,
            keys.CANDIDATES,
            keys.COSTMAP,
        )
        self._blocked: str | None = None
        self._unseen_only = False

    def initialise(self) -> None:
        stance: GraspStance = self.read(keys.STANCE)
        pose: Pose2D = self.read(keys.BASE_POSE)
        self._blocked, self._unseen_only = None, False
        target = current_target(self)
        if target is not None:
            costmap: LayeredCostmap = self.read(keys.COSTMAP)
            box = box_estimate(target)
            exempt = object_cells(costmap.grid, box, 0.075)
            if not straight_move_clear(costmap, pose, stance.base_pose, exempt):
                self._blocked = dock_blocker(
                    costmap, box, GraspStance(stance.base_pose, pose, stance.object_ahead), exempt
                )
                self._unseen_only = straight_move_clear(costmap, pose, stance.base_pose, exempt, unscanned_blocks=False)
        self.follower.start([pose, stance.base_pose], final_yaw=stance.base_pose.yaw)
        self._started = self.robot.time

    def update(self) -> Status:
        if self._blocked is not None and self._unseen_only:  # not the object's fault: plan again
            return self.fail(ErrorCode.PATH_BLOCKED, f"the dock crosses floor not seen yet ({self._blocked})")
        if self._blocked is not None:
            return self.fail_from(InvalidCandidate(f"the dock is blocked ({self._blocked})", verdict="no_stance"))
        if self.robot.time - self._started > self.budget_s:
            stop_base(self.robot)
            return self.fail_from(ManipulationTimeout(f"not docked within {self.budget_s:.0f} s"))
        pose: Pose2D = self.read(keys.BASE_POSE)
        target = current_target(self)
        if target is not None:
            look_at(self, pose, (target.center_xy[0], target.center_xy[1], target.top_height))
        cmd = self.follower.command(pose, self.read(keys.BASE_VELOCITY, np.zeros(3)), self.services.control_dt)
        self.robot.set_base_velocity(cmd.vx, cmd.vy, cmd.wz)
        if cmd.done:
            stop_base(self.robot)
            self.feedback_message = "docked"
            return Status.SUCCESS
        self.feedback_message = f"docking: {cmd.distance_remaining:.2f} m"
        return Status.RUNNING

    def terminate(self, new_status: Status) -> None:
        if self.status == Status.RUNNING and self._robot is not None:
            stop_base(self.robot)


# --- grasp -------------------------------------------------------------------------------------
class GraspObject(ScriptBehaviour):
    """Plan (IK within limits, RRT-Connect per arm, straight lines) and execute the dual-arm
    edge pinch of the target as perceived now, for the base where it really stands: reach,
    move in until the fingers touch, close, check the hold, lift (paper IV-D). The arms
    keep clear of the object, the column under it and the static map's walls and furniture
    within 1.5 m (services: map_walls, map_boxes). The arms lift in the posture they carry
    in; where the first IK branches' arms leave the loaded robot no carry route to the
    crossing, the narrowest branches are taken if theirs does
    (:func:`~bt_envtool.behaviours.carry.carry_check`).

    The hands pinch the ends of the axis across the one nearest the base heading: from a
    side stance (or where a nearly square board's axes swapped between views), across the
    object's length, if its width still spans the crossing (/manipulation/query).

    Inputs: /manipulation/target_candidate_id, /perception/candidates, /perception/base_pose;
        for the carry check /manipulation/crossing_pose, /map/costmap,
        /manipulation/violation, /perception/obstructions.
    Outputs: /manipulation/held (GraspedObject), /manipulation/held_object_box (OrientedBox,
        world), /task/grasp_attempts (+1), /task/slips (+1 when it slipped). Records
        ``grasp_planning`` timings. A failure once the hands moved has the target measured
        again from the next view (it may have been pushed).
    Failure codes: ``invalid_candidate``, ``ik_failed``, ``arm_planning_failed``,
        ``grasp_failed``, ``object_slipped``, ``manipulation_timeout``, ``no_target``."""

    def __init__(
        self, name: str = "GraspObject", grasp: GraspConfig | None = None, execution: ExecutionConfig | None = None
    ) -> None:
        super().__init__(name, execution)
        self.grasp = grasp or GraspConfig()
        self.reads(keys.TARGET_CANDIDATE_ID, keys.TARGET, keys.CANDIDATES, keys.QUERY)
        self.reads(keys.CROSSING_POSE, keys.COSTMAP, keys.VIOLATION, keys.OBSTRUCTIONS)  # the carry check
        self.writes(keys.HELD, keys.HELD_OBJECT_BOX, keys.GRASP_ATTEMPTS, keys.SLIPS)
        self._hands: HandPoses | None = None
        self._target: Candidate | None = None
        self._started = 0.0  # [s] simulated time the grasp script started

    def plan(self) -> tuple[Callable[..., object], tuple[object, ...]] | None:
        self._target = current_target(self)
        if self._target is None:
            return None
        base: Pose2D = self.read(keys.BASE_POSE)
        box = box_estimate(self._target)
        query: AffordanceQuery | None = self.read(keys.QUERY)
        pinched = nearest_axis(box, base.yaw)  # from a side, only if its width spans the crossing
        if pinched is not box and (query is None or box.width >= query.min_length) and can_pinch(pinched, self.grasp):
            box = pinched
        self._hands = hand_poses(box, base, self.grasp)
        t = self._target
        centre = base.to_local(t.center_xy)
        held = self._hands.held_box  # its size along and across the base heading
        object_box = OrientedBox(
            (float(centre[0]), float(centre[1]), t.top_height - t.thickness / 2),
            (held.size[0], held.size[1], t.thickness),
            held.yaw,
        )
        current = {a: self.robot.joint_positions(a) for a in ARMS}
        torso = float(self.robot.joint_positions(JointGroup.TORSO)[0])
        self.increment(keys.GRASP_ATTEMPTS)
        sv = self.services
        walls = map_obstacles_near(base, sv.map_walls, sv.map_boxes, sv.wall_height)
        lifted = GraspedObject(t, self._hands.held_box, {}, float(self._hands.held_box.center[0]))
        carries = carry_check(self, lifted)
        return plan_grasp, (self.robot.kinematics, self._hands, current, torso, object_box, None, walls, carries)

    def initialise(self) -> None:
        self._failure: ManipulationError | None = None
        try:
            super().initialise()
        except ManipulationError as exc:  # cannot be pinched; or the base is not at its end
            self._failure = exc

    def update(self) -> Status:
        if self._failure is not None:
            return self.fail_from(self._failure)
        if self._target is None:
            return self.fail(ErrorCode.NO_TARGET, "no target candidate to grasp")
        return super().update()

    def failed(self, error: SkillError) -> Status:
        if isinstance(error, ObjectSlipped):
            self.increment(keys.SLIPS)
        if isinstance(error, GraspFailed | ObjectSlipped | ManipulationTimeout) and self._target is not None:
            self.services.candidate_tracker.measure_again(self._target.candidate_id)
        return self.fail_from(error)

    def script(self, planned: object) -> Script:
        assert isinstance(planned, PlannedGrasp)
        self.services.timings.record("grasp_planning", planned.planning_s)
        self._started = self.robot.time
        return grasp_script(planned.motion, self.execution)

    def finished(self, outcome: object) -> None:
        assert self._hands is not None and self._target is not None
        angles = dict(getattr(outcome, "finger_angles", {}))
        base: Pose2D = self.robot.base_pose()
        held = GraspedObject(self._target, self._hands.held_box, angles, float(self._hands.held_box.center[0]))
        self.write(keys.HELD, held)
        self.write(keys.HELD_OBJECT_BOX, to_world_box(base, held.box_base))
        # It is no longer where it was seen (perception will find it again if it falls), and
        # what the camera saw of it rising in the hands is not another object.
        self.services.candidate_tracker.mark_missing(self._target.candidate_id)
        self.services.candidate_tracker.mark_missing_over(self._target.top_hull, self._started)


class VerifyGrasp(RobotBehaviour):
    """Check with the head camera that the object rose with the hands (paper IV-D): its top
    face's far end, seen where the held object should be, stands above where the object lay
    by the lift less what a pitch of ``max_pitch_deg`` in the grip takes off
    (:func:`~bt_envtool.skills.perception.slip_monitor.min_far_end_rise`; at least
    ``min_rise`` [m]). Waits for fresh frames with the head on it.

    Inputs: /manipulation/held (GraspedObject), /perception/frame, /perception/frame_seq,
        /perception/base_pose.
    Outputs: /task/slips (+1 when it slid or pitched).
    Failure codes: ``grasp_failed`` (not seen in the hands), ``object_slipped`` (seen, but it
        did not come up with them), ``no_held_object``.
    """

    def __init__(
        self,
        name: str = "VerifyGrasp",
        frames: int = 2,
        min_rise: float = 0.03,
        max_pitch_deg: float = 5.0,
        grasp: GraspConfig | None = None,
    ) -> None:
        super().__init__(name)
        self.frames, self.min_rise, self.max_pitch_deg = frames, min_rise, max_pitch_deg
        self.grasp = grasp or GraspConfig()  # where the hands hold it (GraspObject's config)
        self.reads(keys.HELD, keys.FRAME, keys.FRAME_SEQ, keys.BASE_POSE)
        self.writes(keys.SLIPS)
        self._start_seq = 0

    def initialise(self) -> None:
        self._start_seq = int(self.read(keys.FRAME_SEQ, 0))

    def update(self) -> Status:
        held: GraspedObject | None = self.read(keys.HELD)
        if held is None:
            return self.fail(ErrorCode.NO_HELD_OBJECT, "nothing was grasped")
        pose: Pose2D = self.read(keys.BASE_POSE)
        far = pose.to_world((held.box_base.center[0] + held.box_base.size[0] / 2 - 0.2, 0.0))
        look_at(self, pose, (float(far[0]), float(far[1]), held.box_base.center[2]))
        if int(self.read(keys.FRAME_SEQ, 0)) < self._start_seq + self.frames:
            self.feedback_message = "looking at the held object"
            return Status.RUNNING
        view = measure_held(self.read(keys.FRAME), held.box_base)
        if view is None:
            return self.fail_from(GraspFailed("the camera does not see the object in the hands"))
        rise, box = view.far_top_z - held.candidate.top_height, held.box_base
        lift = box.center[2] + box.size[2] / 2 - held.candidate.top_height
        need = min_far_end_rise(box.size[0], lift, self.grasp.grip_along, self.max_pitch_deg, self.min_rise)
        if rise < need:  # the fingers hold it, but it slid or pitched in them
            self.increment(keys.SLIPS)
            why = f"the object's far end rose {rise:.2f} m, less than {need:.2f} m: it slid or pitched in the grip"
            return self.fail_from(ObjectSlipped(why))
        self.feedback_message = f"holding it ({view.n_points} points where it should be)"
        return Status.SUCCESS


class ReleaseObject(ScriptBehaviour):
    """Let go: open the grippers, pull the hands back and up, and forget the held object
    (after a failed grasp or a slip). Always succeeds once the hands are clear.

    Outputs: /manipulation/held (None), /manipulation/held_object_box (None).
    """

    def __init__(self, name: str = "ReleaseObject", execution: ExecutionConfig | None = None) -> None:
        super().__init__(name, execution)
        self.writes(keys.HELD, keys.HELD_OBJECT_BOX)

    def plan(self) -> tuple[Callable[..., object], tuple[object, ...]]:
        current = {a: self.robot.joint_positions(a) for a in ARMS}
        torso = float(self.robot.joint_positions(JointGroup.TORSO)[0])
        return plan_release, (self.robot.kinematics, current, torso)

    def script(self, planned: object) -> Script:
        self.write(keys.HELD, None)
        self.write(keys.HELD_OBJECT_BOX, None)
        return release_script(planned, self.execution)  # type: ignore[arg-type]

    def failed(self, error: SkillError) -> Status:
        _log.info("%s: %s; the hands stay where they are", self.name, error)
        self.write(keys.HELD, None)
        self.write(keys.HELD_OBJECT_BOX, None)
        return Status.SUCCESS
