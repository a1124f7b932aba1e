"""Cameras: the PR2's Kinect-like head RGB-D camera and a third-person camera for pictures.

The shader is chosen per camera (the ``shader_dir`` of
:class:`sapien.render.RenderCameraComponent`; ``sapien.render.set_camera_shader_dir`` only
sets the default for cameras created after it, for all of them). The head camera renders
with SAPIEN's ``minimal`` shader: one forward pass that lights the scene with the same
light functions as the ``default`` deferred one (no shadow pass: no light here casts
shadows) and writes colour and the camera-frame position in integer millimetres, read
back as RGBA8 and int16 (a quarter and a half of the 32-bit buffers' bytes). Its frames mean
the same as the default shader's: :meth:`HeadCamera.capture` converts them (the position
to metres at the centre of its 1 mm bin, so within 0.5 mm of the exact one; the empty
background to the default's colour, the ambient light). ``tests/sim/test_head_camera.py``
compares the two on the same frames. The third-person camera keeps the ``default`` shader.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
import sapien
from numpy.typing import NDArray

from bt_envtool.geometry import FloatArray, Pose2D
from bt_envtool.robot import CameraFrame, CameraIntrinsics
from bt_envtool.robot_model import HEAD_CAMERA_FOVX, HEAD_CAMERA_HEIGHT, HEAD_CAMERA_WIDTH
from sim_sapien.kinect_noise import KinectSensor, world_points

# OpenGL camera frame (x right, y up, looking along -z) -> optical frame (x right, y down, z forward).
_GL_TO_OPTICAL = np.diag([1.0, -1.0, -1.0, 1.0])

CameraShader = Literal["default", "minimal"]
CAMERA_SHADERS: tuple[CameraShader, ...] = ("default", "minimal")

# SAPIEN's formats of the pictures it reads back (a process-wide table it consults when a
# camera is created): its defaults, and the head camera's compact ones under ``minimal``.
_DEFAULT_FORMATS = {"Color": "R32G32B32A32Sfloat", "PositionSegmentation": "R32G32B32A32Sint"}
_MINIMAL_FORMATS = {"Color": "R8G8B8A8Unorm", "PositionSegmentation": "R16G16B16A16Sint"}
_INT16_MM_LIMIT = 32.0  # [m] a camera-frame coordinate int16 millimetres can hold, with a margin
_MM = np.float32(0.001)  # [m]


def shader_dir(name: CameraShader) -> str:
    """The directory of SAPIEN's bundled camera shader ``name``."""
    return str(Path(sapien.__file__).parent / "vulkan_shader" / name)


@contextmanager
def _picture_formats(formats: dict[str, str]) -> Iterator[None]:
    """SAPIEN's picture formats set to ``formats`` for the cameras created inside, then its defaults again."""
    for name, fmt in formats.items():
        sapien.render.set_picture_format(name, fmt)
    try:
        yield
    finally:
        for name in formats:
            sapien.render.set_picture_format(name, _DEFAULT_FORMATS[name])


def background_rgb(ambient: FloatArray) -> NDArray[np.uint8]:
    """The colour [0-255] the ``default`` shader gives a pixel where nothing was hit: the
    ambient light (linear, 0-1) gamma-encoded (SAPIEN's default environment)."""
    encoded = np.clip(np.asarray(ambient, dtype=np.float32), 0.0, 1.0) ** np.float32(1 / 2.2)
    return np.asarray(np.clip(encoded * 255.0 + 0.5, 0, 255), dtype=np.uint8)


@dataclass(frozen=True)
class CameraConfig:
    """A Kinect-like head camera, mounted on ``mount_link`` looking along its +x.

    ``shader``: ``"minimal"`` (the default: a 640x480 head frame in 0.55-0.65 of the time
    the ``default`` shader takes on lavapipe, ``benchmarks/sim_speed.py``) or SAPIEN's
    ``"default"``; both give the same frames to within 0.5 mm of depth and one colour level.
    """

    width: int = HEAD_CAMERA_WIDTH
    height: int = HEAD_CAMERA_HEIGHT
    fovx: float = HEAD_CAMERA_FOVX  # [rad]
    near: float = 0.1  # [m]
    far: float = 6.0  # [m] farthest depth return; beyond it there is none
    mount_link: str = "head_plate_frame"
    mount_offset: tuple[float, float, float] = (0.0, 0.0, 0.05)  # [m] in the mount link
    shader: CameraShader = "minimal"


@dataclass(frozen=True)
class _Geometry:
    """One frame's rendered geometry, GL camera frame: ``hit`` where a surface was drawn,
    ``depth`` [m] (0 off ``hit``), and the camera-frame points [m] when asked for."""

    hit: NDArray[np.bool_]
    depth: NDArray[np.float32]
    points: NDArray[np.float32] | None


class HeadCamera:
    """The head RGB-D camera: colour, depth and a world point cloud, with intrinsics.

    With a ``sensor`` (:class:`~sim_sapien.kinect_noise.KinectSensor`) the rendered depth
    and colour get its noise, and the world points are recomputed from the noisy depth;
    without one they are the renderer's (exact with ``default``, within 0.5 mm with
    ``minimal``).
    """

    def __init__(self, mount: sapien.Entity, config: CameraConfig, sensor: KinectSensor | None = None) -> None:
        if config.shader not in CAMERA_SHADERS:
            raise ValueError(f"shader must be one of {CAMERA_SHADERS}, got {config.shader!r}")
        self.config = config
        self.sensor = sensor
        formats = dict(_MINIMAL_FORMATS) if config.shader == "minimal" else {}
        reach = config.far * max(1.0, math.tan(config.fovx / 2) * max(1.0, config.height / config.width))
        if reach >= _INT16_MM_LIMIT:
            formats.pop("PositionSegmentation", None)  # int16 millimetres would overflow: keep int32
        with _picture_formats(formats):
            self.component = sapien.render.RenderCameraComponent(config.width, config.height, shader_dir(config.shader))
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
        cam.take_picture()  # queues the frame; the first get_picture waits for it
        need_points = self.sensor is None  # with a sensor, the points come from its noisy depth
        if self.config.shader == "minimal":
            rgb = np.asarray(cam.get_picture("Color"))[..., :3]
            geometry = _minimal_geometry(cam.get_picture("PositionSegmentation"), need_points)
            rgb = np.where(geometry.hit[..., None], rgb, background_rgb(scene.ambient_light))
        else:
            color = cam.get_picture("Color")
            geometry = _default_geometry(cam.get_picture("Position"), need_points)
            rgb = np.asarray(np.clip(color[..., :3] * 255.0 + 0.5, 0, 255), dtype=np.uint8)
        depth = geometry.depth
        too_far = depth > self.config.far
        valid = geometry.hit & ~too_far
        depth[too_far] = 0.0
        model = np.asarray(cam.get_model_matrix(), dtype=float)
        camera_to_world = model @ _GL_TO_OPTICAL
        if self.sensor is not None:
            depth, rgb = self.sensor.corrupt(depth, rgb, self.intrinsics)
            pts = world_points(depth, self.intrinsics, camera_to_world)
        else:
            assert geometry.points is not None
            pts = geometry.points @ model[:3, :3].T.astype(np.float32) + model[:3, 3].astype(np.float32)
            pts[~valid] = np.nan
        return CameraFrame(
            stamp=stamp,
            rgb=rgb,
            depth=depth,
            points_world=pts.astype(np.float32, copy=False),
            intrinsics=self.intrinsics,
            camera_to_world=camera_to_world,
            base_pose=base_pose,
            base_tilt=base_tilt,
        )


def _default_geometry(position: NDArray[np.float32], need_points: bool) -> _Geometry:
    """The ``default`` shader's ``Position`` (HxWx4 float32: GL camera-frame point [m] and
    the depth-buffer value, 1 where nothing was drawn)."""
    hit = position[..., 3] < 1.0
    depth = np.where(hit, -position[..., 2], 0.0).astype(np.float32)
    return _Geometry(hit, depth, position[..., :3] if need_points else None)


def _minimal_geometry(position_mm: NDArray[np.integer], need_points: bool) -> _Geometry:
    """The ``minimal`` shader's ``PositionSegmentation`` (HxWx4 integers: GL camera-frame
    point in millimetres, truncated towards 0, all 0 where nothing was drawn; segmentation).
    Each coordinate goes to the centre of its 1 mm bin: within 0.5 mm of the exact one."""
    z = position_mm[..., 2]
    hit = z < 0  # a drawn surface lies at least ``near`` in front (z < 0 in the GL frame)
    depth = (np.float32(0.5) - z.astype(np.float32)) * _MM
    depth[~hit] = 0.0
    points = None
    if need_points:
        mm = position_mm[..., :3].astype(np.float32)
        points = np.asarray((mm + np.float32(0.5) * np.sign(mm)) * _MM, dtype=np.float32)
    return _Geometry(hit, depth, points)


class ThirdPersonCamera:
    """A fixed camera high above a corner of the map, for pictures and videos (SAPIEN's
    ``default`` shader, whatever the process-wide default is)."""

    def __init__(self, scene: sapien.Scene, map_size: tuple[float, float], size: tuple[int, int]) -> None:
        sx, sy = map_size
        self.entity = sapien.Entity()
        self.entity.name = "third_person_camera"
        self.component = sapien.render.RenderCameraComponent(size[0], size[1], shader_dir("default"))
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
