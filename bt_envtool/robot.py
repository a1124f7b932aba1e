"""The narrow robot interface that skills and behaviours see.

It is what a real PR2 would offer: odometry, joint states and targets per group, the
head RGB-D camera, gripper touch, its own kinematic model, and a clock. Nothing here
exposes the simulator's ground truth (object poses, the hole polygon); that lives in
``sim_sapien`` and is only used to score a run.

``sim_sapien.robot.SapienRobot`` implements :class:`Robot`; tests use fakes.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from bt_envtool.geometry import FloatArray, Pose2D


# Not a StrEnum (ruff UP042): str() and f-strings of a member print ``JointGroup.LEFT_ARM``
# in messages and logs; a StrEnum would print ``left_arm`` and change those texts.
class JointGroup(str, enum.Enum):  # noqa: UP042
    """Groups of joints commanded together."""

    TORSO = "torso"
    HEAD = "head"
    LEFT_ARM = "left_arm"
    RIGHT_ARM = "right_arm"
    LEFT_GRIPPER = "left_gripper"
    RIGHT_GRIPPER = "right_gripper"


ARMS = (JointGroup.LEFT_ARM, JointGroup.RIGHT_ARM)
GRIPPERS = (JointGroup.LEFT_GRIPPER, JointGroup.RIGHT_GRIPPER)
GRIPPER_OF = {JointGroup.LEFT_ARM: JointGroup.LEFT_GRIPPER, JointGroup.RIGHT_ARM: JointGroup.RIGHT_GRIPPER}


@dataclass(frozen=True)
class CameraIntrinsics:
    """Pinhole intrinsics [px] of an image ``width`` x ``height``."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    near: float  # [m]
    far: float  # [m]

    def matrix(self) -> FloatArray:
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])


@dataclass(frozen=True)
class CameraFrame:
    """One RGB-D frame of the head camera.

    Attributes:
        stamp: simulated time of capture [s].
        rgb: HxWx3 uint8.
        depth: HxW float32 [m] along the optical axis; 0 where there is no return.
        points_world: HxWx3 float32 [m], world frame; NaN where there is no return.
        intrinsics: the pinhole model.
        camera_to_world: 4x4 pose of the optical frame (x right, y down, z forward).
        base_pose: the robot's odometry when the frame was taken.
        base_tilt: the base's roll and pitch [rad] from its IMU then (about its x, then its
            y axis; 0 on level floor, a few degrees while a wheel climbs a board).
    """

    stamp: float
    rgb: NDArray[np.uint8]
    depth: NDArray[np.float32]
    points_world: NDArray[np.float32]
    intrinsics: CameraIntrinsics
    camera_to_world: FloatArray
    base_pose: Pose2D
    base_tilt: tuple[float, float] = (0.0, 0.0)

    @property
    def camera_position(self) -> FloatArray:
        return np.asarray(self.camera_to_world[:3, 3], dtype=float)

    def valid_mask(self) -> NDArray[np.bool_]:
        """Pixels with a depth return."""
        return np.asarray(np.isfinite(self.points_world[..., 0]) & (self.depth > 0))

    def project(self, points_world: ArrayLike) -> tuple[FloatArray, FloatArray, NDArray[np.bool_]]:
        """Pinhole projection of world points (N, 3): pixel coordinates (N, 2) [px], depth
        along the optical axis (N,) [m], and which lie beyond the near plane."""
        pose = np.asarray(self.camera_to_world, dtype=float)
        cam = (np.asarray(points_world, dtype=float).reshape(-1, 3) - pose[:3, 3]) @ pose[:3, :3]
        intr = self.intrinsics
        ahead = cam[:, 2] > intr.near
        z = np.where(ahead, cam[:, 2], 1.0)
        uv = np.column_stack([intr.fx * cam[:, 0] / z + intr.cx, intr.fy * cam[:, 1] / z + intr.cy])
        return uv, cam[:, 2], ahead

    def in_image(self, points_world: ArrayLike, margin_px: float = 0.0) -> NDArray[np.bool_]:
        """Which world points (N, 3) project into the image, at least ``margin_px`` inside
        its border, in front of the camera."""
        uv, _, ahead = self.project(points_world)
        w, h = self.intrinsics.width, self.intrinsics.height
        inside = (uv[:, 0] >= margin_px) & (uv[:, 0] < w - margin_px) & (uv[:, 1] >= margin_px)
        return np.asarray(ahead & inside & (uv[:, 1] < h - margin_px))


@runtime_checkable
class ArmKinematics(Protocol):
    """The robot's own kinematic model (no world state). Poses are 4x4 in the base frame
    (``base_footprint``: x forward, y left, z up, on the floor under the base centre)."""

    def joint_limits(self, group: JointGroup) -> tuple[FloatArray, FloatArray]:
        """Lower and upper limits [rad or m] of a group's joints."""
        ...

    def tool_pose(self, group: JointGroup, arm_q: FloatArray, torso: float) -> FloatArray:
        """Forward kinematics: the gripper tool frame of an arm group."""
        ...

    def link_poses(self, group: JointGroup, arm_q: FloatArray, torso: float) -> dict[str, FloatArray]:
        """Forward kinematics of every link of an arm group (for collision checking)."""
        ...

    def link_hulls(self, group: JointGroup) -> dict[str, list[FloatArray]]:
        """Collision geometry of an arm group: per link, convex hulls as (N, 3) vertices in
        the link frame (the same shapes the physics collides)."""
        ...

    def body_hulls(self, torso: float) -> list[FloatArray]:
        """Collision geometry of the rest of the robot (base, torso, head) at a torso
        height: convex hulls as (N, 3) vertices in the base frame."""
        ...

    def inverse(
        self, group: JointGroup, tool_pose: FloatArray, torso: float, seed: FloatArray, max_iterations: int = 200
    ) -> tuple[FloatArray, bool, float]:
        """One IK solve from ``seed``: (arm_q, converged, residual). Limits are NOT enforced
        here (the solver ignores them); callers check and restart."""
        ...


@runtime_checkable
class Robot(Protocol):
    """What the executive can sense and command."""

    @property
    def time(self) -> float:
        """Simulated time [s]."""
        ...

    def base_pose(self) -> Pose2D:
        """Odometry: the base pose in the world (map) frame."""
        ...

    def base_velocity(self) -> FloatArray:
        """Measured base velocity (vx, vy [m/s] in the base frame, wz [rad/s])."""
        ...

    def set_base_velocity(self, vx: float, vy: float, wz: float) -> None:
        """Command a base twist: vx, vy [m/s] in the base frame, wz [rad/s]. Held until changed."""
        ...

    def joint_names(self, group: JointGroup) -> tuple[str, ...]: ...

    def joint_positions(self, group: JointGroup) -> FloatArray: ...

    def joint_velocities(self, group: JointGroup) -> FloatArray: ...

    def set_joint_targets(self, group: JointGroup, positions: FloatArray) -> None:
        """Position targets for a group; reached smoothly over the next :meth:`step`."""
        ...

    def set_gripper_effort_limit(self, group: JointGroup, effort: float) -> None:
        """Cap the finger drive force of a gripper group [N·m]."""
        ...

    def gripper_in_contact(self, group: JointGroup) -> bool:
        """Whether the gripper's finger pads touch something (its fingertip pressure sensors)."""
        ...

    def step(self, dt: float) -> None:
        """Advance the world by ``dt`` [s], tracking the current targets."""
        ...

    def capture_head(self) -> CameraFrame | None:
        """Render the head RGB-D camera now; None when the camera gave no frame (a real
        driver drops frames: the caller keeps what it had and tries again later)."""
        ...

    @property
    def kinematics(self) -> ArmKinematics: ...


def arms_floor_points(kinematics: ArmKinematics, arm_q: dict[JointGroup, FloatArray], torso: float) -> FloatArray:
    """The xy [m] (N, 2), base frame, of every vertex of the arms' collision hulls at the
    joint positions ``arm_q`` (per arm group) and ``torso`` [m]: the arms' shadow on the
    floor. Holding a wide object, the elbows stand out beside the base and the object."""
    out = []
    for group, q in arm_q.items():
        poses = kinematics.link_poses(group, np.asarray(q, dtype=float), torso)
        for link, hulls in kinematics.link_hulls(group).items():
            pose = poses.get(link)
            if pose is None:
                continue
            for vertices in hulls:
                v = np.asarray(vertices, dtype=float)
                out.append(v @ pose[:3, :3].T[:, :2] + pose[:2, 3])
    return np.vstack(out) if out else np.zeros((0, 2))
