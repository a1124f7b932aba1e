"""Build a scenario in SAPIEN: floor with holes over closed pits, spills, walls, furniture,
loose objects, lighting, the PR2 and its cameras.

Build once (:class:`SapienWorld`), reset per episode (:meth:`SapienWorld.reset`). The
ground-truth accessors at the bottom (object poses, support, the base's height and tilt)
are for scoring a run and for tests; the executive never sees them (it gets
:class:`sim_sapien.robot.SapienRobot`).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import sapien

from bt_envtool.errors import RenderingUnavailable
from bt_envtool.faults import FaultSpec
from bt_envtool.geometry import FloatArray, Pose2D, counter_clockwise
from bt_envtool.robot_model import SENSOR_NOISE_MODELS, SensorNoise
from bt_envtool.scenario import Scenario, SceneObject
from sim_sapien.camera import CameraConfig, HeadCamera, ThirdPersonCamera
from sim_sapien.faults import FaultScheduler
from sim_sapien.floor import floor_pieces, prism_mesh
from sim_sapien.kinect_noise import KinectNoiseModel, KinectSensor
from sim_sapien.pr2 import PR2, PR2Config
from sim_sapien.support import BaseAttitude, SupportState, base_attitude, check_support

_log = logging.getLogger(__name__)

RGB = tuple[float, float, float]


@dataclass(frozen=True)
class WorldConfig:
    """Simulation and appearance settings.

    Physical materials: floor and walls have friction 0.9 (static and dynamic) and no
    restitution; spills and objects use the scenario's friction. Appearance: a light
    grey floor, off-white walls, dark pits (so a hole reads as a dark region). The head
    camera's depth is a Kinect's (``sensor_noise="kinect"``, seeded by the world's seed)
    or exact (``"none"``).
    """

    timestep: float = 1.0 / 240.0
    floor_thickness: float = 0.10
    floor_friction: float = 0.9
    pit_wall_thickness: float = 0.05
    # Solver iterations (position, velocity) of loose objects; PhysX solves a contact island
    # with its members' largest counts. A 2.5 kg board under the 140 kg robot's wheels needs
    # them: at PhysX's 10 / 1 the solver let a wheel at the board's edge shove the board
    # (10-28 cm at 0.05-0.1 m/s, the wheels never climbing); at 20 / 4 it moved < 0.4 cm.
    object_solver_iterations: tuple[int, int] = (20, 4)
    floor_color: RGB = (0.62, 0.62, 0.60)
    wall_color: RGB = (0.85, 0.84, 0.80)
    furniture_color: RGB = (0.40, 0.33, 0.28)
    pit_color: RGB = (0.04, 0.04, 0.045)
    ambient_light: RGB = (0.35, 0.35, 0.35)
    head_camera: CameraConfig = field(default_factory=CameraConfig)
    sensor_noise: SensorNoise = "kinect"  # the head camera's depth noise (robot_model.SENSOR_NOISE_MODELS)
    third_person_size: tuple[int, int] = (960, 640)
    pr2: PR2Config = field(default_factory=PR2Config)


def cuda_render_device() -> sapien.Device | None:
    """A CUDA GPU SAPIEN can render on, or None (then SAPIEN picks its Vulkan device: on the
    CPU-only machines, lavapipe)."""
    try:
        device = sapien.Device("cuda")
    except RuntimeError:  # "failed to find device": no CUDA GPU that Vulkan sees
        return None
    return device if device.can_render() else None


def create_scene(timestep: float) -> sapien.Scene:
    """A SAPIEN scene (PhysX on the CPU; rendering on a CUDA GPU when there is one, see
    :func:`cuda_render_device`), or :class:`RenderingUnavailable` with a useful message."""
    try:
        device = cuda_render_device()
        render = sapien.render.RenderSystem(device) if device is not None else sapien.render.RenderSystem()
        scene = sapien.Scene([sapien.physx.PhysxCpuSystem(), render])
    except RuntimeError as exc:
        if "rendering device" in str(exc) or "Vulkan" in str(exc) or "vk" in str(exc).lower():
            raise RenderingUnavailable(
                "SAPIEN found no usable Vulkan device: the software driver Mesa lavapipe >= 24.3 "
                "(Debian package mesa-vulkan-drivers, from bookworm-backports on Debian 12) is missing; "
                "run scripts/setup.sh (or `make test`), which installs it"
            ) from exc
        raise
    scene.set_timestep(timestep)
    _log.info("SAPIEN renders on %s", render_device_name(scene))
    return scene


def render_device_name(scene: sapien.Scene) -> str:
    """The device ``scene`` renders on, e.g. ``"llvmpipe (LLVM 15.0.6, 256 bits)"`` (CPU) or
    ``"cuda:0 NVIDIA H100 80GB HBM3"``."""
    device = scene.render_system.device
    return f"cuda:{device.cuda_id} {device.name}" if device.is_cuda() else str(device.name)


def _render_material(color: RGB, roughness: float = 0.8) -> sapien.render.RenderMaterial:
    return sapien.render.RenderMaterial(base_color=[*color, 1.0], roughness=roughness, metallic=0.0)


def _yaw_quat(yaw: float) -> list[float]:
    return [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]


class SapienWorld:
    """A scenario built in SAPIEN, with the PR2 standing in it. ``seed`` (default: the
    scenario's) seeds what the world does at random: the sensor's noise and the faults.
    ``faults`` (default: the scenario's) are injected by :attr:`faults`
    (:class:`~sim_sapien.faults.FaultScheduler`), unannounced."""

    def __init__(
        self,
        scenario: Scenario,
        config: WorldConfig | None = None,
        seed: int | None = None,
        faults: Sequence[FaultSpec] | None = None,
    ) -> None:
        self.scenario = scenario
        self.config = config or WorldConfig()
        self.seed = scenario.seed if seed is None else int(seed)
        if self.config.sensor_noise not in SENSOR_NOISE_MODELS:
            raise ValueError(f"sensor_noise must be one of {SENSOR_NOISE_MODELS}, got {self.config.sensor_noise!r}")
        self.scene = create_scene(self.config.timestep)
        self.scene.set_ambient_light(list(self.config.ambient_light))
        self._floor_material = self.scene.create_physical_material(
            self.config.floor_friction, self.config.floor_friction, 0.0
        )
        self.objects: dict[str, sapien.Entity] = {}
        self._build_lights()
        self._build_floor()
        self._build_walls_and_furniture()
        self._build_objects()
        self.pr2 = PR2(self.scene, self.config.pr2)
        self.sensor = (
            KinectSensor(self.seed, KinectNoiseModel(max_range=self.config.head_camera.far))
            if self.config.sensor_noise == "kinect"
            else None
        )
        self.head_camera = HeadCamera(self.pr2.links["head_plate_frame"].entity, self.config.head_camera, self.sensor)
        self.third_person = ThirdPersonCamera(self.scene, scenario.map.size, self.config.third_person_size)
        specs = scenario.faults if faults is None else tuple(faults)
        self.faults = FaultScheduler(specs, self.seed, scenario, self.scene, self.pr2, self.objects)
        self._base_command = (0.0, 0.0, 0.0)
        self._drive_blocked = False
        self.physics_steps = 0
        self.reset()

    # --- building -------------------------------------------------------------------
    def _build_lights(self) -> None:
        sx, sy = self.scenario.map.size
        self.scene.add_directional_light([0.3, 0.4, -1.0], [1.6, 1.55, 1.45], shadow=False)
        self.scene.add_directional_light([-0.5, -0.2, -0.6], [0.4, 0.4, 0.45], shadow=False)
        for x in np.linspace(sx / 4, 3 * sx / 4, 2):
            self.scene.add_point_light([float(x), sy / 2, self.scenario.map.wall_height + 1.0], [3.0, 3.0, 2.8])

    def _add_static_prism(
        self, name: str, polygon: FloatArray, z0: float, z1: float, color: RGB, material: sapien.physx.PhysxMaterial
    ) -> sapien.Entity:
        verts, tris, normals = prism_mesh(counter_clockwise(polygon), z0, z1)
        entity = sapien.Entity()
        entity.name = name
        body = sapien.physx.PhysxRigidStaticComponent()
        unique = np.unique(np.round(verts, 9), axis=0).astype(np.float32)
        body.attach(sapien.physx.PhysxCollisionShapeConvexMesh(unique, np.ones(3, dtype=np.float32), material))
        render = sapien.render.RenderBodyComponent()
        uvs = np.zeros((len(verts), 2), dtype=np.float32)
        render.attach(
            sapien.render.RenderShapeTriangleMesh(
                verts.astype(np.float32), tris, normals.astype(np.float32), uvs, _render_material(color)
            )
        )
        entity.add_component(body)
        entity.add_component(render)
        self.scene.add_entity(entity)
        return entity

    def _build_floor(self) -> None:
        m, unk, c = self.scenario.map, self.scenario.unknown, self.config
        cutouts = [h.polygon for h in unk.holes] + [s.polygon for s in unk.spills]
        for i, piece in enumerate(floor_pieces(m.size, cutouts)):
            self._add_static_prism(f"floor_{i}", piece, -c.floor_thickness, 0.0, c.floor_color, self._floor_material)
        for i, spill in enumerate(unk.spills):
            mat = self.scene.create_physical_material(spill.friction, spill.friction, 0.0)
            self._add_static_prism(f"spill_{i}", np.asarray(spill.polygon), -c.floor_thickness, 0.0, spill.color, mat)
        for i, hole in enumerate(unk.holes):
            self._build_pit(i, counter_clockwise(np.asarray(hole.polygon, dtype=float)), hole.depth)

    def _build_pit(self, index: int, polygon: FloatArray, depth: float) -> None:
        """A closed pit under a hole: a dark bottom and dark side walls exactly on its edges."""
        c, t = self.config, self.config.pit_wall_thickness
        self._add_static_prism(f"pit_{index}_bottom", polygon, -depth - t, -depth, c.pit_color, self._floor_material)
        for k in range(len(polygon)):
            a, b = polygon[k], polygon[(k + 1) % len(polygon)]
            e = (b - a) / np.linalg.norm(b - a)
            out = np.array([e[1], -e[0]])  # outward normal of a CCW polygon
            a2, b2 = a - e * t, b + e * t
            quad = np.array([a2, b2, b2 + out * t, a2 + out * t])
            # Tops 1 mm under the floor: coplanar faces would flicker through it as dark stripes.
            self._add_static_prism(f"pit_{index}_wall_{k}", quad, -depth - t, -0.001, c.pit_color, self._floor_material)

    def _add_static_box(self, name: str, center: list[float], half: list[float], yaw: float, color: RGB) -> None:
        builder = self.scene.create_actor_builder()
        builder.add_box_collision(half_size=half, material=self._floor_material)
        builder.add_box_visual(half_size=half, material=_render_material(color))
        builder.set_initial_pose(sapien.Pose(center, _yaw_quat(yaw)))
        builder.build_static(name=name)

    def _build_walls_and_furniture(self) -> None:
        m = self.scenario.map
        for i, wall in enumerate(m.walls):
            (x0, y0), (x1, y1) = wall.start, wall.end
            length = math.hypot(x1 - x0, y1 - y0)
            yaw = math.atan2(y1 - y0, x1 - x0)
            # The same rectangle the map rasterises (length x thickness, no end caps).
            half = [0.5 * length, 0.5 * wall.thickness, 0.5 * m.wall_height]
            self._add_static_box(
                f"wall_{i}", [0.5 * (x0 + x1), 0.5 * (y0 + y1), 0.5 * m.wall_height], half, yaw, self.config.wall_color
            )
        for i, box in enumerate(m.boxes):
            sx, sy, sz = box.size
            self._add_static_box(
                f"map_box_{i}",
                [box.center[0], box.center[1], 0.5 * sz],
                [sx / 2, sy / 2, sz / 2],
                box.yaw,
                self.config.furniture_color,
            )

    def _build_objects(self) -> None:
        for obj in self.scenario.unknown.objects:
            self.objects[obj.name] = self._build_object(obj)

    def _build_object(self, obj: SceneObject) -> sapien.Entity:
        sx, sy, sz = obj.size
        half = [sx / 2, sy / 2, sz / 2]
        material = self.scene.create_physical_material(obj.friction, obj.friction, 0.0)
        builder = self.scene.create_actor_builder()
        builder.add_box_collision(half_size=half, material=material, density=obj.mass / (sx * sy * sz))
        builder.add_box_visual(half_size=half, material=_render_material(obj.color, roughness=0.7))
        builder.set_initial_pose(self._object_start_pose(obj))
        if obj.static:
            return builder.build_static(name=obj.name)
        entity = builder.build(name=obj.name)
        # Resting bodies fall asleep and then report no contacts; the grippers' touch
        # sensing (fingertip pressure sensors on the real PR2) needs them, so never sleep.
        body = entity.find_component_by_type(sapien.physx.PhysxRigidDynamicComponent)
        body.set_sleep_threshold(0.0)
        body.set_solver_position_iterations(self.config.object_solver_iterations[0])
        body.set_solver_velocity_iterations(self.config.object_solver_iterations[1])
        return entity

    @staticmethod
    def _object_start_pose(obj: SceneObject) -> sapien.Pose:
        x, y, z, yaw = obj.pose
        return sapien.Pose([x, y, z + obj.size[2] / 2], _yaw_quat(yaw))

    # --- episode --------------------------------------------------------------------
    def reset(self, settle_s: float = 0.5) -> None:
        """Put the robot and the loose objects at their start, then let physics settle."""
        r = self.scenario.robot
        self.pr2.reset(Pose2D(r.x, r.y, r.yaw), torso=r.torso)
        for obj in self.scenario.unknown.objects:
            if obj.static:
                continue
            entity = self.objects[obj.name]
            entity.set_pose(self._object_start_pose(obj))
            body = entity.find_component_by_type(sapien.physx.PhysxRigidDynamicComponent)
            body.set_linear_velocity([0.0, 0.0, 0.0])
            body.set_angular_velocity([0.0, 0.0, 0.0])
        self.time = 0.0
        self.physics_steps = 0
        if self.sensor is not None:
            self.sensor.reset()
        self.faults.reset()
        self._base_command, self._drive_blocked = (0.0, 0.0, 0.0), False
        if settle_s > 0:
            self.step(settle_s)
        self.faults.reset()  # the settling is not part of the episode
        self.time = 0.0

    def drive_base(self, vx: float, vy: float, wz: float) -> None:
        """Command the base's drive (vx, vy [m/s] in the base frame, wz [rad/s]), held until
        changed; while a fault blocks the drive the command waits and applies after."""
        self._base_command = (float(vx), float(vy), float(wz))
        if not self._drive_blocked:
            self.pr2.set_base_twist(*self._base_command)

    def step(self, duration: float) -> None:
        """Advance physics by ``duration`` [s] with the robot's controllers running (and
        the faults acting: :meth:`FaultScheduler.update` sees the world before the step)."""
        self.faults.update(self.time)
        blocked = self.faults.drive_blocked(self.time)
        if blocked:
            self.pr2.set_base_twist(0.0, 0.0, 0.0)
        elif self._drive_blocked:
            self.pr2.set_base_twist(*self._base_command)
        self._drive_blocked = blocked
        n = self.pr2.step_control(duration, self.config.timestep)
        self.physics_steps += n
        self.time += n * self.config.timestep

    # --- ground truth: scoring and tests only -----------------------------------------
    def object_pose(self, name: str) -> FloatArray:
        """The true 4x4 pose of a scenario object's centre (scoring only)."""
        return np.asarray(self.objects[name].pose.to_transformation_matrix(), dtype=float)

    def support(self) -> SupportState:
        """Whether a caster ray-cast finds ground under the robot (the fall check's second opinion)."""
        return check_support(self.scene, self.pr2)

    def base_attitude(self) -> BaseAttitude:
        """The base's true height and tilt; its :meth:`~BaseAttitude.fall` is the fall check."""
        return base_attitude(self.pr2)

    def render_third_person(self) -> np.ndarray:
        self.scene.update_render()
        return self.third_person.capture_rgb()
