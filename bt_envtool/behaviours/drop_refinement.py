"""Refining the drop pose at the obstruction, with what the robot sees on the way.

The crossing is measured when the tool-use attempt begins, often from across the room, where
the camera has seen only part of the obstruction: a spill's far edge still unscanned, say.
Carrying toward it, the head looks over the load and the obstruction's estimate grows. Before
the drop, :class:`RefineDropPose` measures the crossing again from the obstruction as
perceived now, moves the base (straight, heading held: the base is holonomic) so that the
object's centre lies over the new crossing centre, and gives the object up when it is no
longer long or wide enough.
"""

from __future__ import annotations

import logging

import numpy as np
from py_trees.common import Status

from bt_envtool.behaviours import keys
from bt_envtool.behaviours.base import RobotBehaviour, stop_base
from bt_envtool.behaviours.motion import GraspedObject
from bt_envtool.behaviours.tool_use import query_for
from bt_envtool.errors import ErrorCode, ManipulationTimeout
from bt_envtool.geometry import Pose2D
from bt_envtool.skills.affordance.inverse_affordance import AffordanceConfig
from bt_envtool.skills.navigation.base_moves import shift_clear
from bt_envtool.skills.navigation.path_following import FollowerConfig, PathFollower
from bt_envtool.skills.navigation.relaxed_planner import Violation

_log = logging.getLogger(__name__)
_TOL = 1e-3  # [m] as the affordance checks round


class RefineDropPose(RobotBehaviour):
    """Before the drop: measure the crossing again from the obstruction as perceived now
    (:func:`query_for`); if the object's centre would land over ``tolerance`` [m] or more
    off the new crossing centre, drive the base straight by the shift, heading held, when
    its footprint there is clear (else drop where it stands: VerifyPlacement judges).

    Inputs: /manipulation/violation, /perception/obstructions, /manipulation/held,
        /manipulation/crossing_pose, /manipulation/drop_pose, /map/costmap,
        /perception/base_velocity, /manipulation/drop_slide.
    Outputs: /manipulation/query, /manipulation/crossing_pose, /manipulation/drop_pose.
    Failure codes: ``obstruction_grew`` (the held object is now too short or too narrow for
        it), ``manipulation_timeout`` (the move took over ``budget_s``).
    """

    def __init__(
        self,
        name: str = "RefineDropPose",
        config: AffordanceConfig | None = None,
        tolerance: float = 0.03,
        speed: float = 0.15,
        budget_s: float = 20.0,
    ) -> None:
        super().__init__(name)
        self.config = config or AffordanceConfig()
        self.tolerance, self.budget_s = tolerance, budget_s
        self.follower = PathFollower(FollowerConfig(max_speed=speed, face_travel=False))
        self.reads(
            keys.VIOLATION,
            keys.OBSTRUCTIONS,
            keys.HELD,
            keys.CROSSING_POSE,
            keys.DROP_POSE,
            keys.COSTMAP,
            keys.BASE_VELOCITY,
            keys.DROP_SLIDE,
        )
        self.writes(keys.QUERY, keys.CROSSING_POSE, keys.DROP_POSE)
        self._moving = False
        self._started = 0.0
        self._problem: tuple[ErrorCode, str] | None = None

    def initialise(self) -> None:
        self._moving, self._problem, self._started = False, None, self.robot.time
        violation: Violation | None = self.read(keys.VIOLATION)
        held: GraspedObject | None = self.read(keys.HELD)
        old: Pose2D | None = self.read(keys.CROSSING_POSE)
        drop: Pose2D | None = self.read(keys.DROP_POSE)
        if violation is None or held is None or old is None or drop is None:
            return
        try:
            query, track = query_for(list(self.read(keys.OBSTRUCTIONS, [])), violation, self.config)
        except ValueError:
            return  # the crossing cannot be measured now: keep the old one
        if query is None or track is None:
            return
        self.write(keys.QUERY, query)
        length, width = float(held.box_base.size[0]), float(held.box_base.size[1])
        if length < query.min_length - _TOL or width < query.min_width - _TOL:
            self._problem = (
                ErrorCode.OBSTRUCTION_GREW,
                f"{track.kind} {track.report_id} seen closer needs {query.min_length:.2f} x {query.min_width:.2f} m; "
                f"the held object is {length:.2f} x {width:.2f} m",
            )
            return
        new = query.crossing_pose
        slide = float(self.read(keys.DROP_SLIDE, 0.0))  # PlanCarry slid the crossing sideways: keep it
        new = Pose2D(new.x - slide * np.sin(new.yaw), new.y + slide * np.cos(new.yaw), new.yaw)
        self.write(keys.CROSSING_POSE, new)
        shift = np.array([new.x - old.x, new.y - old.y])
        pose = self.robot.base_pose()
        goal = Pose2D(drop.x + float(shift[0]), drop.y + float(shift[1]), pose.yaw)
        if pose.distance_to(goal) < self.tolerance:
            return
        if not shift_clear(self.read(keys.COSTMAP), pose, goal, track.polygon):
            _log.info("%s: the crossing moved %.2f m; the base cannot follow it", self.name, pose.distance_to(goal))
            return
        self.write(keys.DROP_POSE, goal)
        self.follower.start([pose, goal], final_yaw=pose.yaw)
        self._moving = True
        _log.info("%s: the crossing moved (%.2f, %.2f) m as the obstruction was seen closer", self.name, *shift)

    def update(self) -> Status:
        if self._problem is not None:
            return self.fail(*self._problem)
        if not self._moving:
            self.feedback_message = "the drop pose stands"
            return Status.SUCCESS
        if self.robot.time - self._started > self.budget_s:
            stop_base(self.robot)
            late = ManipulationTimeout(f"did not reach the refined drop pose within {self.budget_s:.0f} s")
            return self.fail_from(late)
        cmd = self.follower.command(
            self.robot.base_pose(), self.read(keys.BASE_VELOCITY, np.zeros(3)), self.services.control_dt
        )
        self.robot.set_base_velocity(cmd.vx, cmd.vy, cmd.wz)
        if cmd.done:
            stop_base(self.robot)
            self.feedback_message = "at the refined drop pose"
            return Status.SUCCESS
        self.feedback_message = f"to the refined drop pose: {cmd.distance_remaining:.2f} m"
        return Status.RUNNING

    def terminate(self, new_status: Status) -> None:
        if self.status == Status.RUNNING and self._robot is not None:
            stop_base(self.robot)
