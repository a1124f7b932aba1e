"""Dropping the object across the obstruction (the grasp reversed, paper IV-D), backing off
to look, and checking from the camera that it bridges.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable

import numpy as np
from py_trees.common import Status

from bt_envtool.behaviours import keys
from bt_envtool.behaviours.base import RobotBehaviour, look_at, stop_base
from bt_envtool.behaviours.motion import GraspedObject, ScriptBehaviour
from bt_envtool.errors import DropMisplaced, ManipulationTimeout
from bt_envtool.geometry import Pose2D
from bt_envtool.robot import ARMS, JointGroup
from bt_envtool.skills.affordance.inverse_affordance import AffordanceQuery
from bt_envtool.skills.manipulation.grasp_planning import plan_drop
from bt_envtool.skills.manipulation.grasp_stance import GraspStance
from bt_envtool.skills.manipulation.motion_scripts import ExecutionConfig, Script, drop_script
from bt_envtool.skills.navigation.base_moves import free_backing_distance
from bt_envtool.skills.navigation.path_following import FollowerConfig, PathFollower
from bt_envtool.skills.perception.placement_check import (
    PlacementConfig,
    check_placement,
    observe_placed_object,
    traversable_polygon,
)

_log = logging.getLogger(__name__)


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
        self,
        name: str = "BackOff",
        distance: float = 0.5,
        speed: float = 0.2,
        only_if_docked: bool = False,
        budget_s: float = 20.0,
    ) -> None:
        super().__init__(name)
        self.budget_s = budget_s
        self._started = 0.0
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
        self._started = self.robot.time

    def update(self) -> Status:
        if self.robot.time - self._started > self.budget_s:
            stop_base(self.robot)
            return self.fail_from(ManipulationTimeout(f"did not back off within {self.budget_s:.0f} s"))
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
        held: GraspedObject | None = self.read(keys.HELD)
        self.feedback_message = "holding an object" if held is not None else "the hands are empty"
        return Status.SUCCESS if held is not None else Status.FAILURE
