"""Cameras: the PR2's Kinect-like head RGB-D camera and a third-person camera for pictures."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import sapien

from bt_envtool.geometry import FloatArray, Pose2D
from bt_envtool.robot import CameraFrame, CameraIntrinsics
from bt_envtool.robot_model import HEAD_CAMERA_FOVX, HEAD_CAMERA_HEIGHT, HEAD_CAMERA_WIDTH
from sim_sapien.kinect_noise import KinectSensor, world_points

# OpenGL camera frame (x right, y up, looking along -z) -> optical frame (x right, y down, z forward).
_GL_TO_OPTICAL = np.diag([1.0, -1.0, -1.0, 1.0])


@dataclass(frozen=True)
class CameraConfig:
    """A Kinect-like head camera, mounted on ``mount_link`` looking along its +x."""

    width: int = HEAD_CAMERA_WIDTH
    height: int = HEAD_CAMERA_HEIGHT
    fovx: float = HEAD_CAMERA_FOVX  # [rad]
    near: float = 0.1  # [m]
    far: float = 6.0  # [m] farthest depth return; beyond it there is none
    mount_link: str = "head_plate_frame"
    mount_offset: tuple[float, float, float] = (0.0, 0.0, 0.05)  # [m] in the mount link


class HeadCamera:
    """The head RGB-D camera: colour, depth and a world point cloud, with intrinsics.

    With a ``sensor`` (:class:`~sim_sapien.kinect_noise.KinectSensor`) the rendered depth
    and colour get its noise, and the world points are recomputed from the noisy depth;
    without one they are the renderer's, exact.
    """

    def __init__(self, mount: sapien.Entity, config: CameraConfig, sensor: KinectSensor | None = None) -> None:
        self.config = config
        self.sensor = sensor
        self.component = sapien.render.RenderCameraComponent(config.width, config.height)
        self.component.set_fovx(config.fovx, compute_y=True)
        self.component.near = config.near
        self.component.far = config.far
        self.component.local_pose = sapien.Pose(list(config.mount_offset))
        mount.add_component(self.component)
        k = self.component.get_intrinsic_matrix()
        self.intrinsics = CameraIntrinsics(
            config.width,
            config.height,
            float(k[0, 0]),
            float(k[1, 1]),
            float(k[0, 2]),
            float(k[1, 2]),
            config.near,
            config.far,
        )

    def capture(
        self, scene: sapien.Scene, stamp: float, base_pose: Pose2D, base_tilt: tuple[float, float] = (0.0, 0.0)
    ) -> CameraFrame:
        """Render now (the caller has stepped physics) and read colour + geometry back;
        ``base_tilt`` is the base IMU's roll and pitch [rad], passed on in the frame."""
        scene.update_render()
        cam = self.component
        cam.take_picture()
        color = cam.get_picture("Color")
        position = cam.get_picture("Position")
        model = np.asarray(cam.get_model_matrix(), dtype=float)
        valid = position[..., 3] < 1.0
        depth = np.where(valid, -position[..., 2], 0.0).astype(np.float32)
        too_far = depth > self.config.far
        valid &= ~too_far
        depth[too_far] = 0.0
        pts = position[..., :3] @ model[:3, :3].T.astype(np.float32) + model[:3, 3].astype(np.float32)
        pts[~valid] = np.nan
        rgb = np.clip(color[..., :3] * 255.0 + 0.5, 0, 255).astype(np.uint8)
        camera_to_world = model @ _GL_TO_OPTICAL
        if self.sensor is not None:
            depth, rgb = self.sensor.corrupt(depth, rgb, self.intrinsics)
            pts = world_points(depth, self.intrinsics, camera_to_world)
        return CameraFrame(
            stamp=stamp,
            rgb=rgb,
            depth=depth,
            points_world=pts.astype(np.float32),
            intrinsics=self.intrinsics,
            camera_to_world=camera_to_world,
            base_pose=base_pose,
            base_tilt=base_tilt,
        )


class ThirdPersonCamera:
    """A fixed camera high above a corner of the map, for pictures and videos."""

    def __init__(self, scene: sapien.Scene, map_size: tuple[float, float], size: tuple[int, int]) -> None:
        sx, sy = map_size
        self.entity = sapien.Entity()
        self.entity.name = "third_person_camera"
        self.component = sapien.render.RenderCameraComponent(size[0], size[1])
        self.component.set_fovy(math.radians(50.0), compute_x=True)
        self.component.near, self.component.far = 0.1, 60.0
        self.entity.add_component(self.component)
        scene.add_entity(self.entity)
        eye = np.array([sx * 0.5, -0.55 * sy, 0.95 * max(sx, sy)])
        self.look_at(eye, np.array([sx * 0.5, sy * 0.45, 0.0]))

    def look_at(self, eye: FloatArray, target: FloatArray) -> None:
        forward = (target - eye) / np.linalg.norm(target - eye)
        left = np.cross([0.0, 0.0, 1.0], forward)
        left /= np.linalg.norm(left)
        up = np.cross(forward, left)
        mat = np.eye(4)
        mat[:3, 0], mat[:3, 1], mat[:3, 2], mat[:3, 3] = forward, left, up, eye
        self.entity.set_pose(sapien.Pose(mat))

    def capture_rgb(self) -> np.ndarray:
        self.component.take_picture()
        color = self.component.get_picture("Color")
        return np.clip(color[..., :3] * 255.0 + 0.5, 0, 255).astype(np.uint8)
