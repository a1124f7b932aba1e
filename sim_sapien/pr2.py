"""The PR2 in SAPIEN: articulation set-up, joint groups and low-level control.

Declarative configuration (joint groups, drive gains, keyframes) lives in :class:`PR2Config`;
:class:`PR2` loads the prepared description (see :mod:`sim_sapien.pr2_description`) and
runs the controllers every physics step:

* the holonomic base tracks a commanded twist through stiff PD drives on the virtual
  x / y / yaw joints with velocity feed-forward; below them the undriven z / roll / pitch
  joints let gravity press the base onto its wheels, and the casters are steered and
  their wheels spun with the motion (:mod:`sim_sapien.base_wheels`), so the floor, or a
  board, carries the robot;
* torso, head and arms track position targets (linearly interpolated over each
  :meth:`PR2.step_control` call) under PD control with gravity compensation (which
  leaves the z / roll / pitch joints out: the wheels hold the base up);
* each gripper's finger joints track one opening target; the finger tips and parallel
  links are driven to the measured finger angle every step (emulating the real
  gripper's mimic coupling, which SAPIEN builds incompletely), so the pads stay parallel.
"""

from __future__ import annotations

import logging
import math
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import sapien

from bt_envtool.geometry import FloatArray, Pose2D, wrap_angle
from bt_envtool.robot import JointGroup
from bt_envtool.robot_model import ARM_TUCKED_LEFT, ARM_TUCKED_RIGHT
from sim_sapien.base_wheels import CasterSteering, WheelConfig
from sim_sapien.pr2_description import SUSPENSION_JOINTS, VIRTUAL_JOINTS, write_prepared_urdf

_log = logging.getLogger(__name__)

ARM_JOINTS = (
    "shoulder_pan_joint",
    "shoulder_lift_joint",
    "upper_arm_roll_joint",
    "elbow_flex_joint",
    "forearm_roll_joint",
    "wrist_flex_joint",
    "wrist_roll_joint",
)

GROUP_JOINTS: dict[JointGroup, tuple[str, ...]] = {
    JointGroup.TORSO: ("torso_lift_joint",),
    JointGroup.HEAD: ("head_pan_joint", "head_tilt_joint"),
    JointGroup.LEFT_ARM: tuple("l_" + j for j in ARM_JOINTS),
    JointGroup.RIGHT_ARM: tuple("r_" + j for j in ARM_JOINTS),
    JointGroup.LEFT_GRIPPER: ("l_gripper_l_finger_joint",),
    JointGroup.RIGHT_GRIPPER: ("r_gripper_l_finger_joint",),
}

# Joints that follow a gripper's l_finger angle (emulated mimic), with their sign.
GRIPPER_FOLLOWERS: dict[JointGroup, tuple[tuple[str, float], ...]] = {
    side: tuple(
        (f"{p}_gripper_{j}", 1.0)
        for j in ("r_finger_joint", "l_finger_tip_joint", "r_finger_tip_joint", "l_parallel_root_joint")
    )
    for side, p in ((JointGroup.LEFT_GRIPPER, "l"), (JointGroup.RIGHT_GRIPPER, "r"))
}

FINGER_PAD_LINKS: dict[JointGroup, tuple[str, ...]] = {
    JointGroup.LEFT_GRIPPER: ("l_gripper_l_finger_tip_link", "l_gripper_r_finger_tip_link"),
    JointGroup.RIGHT_GRIPPER: ("r_gripper_l_finger_tip_link", "r_gripper_r_finger_tip_link"),
}

CASTER_LINKS = (
    "fl_caster_rotation_link",
    "fr_caster_rotation_link",
    "bl_caster_rotation_link",
    "br_caster_rotation_link",
)


@dataclass(frozen=True)
class DriveGains:
    stiffness: float
    damping: float
    force_limit: float


@dataclass(frozen=True)
class PR2Config:
    """Declarative PR2 set-up (gains measured in ``shared/notes/sapien-pr2.md``)."""

    # Force limit [N, N m]: about 0.3 g for the 140 kg robot, what its wheels' traction
    # could give (the follower asks 0.5 m/s^2, 70 N), and less than the ~630 N that would
    # tip it over its wheels. Little enough that a wheel meeting a board's edge climbs it
    # (the wheel drives do the work) instead of being rammed into it: crossing a board at
    # 0.05-0.45 m/s and headings +-3 deg, the board moved up to 4.9 cm at 5 kN, 2.9 cm at
    # 400 N. The base stalls against a wall.
    base: DriveGains = DriveGains(1e6, 5e4, 400.0)
    torso: DriveGains = DriveGains(1e6, 1e4, 1e5)
    head: DriveGains = DriveGains(200.0, 20.0, 50.0)
    arm: DriveGains = DriveGains(2e3, 2e2, 500.0)
    # The arm motors' rated efforts [N m] (the PR2 URDF's `effort` limits: 30 at the
    # shoulder, upper arm, elbow and forearm, 10 at the wrist) cap ``arm``'s force limit, as
    # the real motors' current limits do. Gravity on the arms is compensated (the real arms'
    # counterbalance), so the efforts carry only the load and contact. 500 N m (17 times the
    # real shoulder) is enough to lever the 140 kg base off its wheels.
    arm_effort: tuple[tuple[str, float], ...] = (
        ("shoulder_pan_joint", 30.0),
        ("shoulder_lift_joint", 30.0),
        ("upper_arm_roll_joint", 30.0),
        ("elbow_flex_joint", 30.0),
        ("forearm_roll_joint", 30.0),
        ("wrist_flex_joint", 10.0),
        ("wrist_roll_joint", 10.0),
    )
    finger: DriveGains = DriveGains(100.0, 2.0, 20.0)
    # The right finger follows the left one stiffly: the real linkage forbids the two
    # fingers turning the same way, so a held object cannot pivot in the grip.
    finger_follower: DriveGains = DriveGains(2000.0, 20.0, 100.0)
    # Tips keep the pads parallel (the real gripper's linkage); stiff, or a pinched board pivots.
    finger_tip: DriveGains = DriveGains(1000.0, 10.0, 100.0)
    parallel_link: DriveGains = DriveGains(10.0, 0.5, 5.0)
    laser_tilt: DriveGains = DriveGains(50.0, 5.0, 10.0)
    # The base's undriven z / roll / pitch: damping only [N s/m, N m s/rad], no stiffness
    # (the tyres' and frame's losses). At 50 N m s/rad in roll and pitch the base bounced to
    # 7.5 deg climbing a 3 cm board at 0.45 m/s (and pushed it 3.7 cm); at 500, 5.3 deg
    # (3.8 deg is one axle up 3 cm). It still tips into an open hole past 10 deg.
    suspension_damping: tuple[float, float, float] = (200.0, 500.0, 500.0)
    wheels: WheelConfig = field(default_factory=WheelConfig)
    # Keyframes: arm joint positions [rad] in ARM_JOINTS order (left arm; the right arm mirrors).
    arm_tucked_left: tuple[float, ...] = ARM_TUCKED_LEFT
    arm_tucked_right: tuple[float, ...] = ARM_TUCKED_RIGHT
    head_start: tuple[float, float] = (0.0, 0.75)
    gripper_open: float = 0.5
    max_base_speed: float = 1.0  # [m/s] clamp of commanded twist
    max_base_turn: float = 1.5  # [rad/s]
    friction: float = 1.0  # of the robot's links (finger pads included)
    # Finger pads are rubber patches ~2 cm across: torsional friction about the contact
    # normal (PhysX patch radius) instead of point contacts that spin freely.
    pad_patch_radius: float = 0.01  # [m]
    extra_joint_gains: dict[str, DriveGains] = field(default_factory=dict)


class PR2:
    """The PR2 articulation in a SAPIEN scene, with its controllers."""

    def __init__(self, scene: sapien.Scene, config: PR2Config | None = None, urdf_dir: Path | None = None) -> None:
        self.config = config or PR2Config()
        self.scene = scene
        path = write_prepared_urdf(urdf_dir or Path(tempfile.gettempdir()) / "bt_envtool_pr2")
        loader = scene.create_urdf_loader()
        loader.fix_root_link = True
        loader.set_material(self.config.friction, self.config.friction, 0.0)
        builder = loader.load_file_as_articulation_builder(str(path))
        self.articulation: sapien.physx.PhysxArticulation = builder.build(fix_root_link=True, build_mimic_joints=False)
        self.articulation.set_name("pr2")
        self.joints = {j.name: j for j in self.articulation.active_joints}
        self.joint_index = {j.name: i for i, j in enumerate(self.articulation.active_joints)}
        self.links = {link.name: link for link in self.articulation.links}
        self._disable_self_collision()
        self._set_drives()
        self.wheels = CasterSteering(self.joints, self.joint_index, self.config.wheels)
        self._suspension_index = np.array([self.joint_index[n] for n in SUSPENSION_JOINTS])
        # Joints without limits (the forearm and wrist rolls): a target means an angle, and
        # the joint turns the short way to it (what ros_control's trajectory controller does
        # for a continuous joint), never a whole turn because a plan wrapped its angles.
        self._continuous = frozenset(
            n for n, j in self.joints.items() if not np.all(np.isfinite(np.asarray(j.get_limits(), dtype=float)))
        )
        self._base_target = np.zeros(3)
        self._twist_world = np.zeros(3)
        self._twist_cmd = np.zeros(3)  # vx, vy (base frame), wz
        self._targets: dict[str, float] = {}
        self._targets_from: dict[str, float] = {}
        self._interp_t = 1.0
        self._interp_T = 0.0
        self._gripper_target: dict[JointGroup, float] = {
            JointGroup.LEFT_GRIPPER: self.config.gripper_open,
            JointGroup.RIGHT_GRIPPER: self.config.gripper_open,
        }
        self._finger_force: dict[JointGroup, float] = {
            JointGroup.LEFT_GRIPPER: self.config.finger.force_limit,
            JointGroup.RIGHT_GRIPPER: self.config.finger.force_limit,
        }

    # --- set-up ---------------------------------------------------------------------
    def _disable_self_collision(self) -> None:
        """Hulls of non-adjacent links overlap at start-up (the robot would explode): the
        robot's links never collide with each other; they still collide with the world."""
        for link in self.articulation.links:
            for shape in link.collision_shapes:
                groups = shape.get_collision_groups()
                groups[2] |= 1 << 31
                shape.set_collision_groups(groups)
                if "finger_tip" in link.name:
                    shape.set_patch_radius(self.config.pad_patch_radius)
                    shape.set_min_patch_radius(self.config.pad_patch_radius)

    def _gains_for(self, name: str) -> DriveGains:
        c = self.config
        if name in c.extra_joint_gains:
            return c.extra_joint_gains[name]
        if name in VIRTUAL_JOINTS:
            return c.base
        if name == "torso_lift_joint":
            return c.torso
        if name.startswith("head_"):
            return c.head
        if name.startswith("laser_tilt"):
            return c.laser_tilt
        if "finger_tip" in name:
            return c.finger_tip
        if name.endswith("gripper_r_finger_joint"):
            return c.finger_follower
        if "parallel" in name:
            return c.parallel_link
        if "finger" in name:
            return c.finger
        for joint, effort in c.arm_effort:
            if name in (f"l_{joint}", f"r_{joint}"):
                return DriveGains(c.arm.stiffness, c.arm.damping, min(c.arm.force_limit, effort))
        return c.arm

    def _set_drives(self) -> None:
        """Drive gains for every joint but the casters and wheels (their own controller's)."""
        suspension = dict(zip(SUSPENSION_JOINTS, self.config.suspension_damping, strict=True))
        for name, joint in self.joints.items():
            if name in CasterSteering.joint_names():
                continue
            if name in suspension:
                joint.set_drive_properties(0.0, suspension[name], 1e7, "force")
                continue
            g = self._gains_for(name)
            joint.set_drive_properties(g.stiffness, g.damping, g.force_limit, "force")

    # --- state ----------------------------------------------------------------------
    def qpos(self) -> FloatArray:
        return np.asarray(self.articulation.get_qpos(), dtype=float)

    def qvel(self) -> FloatArray:
        return np.asarray(self.articulation.get_qvel(), dtype=float)

    def positions(self, names: tuple[str, ...]) -> FloatArray:
        q = self.qpos()
        return np.array([q[self.joint_index[n]] for n in names])

    def velocities(self, names: tuple[str, ...]) -> FloatArray:
        v = self.qvel()
        return np.array([v[self.joint_index[n]] for n in names])

    def base_pose(self) -> Pose2D:
        x, y, yaw = self.positions(VIRTUAL_JOINTS)
        return Pose2D(float(x), float(y), wrap_angle(float(yaw)))

    def link_poses(self) -> dict[str, FloatArray]:
        """Every link's 4x4 pose in the world, by link name: for display only (a recording
        shows the arms move); nothing that decides may read it."""
        return {
            link.name: np.asarray(link.entity_pose.to_transformation_matrix(), dtype=float)
            for link in self.articulation.links
        }

    def base_velocity_body(self) -> FloatArray:
        vx, vy, wz = self.velocities(VIRTUAL_JOINTS)
        yaw = self.positions(VIRTUAL_JOINTS)[2]
        c, s = math.cos(yaw), math.sin(yaw)
        return np.array([c * vx + s * vy, -s * vx + c * vy, wz])

    # --- reset ----------------------------------------------------------------------
    def reset(self, start: Pose2D, torso: float = 0.0, height: float = 0.0) -> None:
        """Place the robot at ``start`` with the arms tucked, grippers open, head tilted down,
        the base upright and its wheels ``height`` [m] above the floor (0.03: on a 3 cm board)."""
        q = np.zeros(self.articulation.dof)
        values = dict(zip(VIRTUAL_JOINTS, (start.x, start.y, start.yaw), strict=True))
        values[SUSPENSION_JOINTS[0]] = height
        values["torso_lift_joint"] = torso
        values.update(zip(GROUP_JOINTS[JointGroup.HEAD], self.config.head_start, strict=True))
        values.update(zip(GROUP_JOINTS[JointGroup.LEFT_ARM], self.config.arm_tucked_left, strict=True))
        values.update(zip(GROUP_JOINTS[JointGroup.RIGHT_ARM], self.config.arm_tucked_right, strict=True))
        for side in (JointGroup.LEFT_GRIPPER, JointGroup.RIGHT_GRIPPER):
            values[GROUP_JOINTS[side][0]] = self.config.gripper_open
            for name, sign in GRIPPER_FOLLOWERS[side]:
                values[name] = sign * self.config.gripper_open
        for name, v in values.items():
            q[self.joint_index[name]] = v
        self.articulation.set_qpos(q)
        self.articulation.set_qvel(np.zeros(self.articulation.dof))
        self.wheels.reset()
        self._base_target = np.array([start.x, start.y, start.yaw])
        self._twist_cmd[:] = 0.0
        self._twist_world[:] = 0.0
        self._targets = {n: float(v) for n, v in values.items() if n not in VIRTUAL_JOINTS + SUSPENSION_JOINTS}
        self._targets_from = dict(self._targets)
        self._interp_t, self._interp_T = 1.0, 0.0
        for side in self._gripper_target:
            self._gripper_target[side] = self.config.gripper_open
        for name, joint in self.joints.items():
            if name in self._targets:
                joint.set_drive_target(self._targets[name])
            joint.set_drive_velocity_target(0.0)
        for name, v in zip(VIRTUAL_JOINTS, self._base_target, strict=True):
            self.joints[name].set_drive_target(float(v))

    # --- commands -------------------------------------------------------------------
    def set_base_twist(self, vx: float, vy: float, wz: float) -> None:
        speed = math.hypot(vx, vy)
        if speed > self.config.max_base_speed:
            vx, vy = vx * self.config.max_base_speed / speed, vy * self.config.max_base_speed / speed
        wz = float(np.clip(wz, -self.config.max_base_turn, self.config.max_base_turn))
        self._twist_cmd = np.array([vx, vy, wz], dtype=float)

    def set_joint_targets(self, names: tuple[str, ...], values: FloatArray) -> None:
        """New position targets, reached by linear interpolation over the next control period
        (a continuous joint's target is taken next to where it is commanded now: the short way)."""
        current = self._current_interpolated()
        self._targets_from = current
        q = self.qpos()
        for n, v in zip(names, values, strict=True):
            target = float(v)
            if n in self._continuous:
                now = current.get(n, float(q[self.joint_index[n]]))
                target = now + wrap_angle(target - now)
            self._targets[n] = target
        self._interp_t = 0.0

    def set_gripper(self, side: JointGroup, opening: float) -> None:
        self._gripper_target[side] = float(opening)

    def set_gripper_force(self, side: JointGroup, force_limit: float) -> None:
        self._finger_force[side] = float(force_limit)
        g = self.config.finger
        self.joints[GROUP_JOINTS[side][0]].set_drive_properties(g.stiffness, g.damping, force_limit, "force")

    def _current_interpolated(self) -> dict[str, float]:
        if self._interp_T <= 0.0 or self._interp_t >= self._interp_T:
            return dict(self._targets)
        a = self._interp_t / self._interp_T
        return {
            n: self._targets_from.get(n, v) + a * (v - self._targets_from.get(n, v)) for n, v in self._targets.items()
        }

    # --- control loop ---------------------------------------------------------------
    def step_control(self, duration: float, timestep: float) -> int:
        """Run ``duration`` [s] of physics (whole steps of ``timestep``), controllers every step.

        Returns the number of physics steps taken.
        """
        n = max(1, round(duration / timestep))
        self._interp_T = n * timestep
        self._interp_t = 0.0
        for _ in range(n):
            self._interp_t += timestep
            self._apply(timestep)
            self.scene.step()
        # Targets reached: the next period holds them (it must not replay the ramp).
        self._targets_from = dict(self._targets)
        return n

    def _apply(self, dt: float) -> None:
        vx, vy, wz = self._twist_cmd
        yaw = self._base_target[2]
        c, s = math.cos(yaw), math.sin(yaw)
        self._twist_world = np.array([c * vx - s * vy, s * vx + c * vy, wz])
        self._base_target = self._base_target + self._twist_world * dt
        self._base_target[2] = wrap_angle(float(self._base_target[2]))
        # PhysX wraps a continuous joint's position (by 4 pi at +-2 pi): give the yaw drive
        # its target next to the position it reads now, or the PD error jumps by turns.
        q = self.qpos()
        yaw_now = float(q[self.joint_index[VIRTUAL_JOINTS[2]]])
        drive_targets = (
            self._base_target[0],
            self._base_target[1],
            yaw_now + wrap_angle(float(self._base_target[2]) - yaw_now),
        )
        for name, target, vel in zip(VIRTUAL_JOINTS, drive_targets, self._twist_world, strict=True):
            joint = self.joints[name]
            joint.set_drive_target(float(target))
            joint.set_drive_velocity_target(float(vel))
        targets = self._current_interpolated()
        for name, v in targets.items():
            if name in self.joints and name not in self._gripper_joint_names():
                self.joints[name].set_drive_target(v)
        self.wheels.apply(self._twist_cmd, q, self.qvel())
        for side, opening in self._gripper_target.items():
            finger = GROUP_JOINTS[side][0]
            self.joints[finger].set_drive_target(opening)
            measured = q[self.joint_index[finger]]
            for name, sign in GRIPPER_FOLLOWERS[side]:
                self.joints[name].set_drive_target(float(sign * measured))
        qf = self.articulation.compute_passive_force(gravity=True, coriolis_and_centrifugal=True)
        qf[self._suspension_index] = 0.0  # the wheels carry the base, not the compensation
        self.articulation.set_qf(qf)

    def _gripper_joint_names(self) -> set[str]:
        names = {GROUP_JOINTS[s][0] for s in self._gripper_target}
        for s in self._gripper_target:
            names.update(n for n, _ in GRIPPER_FOLLOWERS[s])
        return names
