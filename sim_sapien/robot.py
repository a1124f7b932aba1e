"""``SapienRobot``: the :class:`bt_envtool.robot.Robot` interface over a :class:`SapienWorld`.

This is all the executive gets: odometry, joint states and targets, the head camera,
gripper touch, the robot's own kinematics and a clock. No object poses, no hole polygons.
"""

from __future__ import annotations

import numpy as np
import sapien

from bt_envtool.geometry import FloatArray, Pose2D
from bt_envtool.robot import ArmKinematics, CameraFrame, JointGroup
from sim_sapien.kinematics import PinocchioKinematics
from sim_sapien.pr2 import FINGER_PAD_LINKS, GROUP_JOINTS
from sim_sapien.pr2_description import SUSPENSION_JOINTS
from sim_sapien.world import SapienWorld

_GRIPPERS = (JointGroup.LEFT_GRIPPER, JointGroup.RIGHT_GRIPPER)


class SapienRobot:
    """The simulated PR2 as the executive sees it."""

    def __init__(self, world: SapienWorld) -> None:
        self.world = world
        self._pr2 = world.pr2
        self._kinematics = PinocchioKinematics(world.pr2)
        self._pad_entities = {g: {self._pr2.links[n].entity for n in FINGER_PAD_LINKS[g]} for g in _GRIPPERS}
        self.frames_captured = 0

    @property
    def time(self) -> float:
        return self.world.time

    def base_pose(self) -> Pose2D:
        return self._pr2.base_pose()

    def base_velocity(self) -> FloatArray:
        return self._pr2.base_velocity_body()

    def set_base_velocity(self, vx: float, vy: float, wz: float) -> None:
        self.world.drive_base(vx, vy, wz)

    def joint_names(self, group: JointGroup) -> tuple[str, ...]:
        return GROUP_JOINTS[group]

    def joint_positions(self, group: JointGroup) -> FloatArray:
        return self._pr2.positions(GROUP_JOINTS[group])

    def joint_velocities(self, group: JointGroup) -> FloatArray:
        return self._pr2.velocities(GROUP_JOINTS[group])

    def set_joint_targets(self, group: JointGroup, positions: FloatArray) -> None:
        values = np.asarray(positions, dtype=float).reshape(-1)
        if group in _GRIPPERS:
            self._pr2.set_gripper(group, float(values[0]))
        else:
            self._pr2.set_joint_targets(GROUP_JOINTS[group], values)

    def set_gripper_effort_limit(self, group: JointGroup, effort: float) -> None:
        self._pr2.set_gripper_force(group, effort)

    def gripper_in_contact(self, group: JointGroup) -> bool:
        pads = self._pad_entities[group]
        for contact in self.world.scene.get_contacts():
            a, b = contact.bodies[0].entity, contact.bodies[1].entity
            if (a in pads) == (b in pads):
                continue
            if any(np.linalg.norm(p.impulse) > 1e-6 for p in contact.points):
                return True
        return False

    def step(self, dt: float) -> None:
        self.world.step(dt)

    def capture_head(self) -> CameraFrame | None:
        """Render the head camera; None when the world's faults lose the frame on its way."""
        self.frames_captured += 1
        frame = self.world.head_camera.capture(self.world.scene, self.world.time, self.base_pose(), self.base_tilt())
        return frame if self.world.faults.deliver_frame(self.world.time) else None

    def base_tilt(self) -> tuple[float, float]:
        """The base's roll and pitch [rad], as the PR2's IMU measures them (the base's free
        roll and pitch joints: the wheels on uneven support)."""
        roll, pitch = self._pr2.positions(SUSPENSION_JOINTS[1:])
        return float(roll), float(pitch)

    @property
    def kinematics(self) -> ArmKinematics:
        return self._kinematics

    @property
    def scene(self) -> sapien.Scene:  # for sim-only tooling (pictures); not part of Robot
        return self.world.scene
