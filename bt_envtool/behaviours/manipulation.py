"""Using the object (paper IV-D): approach it, grasp it with both arms, carry it to the
obstruction, drop it across, and check from the camera that it bridges.

Each behaviour reads its inputs, starts or polls ONE skill, writes its result or an error
code, and returns a status. Planning (IK, RRT-Connect, carry routes) runs as a background
job; execution streams a pure script (:mod:`bt_envtool.skills.manipulation`) one control
tick at a time. The object is only ever known as perception saw it: the target
:class:`~bt_envtool.skills.perception_types.Candidate`, the fingers, and the camera.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable, Generator
from dataclasses import dataclass

import numpy as np
from py_trees.common import Status

from bt_envtool.behaviours import keys
from bt_envtool.behaviours.base import Job, RobotBehaviour, result_or_error, stop_base
from bt_envtool.behaviours.navigation import DEFAULT_PLANNER
from bt_envtool.behaviours.path_checks import plan_path
from bt_envtool.errors import DropMisplaced, GraspFailed, InvalidCandidate, ObjectSlipped, SkillError
from bt_envtool.geometry import Pose2D, wrap_angle
from bt_envtool.robot import JointGroup
from bt_envtool.robot_model import ARM_TUCKED_LEFT, ARM_TUCKED_RIGHT, PR2_BASE
from bt_envtool.skills.affordance import AffordanceQuery
from bt_envtool.skills.base_moves import choose_stance, free_backing_distance, object_cells
from bt_envtool.skills.carry_planning import CarryFootprint, CarryRoute, load_polygon, plan_carry_route
from bt_envtool.skills.costmap import LayeredCostmap
from bt_envtool.skills.grasp_planning import (
    PlannedGrasp,
    plan_drop,
    plan_grasp,
    plan_posture,
    plan_posture_motion,
    plan_release,
)
from bt_envtool.skills.grasping import (
    BoxEstimate,
    GraspConfig,
    GraspStance,
    HandPoses,
    base_footprint_world,
    hand_poses,
    ready_poses,
)
from bt_envtool.skills.head_scan import PR2_HEAD, head_angles_to_look_at
from bt_envtool.skills.held_object import HeldObjectMonitor, measure_held
from bt_envtool.skills.manipulation import (
    ARMS,
    GRIPPERS,
    ArmState,
    ExecutionConfig,
    MotionCommand,
    drop_script,
    follow_trajectories,
    grasp_script,
    release_script,
)
from bt_envtool.skills.path_following import FollowerConfig, PathFollower, free_distance_ahead
from bt_envtool.skills.perception_types import Candidate, OrientedBox
from bt_envtool.skills.placement import PlacementConfig, check_placement, observe_placed_object, traversable_polygon
from bt_envtool.skills.relaxed_planner import PlannerConfig

_log = logging.getLogger(__name__)

Script = Generator[MotionCommand, ArmState, object]


@dataclass(frozen=True)
class HeldObject:
    """What the robot holds: the candidate, its expected box in the base frame, and the
    finger angles it settled at (the slip monitor's reference)."""

    candidate: Candidate
    box_base: OrientedBox
    hold_angles: dict[JointGroup, float]
    object_ahead: float


def box_estimate(candidate: Candidate) -> BoxEstimate:
    return BoxEstimate(
        candidate.center_xy, candidate.yaw, candidate.length, candidate.width, candidate.thickness, candidate.top_height
    )


def to_world_box(base: Pose2D, box: OrientedBox) -> OrientedBox:
    x, y = base.to_world(box.center[:2])
    return OrientedBox((float(x), float(y), box.center[2]), box.size, wrap_angle(base.yaw + box.yaw))


def to_base_box(base: Pose2D, box: OrientedBox) -> OrientedBox:
    x, y = base.to_local(box.center[:2])
    return OrientedBox((float(x), float(y), box.center[2]), box.size, wrap_angle(box.yaw - base.yaw))


def current_target(behaviour: RobotBehaviour) -> Candidate | None:
    """The target candidate as perception knows it now (the fused, latest estimate)."""
    wanted = behaviour.read(keys.TARGET_CANDIDATE_ID)
    for c in behaviour.read(keys.CANDIDATES, []):
        if c.candidate_id == wanted:
            return c
    target: Candidate | None = behaviour.read(keys.TARGET)
    return target if target is not None and target.candidate_id == wanted else None


def look_at(behaviour: RobotBehaviour, pose: Pose2D, xyz: tuple[float, float, float]) -> None:
    torso = float(behaviour.robot.joint_positions(JointGroup.TORSO)[0])
    pan, tilt = head_angles_to_look_at(pose, xyz, PR2_HEAD.tilt_axis_height(torso))
    behaviour.robot.set_joint_targets(JointGroup.HEAD, np.array([pan, tilt]))


# --- stance and approach ---------------------------------------------------------------
def _stance_and_path(
    costmap: LayeredCostmap,
    pose: Pose2D,
    candidate: Candidate,
    crossing_yaw: float | None,
    config: GraspConfig,
    planner: PlannerConfig,
) -> tuple[GraspStance, tuple[Pose2D, ...]]:
    try:
        stance = choose_stance(costmap, box_estimate(candidate), crossing_yaw, config)
    except InvalidCandidate as exc:
        raise InvalidCandidate(f"candidate {candidate.candidate_id}: {exc}") from exc
    a = stance.approach_pose
    plan, _ = plan_path(costmap, pose, (a.x, a.y), planner, PR2_BASE.body_radius)
    if not plan.is_sound:
        raise InvalidCandidate(f"candidate {candidate.candidate_id}: the way to it crosses an obstruction")
    path = (*plan.poses[:-1], Pose2D(plan.poses[-1].x, plan.poses[-1].y, a.yaw))
    return stance, path


class PlanGraspApproach(RobotBehaviour):
    """Choose where to stand to pinch the target (the end of its length axis facing the
    crossing) and plan the base path to the approach pose behind it.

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
        self.reads(
            keys.TARGET_CANDIDATE_ID, keys.TARGET, keys.CANDIDATES, keys.COSTMAP, keys.BASE_POSE, keys.CROSSING_POSE
        )
        self.writes(keys.STANCE, keys.APPROACH_PATH, keys.APPROACH_PATH_VERSION)
        self._job: Job[tuple[GraspStance, tuple[Pose2D, ...]]] = Job()

    def initialise(self) -> None:
        target = current_target(self)
        if target is None:
            return
        crossing: Pose2D | None = self.read(keys.CROSSING_POSE)
        self._job.start(
            self.services,
            _stance_and_path,
            self.read(keys.COSTMAP).copy(),
            self.read(keys.BASE_POSE),
            target,
            None if crossing is None else crossing.yaw,
            self.grasp,
            self.planner,
        )

    def update(self) -> Status:
        if not self._job.running and current_target(self) is None:
            return self.fail("no_target", "no target candidate to grasp")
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
    """

    def __init__(self, name: str = "Dock", speed: float = 0.15) -> None:
        super().__init__(name)
        self.follower = PathFollower(FollowerConfig(max_speed=speed, face_travel=False))
        self.reads(
            keys.STANCE, keys.BASE_POSE, keys.BASE_VELOCITY, keys.TARGET_CANDIDATE_ID, keys.TARGET, keys.CANDIDATES
        )

    def initialise(self) -> None:
        stance: GraspStance = self.read(keys.STANCE)
        self.follower.start([self.read(keys.BASE_POSE), stance.base_pose], final_yaw=stance.base_pose.yaw)

    def update(self) -> Status:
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


# --- running a script ------------------------------------------------------------------------
class ScriptBehaviour(RobotBehaviour):
    """Plans a motion in the background (:meth:`plan`), then streams its script, one
    command per tick (:meth:`script`). Subclasses write results in :meth:`finished`."""

    def __init__(self, name: str, execution: ExecutionConfig | None = None) -> None:
        super().__init__(name)
        self.execution = execution or ExecutionConfig()
        self._job: Job[object] = Job()
        self._script: Script | None = None
        self._command: MotionCommand | None = None
        self.reads(keys.BASE_POSE)

    # hooks ----------------------------------------------------------------------------
    def plan(self) -> tuple[Callable[..., object], tuple[object, ...]] | None:
        """The planning job (function and arguments), or None to start the script at once."""
        return None

    def script(self, planned: object) -> Script:
        raise NotImplementedError

    def finished(self, outcome: object) -> None:
        """The script returned ``outcome``."""

    def failed(self, error: SkillError) -> Status:
        return self.fail_from(error)

    # lifecycle ------------------------------------------------------------------------
    def arm_state(self) -> ArmState:
        r = self.robot
        return ArmState(
            r.time,
            {a: r.joint_positions(a) for a in ARMS},
            {g: float(r.joint_positions(g)[0]) for g in GRIPPERS},
            {g: r.gripper_in_contact(g) for g in GRIPPERS},
        )

    def apply(self, cmd: MotionCommand) -> None:
        for g, q in cmd.arms.items():
            self.robot.set_joint_targets(g, q)
        for g, effort in cmd.gripper_effort.items():
            self.robot.set_gripper_effort_limit(g, effort)
        for g, angle in cmd.grippers.items():
            self.robot.set_joint_targets(g, np.array([angle]))
        if cmd.base_twist is not None:
            self.robot.set_base_velocity(*cmd.base_twist)

    def initialise(self) -> None:
        self._script, self._command = None, None
        job = self.plan()
        if job is None:
            self._begin(None)
        else:
            fn, args = job
            self._job.start(self.services, fn, *args)

    def _begin(self, planned: object) -> None:
        self._script = self.script(planned)
        self._command = next(self._script)

    def update(self) -> Status:
        if self._script is None:
            done = self._job.poll()
            if done is None:
                self.feedback_message = "planning"
                return Status.RUNNING
            planned, error = result_or_error(done)
            if error is not None:
                return self.failed(error)
            try:
                self._begin(planned)
            except SkillError as exc:
                return self.failed(exc)
        assert self._script is not None and self._command is not None
        self.apply(self._command)
        self.feedback_message = self._command.phase
        try:
            self._command = self._script.send(self.arm_state())
        except StopIteration as stop:
            self._script = None
            self.finished(stop.value)
            return Status.SUCCESS
        except SkillError as exc:
            self._script = None
            return self.failed(exc)
        return Status.RUNNING

    def terminate(self, new_status: Status) -> None:
        if new_status == Status.INVALID:
            self._job.cancel()
            if self._script is not None and self._robot is not None:
                stop_base(self.robot)
                for a in ARMS:  # hold the arms where they are
                    self.robot.set_joint_targets(a, self.robot.joint_positions(a))
            self._script = None


def _posture_goals(
    kinematics: object, posture: str, current: dict[JointGroup, np.ndarray], torso: float
) -> dict[JointGroup, np.ndarray]:
    if posture == "tucked":
        return {
            JointGroup.LEFT_ARM: np.asarray(ARM_TUCKED_LEFT, dtype=float),
            JointGroup.RIGHT_ARM: np.asarray(ARM_TUCKED_RIGHT, dtype=float),
        }
    return plan_posture(kinematics, ready_poses(), current, torso)  # type: ignore[arg-type]


def _plan_posture(
    kinematics: object,
    posture: str,
    current: dict[JointGroup, np.ndarray],
    torso: float,
    obstacles: tuple[OrientedBox, ...],
) -> object:
    goals = _posture_goals(kinematics, posture, current, torso)
    return plan_posture_motion(kinematics, goals, current, torso, obstacles)  # type: ignore[arg-type]


class MoveArmsTo(ScriptBehaviour):
    """Move both arms, collision-free (RRT-Connect), to a posture: ``ready`` (hands high and
    out, pads forward: docking can bring an object between them) or ``tucked`` (inside the
    base footprint, out of the camera's view: for driving).

    Inputs: /manipulation/held_object_box (held objects make a posture change refuse).
    Failure codes: ``ik_failed``, ``arm_planning_failed``.
    """

    def __init__(self, posture: str, name: str | None = None, execution: ExecutionConfig | None = None) -> None:
        if posture not in ("ready", "tucked"):
            raise ValueError(f"unknown arm posture {posture!r} (ready, tucked)")
        super().__init__(name or f"Arms{posture.capitalize()}", execution)
        self.posture = posture

    def plan(self) -> tuple[Callable[..., object], tuple[object, ...]]:
        current = {a: self.robot.joint_positions(a) for a in ARMS}
        torso = float(self.robot.joint_positions(JointGroup.TORSO)[0])
        return _plan_posture, (self.robot.kinematics, self.posture, current, torso, ())

    def script(self, planned: object) -> Script:
        trajectories = planned  # dict[JointGroup, Trajectory]
        return self._sequential(trajectories)  # type: ignore[arg-type]

    def _sequential(self, trajectories: dict) -> Script:  # type: ignore[type-arg]
        yield MotionCommand(phase=f"arms to {self.posture}")
        for arm in ARMS:
            yield from follow_trajectories({arm: trajectories[arm]}, self.execution, f"{arm.value} to {self.posture}")
        return None


# --- grasp -------------------------------------------------------------------------------------
def _plan_grasp_job(
    kinematics: object, hands: HandPoses, current: dict[JointGroup, np.ndarray], torso: float, object_box: OrientedBox
) -> PlannedGrasp:
    return plan_grasp(kinematics, hands, current, torso, object_box)  # type: ignore[arg-type]


class GraspObject(ScriptBehaviour):
    """Plan (IK within limits, RRT-Connect per arm, straight lines) and execute the dual-arm
    edge pinch of the target as perceived now, for the base where it really stands: reach,
    move in until the fingers touch, close, check the hold, lift (paper IV-D).

    Inputs: /manipulation/target_candidate_id, /perception/candidates, /perception/base_pose.
    Outputs: /manipulation/held (HeldObject), /manipulation/held_object_box (OrientedBox,
        world), /task/grasp_attempts (+1), /task/slips (+1 when it slipped). Records
        ``grasp_planning`` timings.
    Failure codes: ``invalid_candidate``, ``ik_failed``, ``arm_planning_failed``,
        ``grasp_failed``, ``object_slipped``, ``manipulation_timeout``, ``no_target``.
    """

    def __init__(
        self, name: str = "GraspObject", grasp: GraspConfig | None = None, execution: ExecutionConfig | None = None
    ) -> None:
        super().__init__(name, execution)
        self.grasp = grasp or GraspConfig()
        self.reads(keys.TARGET_CANDIDATE_ID, keys.TARGET, keys.CANDIDATES)
        self.writes(keys.HELD, keys.HELD_OBJECT_BOX, keys.GRASP_ATTEMPTS, keys.SLIPS)
        self._hands: HandPoses | None = None
        self._target: Candidate | None = None
        self._planned_at = 0.0

    def plan(self) -> tuple[Callable[..., object], tuple[object, ...]] | None:
        self._target = current_target(self)
        if self._target is None:
            return None
        base: Pose2D = self.read(keys.BASE_POSE)
        self._hands = hand_poses(box_estimate(self._target), base, self.grasp)
        t = self._target
        centre = base.to_local(t.center_xy)
        object_box = OrientedBox(
            (float(centre[0]), float(centre[1]), t.top_height - t.thickness / 2),
            (t.length, t.width, t.thickness),
            self._hands.held_box.yaw,
        )
        current = {a: self.robot.joint_positions(a) for a in ARMS}
        torso = float(self.robot.joint_positions(JointGroup.TORSO)[0])
        self.increment(keys.GRASP_ATTEMPTS)
        self._planned_at = time.perf_counter()
        return _plan_grasp_job, (self.robot.kinematics, self._hands, current, torso, object_box)

    def initialise(self) -> None:
        self._failure: InvalidCandidate | None = None
        try:
            super().initialise()
        except InvalidCandidate as exc:
            self._failure = exc

    def update(self) -> Status:
        if self._failure is not None:
            return self.fail_from(self._failure)
        if self._target is None:
            return self.fail("no_target", "no target candidate to grasp")
        return super().update()

    def failed(self, error: SkillError) -> Status:
        if isinstance(error, ObjectSlipped):
            self.increment(keys.SLIPS)
        return self.fail_from(error)

    def script(self, planned: object) -> Script:
        assert isinstance(planned, PlannedGrasp)
        self.services.timings.record("grasp_planning", planned.planning_s)
        return grasp_script(planned.motion, self.execution)

    def finished(self, outcome: object) -> None:
        assert self._hands is not None and self._target is not None
        angles = dict(getattr(outcome, "finger_angles", {}))
        base: Pose2D = self.robot.base_pose()
        held = HeldObject(self._target, self._hands.held_box, angles, float(self._hands.held_box.center[0]))
        self.write(keys.HELD, held)
        self.write(keys.HELD_OBJECT_BOX, to_world_box(base, held.box_base))
        # It is no longer where it was seen: perception will find it again if it falls.
        self.services.candidate_tracker.mark_missing(self._target.candidate_id)


class VerifyGrasp(RobotBehaviour):
    """Check with the head camera that the object rose with the hands (paper IV-D): its top
    face's far end, seen where the held object should be, stands at least ``min_rise`` [m]
    above where the object lay (half the lift: the board pitches a few degrees in the grip).
    Waits for fresh frames with the head on it.

    Inputs: /manipulation/held (HeldObject), /perception/frame, /perception/frame_seq.
    Failure codes: ``grasp_failed`` (not seen in the hands), ``object_slipped`` (seen, but it
        did not come up with them), ``no_held_object``.
    """

    def __init__(self, name: str = "VerifyGrasp", frames: int = 2, min_rise: float = 0.07) -> None:
        super().__init__(name)
        self.frames, self.min_rise = frames, min_rise
        self.reads(keys.HELD, keys.FRAME, keys.FRAME_SEQ, keys.BASE_POSE)
        self.writes(keys.SLIPS)
        self._start_seq = 0

    def initialise(self) -> None:
        self._start_seq = int(self.read(keys.FRAME_SEQ, 0))

    def update(self) -> Status:
        held: HeldObject | None = self.read(keys.HELD)
        if held is None:
            return self.fail("no_held_object", "nothing was grasped")
        pose: Pose2D = self.read(keys.BASE_POSE)
        far = pose.to_world((held.box_base.center[0] + held.box_base.size[0] / 2 - 0.2, 0.0))
        look_at(self, pose, (float(far[0]), float(far[1]), held.box_base.center[2]))
        if int(self.read(keys.FRAME_SEQ, 0)) < self._start_seq + self.frames:
            self.feedback_message = "looking at the held object"
            return Status.RUNNING
        view = measure_held(self.read(keys.FRAME), held.box_base)
        if view is None:
            return self.fail_from(GraspFailed("the camera does not see the object in the hands"))
        rise = view.far_top_z - held.candidate.top_height
        if rise < self.min_rise:  # the fingers hold it, but it slid or pitched in them
            self.increment(keys.SLIPS)
            return self.fail_from(
                ObjectSlipped(
                    f"the object's far end rose {rise:.2f} m, less than {self.min_rise:.2f} m: "
                    "it slid or pitched in the grip"
                )
            )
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


class CountGraspFailure(RobotBehaviour):
    """Book a failed grasp attempt on the target; after ``max_per_candidate`` the target is
    excluded so the next suitable candidate is tried. Returns FAILURE (the attempt failed),
    keeping the grasp's error code.

    Inputs: /manipulation/target_candidate_id, /manipulation/grasp_failures (dict[int, int]).
    Outputs: /manipulation/grasp_failures, /manipulation/excluded_candidates.
    """

    def __init__(self, name: str = "CountGraspFailure", max_per_candidate: int = 2) -> None:
        super().__init__(name)
        self.max_per_candidate = max_per_candidate
        self.reads(keys.TARGET_CANDIDATE_ID, keys.ERROR)
        self.writes(keys.GRASP_FAILURES, keys.EXCLUDED_CANDIDATES)

    def update(self) -> Status:
        target = self.read(keys.TARGET_CANDIDATE_ID)
        failures = dict(self.read(keys.GRASP_FAILURES, {}))
        failures[target] = failures.get(target, 0) + 1
        self.write(keys.GRASP_FAILURES, failures)
        error: keys.TaskError | None = self.read(keys.ERROR)
        code = error.code if error is not None else "grasp_failed"
        unusable = code in ("invalid_candidate",)
        if failures[target] >= self.max_per_candidate or unusable:
            excluded = frozenset(self.read(keys.EXCLUDED_CANDIDATES, frozenset())) | {target}
            self.write(keys.EXCLUDED_CANDIDATES, excluded)
            self.feedback_message = f"candidate {target} excluded after {failures[target]} failed grasp(s)"
        else:
            self.feedback_message = f"grasp of candidate {target} failed ({failures[target]}x): retrying"
        return Status.FAILURE


# --- carry ---------------------------------------------------------------------------------------
def drop_pose_for(crossing: Pose2D, object_ahead: float) -> Pose2D:
    """The base pose that holds the object's centre over the crossing centre, heading along it."""
    return Pose2D(
        crossing.x - object_ahead * math.cos(crossing.yaw),
        crossing.y - object_ahead * math.sin(crossing.yaw),
        crossing.yaw,
    )


def _plan_carry_job(
    costmap: LayeredCostmap,
    start: Pose2D,
    goal: Pose2D,
    footprint: CarryFootprint,
    planner: PlannerConfig,
    exempt: np.ndarray,
) -> CarryRoute:
    return plan_carry_route(costmap, start, goal, footprint, planner, load_exempt=exempt)


class PlanCarry(RobotBehaviour):
    """Plan the carry to the drop pose (the object's centre over the crossing centre,
    heading along the crossing) with the footprint of the robot and its load: translations
    at a fixed heading, one turn in place where the swept disc is free, never across an
    obstruction.

    Inputs: /manipulation/held (HeldObject), /manipulation/crossing_pose (Pose2D),
        /map/costmap, /perception/base_pose.
    Outputs: /manipulation/carry_route (CarryRoute), /manipulation/drop_pose (Pose2D).
    Failure codes: ``no_path_found``, ``start_occupied``, ``no_held_object``.

    ``drop_offset`` [m] moves the drop pose along the crossing (an experiment's knob: a
    deliberately misplaced drop; 0 in normal runs).
    """

    def __init__(self, name: str = "PlanCarry", planner: PlannerConfig | None = None, drop_offset: float = 0.0) -> None:
        super().__init__(name)
        self.drop_offset = drop_offset
        # Unscanned floor is planned through optimistically, as for the global plan;
        # CarryToCrossing stops short of it and looks (over the board) until it is seen.
        self.planner = planner or PlannerConfig(unscanned_is_lethal=False)
        self.reads(keys.HELD, keys.CROSSING_POSE, keys.COSTMAP, keys.BASE_POSE)
        self.writes(keys.CARRY_ROUTE, keys.DROP_POSE)
        self._job: Job[CarryRoute] = Job()
        self._goal: Pose2D | None = None

    def initialise(self) -> None:
        held: HeldObject | None = self.read(keys.HELD)
        crossing: Pose2D | None = self.read(keys.CROSSING_POSE)
        if held is None or crossing is None:
            return
        b = held.box_base
        load = load_polygon(b.size[0], b.size[1], b.center[0])
        base = tuple(map(tuple, base_footprint_world(Pose2D(0.0, 0.0, 0.0), 0.0)))
        footprint = CarryFootprint(base=base, load=tuple(map(tuple, load)))  # type: ignore[arg-type]
        costmap: LayeredCostmap = self.read(keys.COSTMAP)
        exempt = object_cells(costmap.grid, box_estimate(held.candidate), 0.1)  # its old place and support
        self._goal = drop_pose_for(crossing, held.object_ahead - self.drop_offset)
        self._job.start(
            self.services,
            _plan_carry_job,
            costmap.copy(),
            self.read(keys.BASE_POSE),
            self._goal,
            footprint,
            self.planner,
            exempt,
        )

    def update(self) -> Status:
        if self._goal is None:
            return self.fail("no_held_object", "nothing held, or no crossing to carry it to")
        done = self._job.poll()
        if done is None:
            self.feedback_message = "planning the carry with the load's footprint"
            return Status.RUNNING
        route, error = result_or_error(done)
        if error is not None:
            return self.fail_from(error)
        assert route is not None
        self.write(keys.CARRY_ROUTE, route)
        self.write(keys.DROP_POSE, self._goal)
        self.feedback_message = f"carry route: {len(route.legs)} leg(s), {route.length_m:.1f} m"
        return Status.SUCCESS

    def terminate(self, new_status: Status) -> None:
        if new_status == Status.INVALID:
            self._job.cancel()


class CarryToCrossing(RobotBehaviour):
    """Drive the carry route (fixed-heading translations and turns in place) while watching
    the object: the fingers every tick, the camera every frame (paper V-B's slips).

    Inputs: /manipulation/carry_route, /manipulation/held, /perception/base_pose,
        /perception/base_velocity, /perception/frame, /perception/frame_seq.
    Outputs: /manipulation/held_object_box (OrientedBox, world, every tick), /task/slips.
    Failure codes: ``object_slipped`` (with the last seen pose).
    """

    def __init__(self, name: str = "CarryToCrossing", speed: float = 0.3, blocked_timeout_s: float = 20.0) -> None:
        super().__init__(name)
        self.config = FollowerConfig(max_speed=speed, face_travel=False)
        self.blocked_timeout_s = blocked_timeout_s
        self.reads(
            keys.CARRY_ROUTE, keys.HELD, keys.BASE_POSE, keys.BASE_VELOCITY, keys.FRAME, keys.FRAME_SEQ, keys.COSTMAP
        )
        self.writes(keys.HELD_OBJECT_BOX, keys.SLIPS)
        self._leg = 0
        self._follower = PathFollower(self.config)
        self._monitor: HeldObjectMonitor | None = None
        self._seq = 0

    def initialise(self) -> None:
        held: HeldObject = self.read(keys.HELD)
        self._monitor = HeldObjectMonitor(held.box_base, held.hold_angles)
        self._leg = -1
        self._index = 0
        self._blocked_since: float | None = None
        self._seq = int(self.read(keys.FRAME_SEQ, 0))

    def _start_leg(self, route: CarryRoute) -> None:
        self._leg += 1
        self._index = 0
        if self._leg < len(route.legs):
            leg = route.legs[self._leg]
            self._follower.start(list(leg.poses), final_yaw=leg.yaw)

    def update(self) -> Status:
        route: CarryRoute = self.read(keys.CARRY_ROUTE)
        held: HeldObject = self.read(keys.HELD)
        pose: Pose2D = self.read(keys.BASE_POSE)
        assert self._monitor is not None
        self.write(keys.HELD_OBJECT_BOX, to_world_box(pose, held.box_base))
        try:
            self._watch(held)
        except ObjectSlipped as exc:
            stop_base(self.robot)
            self.increment(keys.SLIPS)
            return self.fail_from(exc)
        if self._leg < 0:
            self._start_leg(route)
        leg = route.legs[min(self._leg, len(route.legs) - 1)]
        # The base enters only floor it has seen: stop short of unscanned floor and look
        # there (over the board: the floor ~2.5 m ahead shows above its far edge).
        free, first = free_distance_ahead(
            self.read(keys.COSTMAP),
            leg.poses,
            self._index,
            self._follower.check_distance + 0.3,
            PR2_BASE.body_radius,
            (pose.x, pose.y),
        )
        cmd = self._follower.command(
            pose,
            self.read(keys.BASE_VELOCITY, np.zeros(3)),
            self.services.control_dt,
            clear_ahead=first is None,
            clear_distance=None if first is None else free,
        )
        self._index = cmd.path_index
        self.robot.set_base_velocity(cmd.vx, cmd.vy, cmd.wz)
        if first is not None:
            look_at(self, pose, (first[0], first[1], 0.0))
            if self._blocked(math.hypot(cmd.vx, cmd.vy) < 1e-3):
                stop_base(self.robot)
                return self.fail(
                    "path_blocked",
                    f"unscanned floor at ({first[0]:.2f}, {first[1]:.2f}) stayed "
                    f"unseen for {self.blocked_timeout_s:.0f} s while carrying",
                )
        else:
            self._blocked_since = None
            far = pose.to_world((held.box_base.center[0] + held.box_base.size[0] / 2 + 1.0, 0.0))
            look_at(self, pose, (float(far[0]), float(far[1]), 0.0))
        if cmd.done:
            self._start_leg(route)
            if self._leg >= len(route.legs):
                stop_base(self.robot)
                self.feedback_message = "at the drop pose"
                return Status.SUCCESS
        self.feedback_message = f"carrying: leg {self._leg + 1}/{len(route.legs)} ({leg.kind})" + (
            "" if first is None else ", looking at unscanned floor ahead"
        )
        return Status.RUNNING

    def _blocked(self, stopped: bool) -> bool:
        now = self.robot.time
        if not stopped:
            self._blocked_since = None
        elif self._blocked_since is None:
            self._blocked_since = now
        return self._blocked_since is not None and now - self._blocked_since > self.blocked_timeout_s

    def _watch(self, held: HeldObject) -> None:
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


# --- drop and check ------------------------------------------------------------------------------
class DropObject(ScriptBehaviour):
    """The grasp reversed (paper IV-D): lower the object, open, pull the hands back off it
    while the base nudges toward the obstruction so it falls forward, raise the hands.

    Inputs: /manipulation/held. Outputs: /manipulation/held (None),
        /manipulation/held_object_box (None), /task/drops (+1).
    Failure codes: ``ik_failed``, ``manipulation_timeout``.
    """

    def __init__(self, name: str = "DropObject", execution: ExecutionConfig | None = None) -> None:
        super().__init__(name, execution)
        self.reads(keys.HELD)
        self.writes(keys.HELD, keys.HELD_OBJECT_BOX, keys.DROPS)

    def plan(self) -> tuple[Callable[..., object], tuple[object, ...]]:
        current = {a: self.robot.joint_positions(a) for a in ARMS}
        torso = float(self.robot.joint_positions(JointGroup.TORSO)[0])
        return plan_drop, (self.robot.kinematics, current, torso)

    def script(self, planned: object) -> Script:
        self.increment(keys.DROPS)
        return drop_script(planned, self.execution)  # type: ignore[arg-type]

    def finished(self, outcome: object) -> None:
        self.write(keys.HELD, None)
        self.write(keys.HELD_OBJECT_BOX, None)


class BackOff(RobotBehaviour):
    """Back the base straight off by up to ``distance`` [m], as far as its footprint stays
    off obstacles and unscanned floor (to see what it just placed, or to leave a failed
    grasp). With ``only_if_docked`` it does nothing unless the base stands at the grasp
    stance (a failure before the dock leaves nothing to back away from).

    Inputs: /perception/base_velocity, /map/costmap, /manipulation/stance.
    """

    def __init__(
        self, name: str = "BackOff", distance: float = 0.5, speed: float = 0.2, only_if_docked: bool = False
    ) -> None:
        super().__init__(name)
        self.distance, self.only_if_docked = distance, only_if_docked
        self.follower = PathFollower(FollowerConfig(max_speed=speed, face_travel=False))
        self.reads(keys.BASE_VELOCITY, keys.COSTMAP, keys.STANCE)
        self._go = 0.0

    def initialise(self) -> None:
        pose = self.robot.base_pose()
        stance: GraspStance | None = self.read(keys.STANCE)
        docked = stance is not None and pose.distance_to(stance.base_pose) < 0.3
        self._go = (
            0.0
            if self.only_if_docked and not docked
            else free_backing_distance(self.read(keys.COSTMAP), pose, self.distance)
        )
        back = Pose2D(pose.x - self._go * math.cos(pose.yaw), pose.y - self._go * math.sin(pose.yaw), pose.yaw)
        self.follower.start([pose, back], final_yaw=pose.yaw)

    def update(self) -> Status:
        if self._go <= 0.0:
            self.feedback_message = "no need (or no room) to back off"
            return Status.SUCCESS
        cmd = self.follower.command(
            self.robot.base_pose(), self.read(keys.BASE_VELOCITY, np.zeros(3)), self.services.control_dt
        )
        self.robot.set_base_velocity(cmd.vx, cmd.vy, cmd.wz)
        if cmd.done:
            stop_base(self.robot)
            self.feedback_message = f"backed off {self._go:.2f} m"
            return Status.SUCCESS
        self.feedback_message = f"backing off: {cmd.distance_remaining:.2f} m"
        return Status.RUNNING

    def terminate(self, new_status: Status) -> None:
        if self.status == Status.RUNNING and self._robot is not None:
            stop_base(self.robot)


class VerifyPlacement(RobotBehaviour):
    """Look at the crossing and check from the camera that the dropped object bridges (or
    covers) the obstruction with the bearing margin on both sides and the wheel track
    across; on success hand its footprint to MarkTraversableAndReplan.

    Inputs: /manipulation/crossing_pose, /manipulation/query (AffordanceQuery),
        /manipulation/obstruction_id, /perception/obstructions, /perception/frame(_seq),
        /perception/self_filter.
    Outputs: /manipulation/placed (PlacedObject), /manipulation/traversable_polygon.
    Failure codes: ``drop_misplaced`` (with the observed pose).
    """

    def __init__(self, name: str = "VerifyPlacement", frames: int = 3, config: PlacementConfig | None = None) -> None:
        super().__init__(name)
        self.frames, self.config = frames, config or PlacementConfig()
        self.reads(
            keys.CROSSING_POSE,
            keys.QUERY,
            keys.OBSTRUCTION_ID,
            keys.OBSTRUCTIONS,
            keys.FRAME,
            keys.FRAME_SEQ,
            keys.SELF_FILTER,
            keys.BASE_POSE,
        )
        self.writes(keys.PLACED, keys.TRAVERSABLE_POLYGON)
        self._frames: list[object] = []
        self._seq = 0

    def initialise(self) -> None:
        self._frames, self._seq = [], int(self.read(keys.FRAME_SEQ, 0)) + 1  # skip a frame: the head moves

    def update(self) -> Status:
        crossing: Pose2D = self.read(keys.CROSSING_POSE)
        pose: Pose2D = self.read(keys.BASE_POSE)
        look_at(self, pose, (crossing.x, crossing.y, 0.0))
        seq = int(self.read(keys.FRAME_SEQ, 0))
        if seq > self._seq:
            self._seq = seq
            self._frames.append(self.read(keys.FRAME))
        if len(self._frames) < self.frames:
            self.feedback_message = f"looking at the crossing ({len(self._frames)}/{self.frames} frames)"
            return Status.RUNNING
        polygon = self._obstruction_polygon()
        query: AffordanceQuery = self.read(keys.QUERY)
        placed = observe_placed_object(self._frames, polygon, self.read(keys.SELF_FILTER, []), self.config)  # type: ignore[arg-type]
        if placed is None:
            return self.fail_from(DropMisplaced("no object is seen lying at the crossing"))
        self.write(keys.PLACED, placed)
        # The margin the query asked for beyond each side of the obstruction (bearing for a hole).
        margin = max(0.0, (query.min_length - query.crossing_length) / 2)
        check = check_placement(placed, polygon.tolist(), crossing.yaw, query.min_width, margin, self.config)
        where = f"seen at ({placed.center_xy[0]:.2f}, {placed.center_xy[1]:.2f}, {math.degrees(placed.yaw):.0f} deg)"
        if not check.ok:
            return self.fail_from(
                DropMisplaced(
                    f"{'; '.join(check.reasons)} ({where})",
                    observed=(placed.center_xy[0], placed.center_xy[1], placed.yaw),
                )
            )
        self.write(keys.TRAVERSABLE_POLYGON, traversable_polygon(placed, self.config))
        self.feedback_message = (
            f"it bridges: {check.margin_near:.2f} m / {check.margin_far:.2f} m beyond the obstruction ({where})"
        )
        return Status.SUCCESS

    def _obstruction_polygon(self) -> np.ndarray:
        wanted = self.read(keys.OBSTRUCTION_ID)
        for o in self.read(keys.OBSTRUCTIONS, []):
            if o.report_id == wanted:
                return np.asarray(o.polygon, dtype=float)
        raise RuntimeError(f"{self.name}: obstruction {wanted} is not among the reported ones")


class IsHolding(RobotBehaviour):
    """SUCCESS while the hands hold an object. Inputs: /manipulation/held."""

    def __init__(self, name: str = "Holding?") -> None:
        super().__init__(name)
        self.reads(keys.HELD)

    def update(self) -> Status:
        held: HeldObject | None = self.read(keys.HELD)
        self.feedback_message = "holding an object" if held is not None else "the hands are empty"
        return Status.SUCCESS if held is not None else Status.FAILURE
