"""Shared by the manipulation behaviours: what the hands hold, the target as perception
knows it now, pointing the head, and running a pure motion script one tick at a time
(:class:`ScriptBehaviour`, with its planning job in the background), plus arm postures.

Each behaviour reads its inputs, starts or polls ONE skill, writes its result or an error
code, and returns a status. The object is only ever known as perception saw it.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from py_trees.common import Status

from bt_envtool.behaviours import keys
from bt_envtool.behaviours.base import Job, RobotBehaviour, result_or_error, stop_base
from bt_envtool.errors import SkillError
from bt_envtool.geometry import Pose2D, wrap_angle
from bt_envtool.robot import ARMS, GRIPPERS, JointGroup
from bt_envtool.robot_model import ARM_TUCKED_LEFT, ARM_TUCKED_RIGHT
from bt_envtool.skills.manipulation.grasp_geometry import BoxEstimate
from bt_envtool.skills.manipulation.map_obstacles import map_obstacles_near
from bt_envtool.skills.manipulation.motion_scripts import (
    ArmState,
    ExecutionConfig,
    MotionCommand,
    Script,
    follow_trajectories,
)
from bt_envtool.skills.manipulation.posture_planning import (
    plan_posture_motion,
    plan_ready_posture,
)
from bt_envtool.skills.perception.boxes import OrientedBox
from bt_envtool.skills.perception.observations import Candidate

_log = logging.getLogger(__name__)


@dataclass(frozen=True)
class GraspedObject:
    """The object in the hands, as the grasp left it: the candidate it was, its expected box
    in the base frame, the finger angles it settled at (the slip monitor's reference:
    :class:`~bt_envtool.skills.perception.slip_monitor.HeldObjectMonitor`) and how far
    ahead of the base centre its centre is held [m]."""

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


def current_target(behaviour: RobotBehaviour) -> Candidate | None:
    """The target candidate as perception knows it now (the fused, latest estimate)."""
    wanted = behaviour.read(keys.TARGET_CANDIDATE_ID)
    for c in behaviour.read(keys.CANDIDATES, []):
        if c.candidate_id == wanted:
            return c
    target: Candidate | None = behaviour.read(keys.TARGET)
    return target if target is not None and target.candidate_id == wanted else None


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
    kinematics: object,
    posture: str,
    current: dict[JointGroup, np.ndarray],
    torso: float,
    obstacles: tuple[OrientedBox, ...] = (),
) -> dict[JointGroup, np.ndarray]:
    if posture == "tucked":
        return {
            JointGroup.LEFT_ARM: np.asarray(ARM_TUCKED_LEFT, dtype=float),
            JointGroup.RIGHT_ARM: np.asarray(ARM_TUCKED_RIGHT, dtype=float),
        }
    return plan_ready_posture(kinematics, current, torso, obstacles)  # type: ignore[arg-type]


def _plan_posture(
    kinematics: object,
    posture: str,
    current: dict[JointGroup, np.ndarray],
    torso: float,
    obstacles: tuple[OrientedBox, ...],
) -> object:
    goals = _posture_goals(kinematics, posture, current, torso, obstacles)
    return plan_posture_motion(kinematics, goals, current, torso, obstacles)  # type: ignore[arg-type]


class MoveArmsTo(ScriptBehaviour):
    """Move both arms, collision-free (RRT-Connect), to a posture: ``ready`` (hands high and
    out, pads forward: docking can bring an object between them) or ``tucked`` (inside the
    base footprint, out of the camera's view: for driving). Planned by
    :func:`~bt_envtool.skills.manipulation.posture_planning.plan_posture_motion` against the
    robot's own body and the static map's walls and furniture within 1.5 m (the ready IK
    branch too: "hands high and out" put an elbow into a wall 0.75 m beside the base in
    gen_s1_0031; where none is clear, ``ik_failed``), executed one arm at a time in the
    order it was planned (each arm's path assumes the one before it has arrived).

    Inputs: /perception/base_pose (the arms' and torso's joint state from the robot).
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
        base: Pose2D = self.read(keys.BASE_POSE) or self.robot.base_pose()
        sv = self.services
        walls = map_obstacles_near(base, sv.map_walls, sv.map_boxes, sv.wall_height)
        return _plan_posture, (self.robot.kinematics, self.posture, current, torso, walls)

    def script(self, planned: object) -> Script:
        trajectories = planned  # dict[JointGroup, Trajectory]
        return self._sequential(trajectories)  # type: ignore[arg-type]

    def _sequential(self, trajectories: dict) -> Script:  # type: ignore[type-arg]
        yield MotionCommand(phase=f"arms to {self.posture}")
        for arm, trajectory in trajectories.items():  # the planning order
            yield from follow_trajectories({arm: trajectory}, self.execution, f"{arm.value} to {self.posture}")
        return None
