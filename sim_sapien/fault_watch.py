"""What the world observes to decide when a fault happens: a snapshot of its physical state
(the base, the loose objects, the grippers), and the situations read from it (a load
carried, a load put down near an obstruction, the base docking at an object, the base
driving). Nothing here reads the robot's blackboard or plan: the world only sees physics.

Units: metres, seconds, radians.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import sapien

from bt_envtool.geometry import FloatArray, Pose2D
from bt_envtool.robot import GRIPPERS
from bt_envtool.scenario import Scenario, SceneObject
from sim_sapien.pr2 import GROUP_JOINTS, PR2

LIFTED_Z = 0.05  # [m] a body whose bottom is this far above the floor is off it
MOVING = 0.05  # [m/s] or [rad/s]: slower is standing still
OPEN_GRIPPER = 0.3  # [rad] finger joint angle above which a gripper holds nothing


@dataclass(frozen=True)
class BodyState:
    """A loose object now: centre [m], rotation (3x3), linear velocity [m/s], extents [m]."""

    name: str
    center: FloatArray
    rotation: FloatArray
    velocity: FloatArray
    size: tuple[float, float, float]

    @property
    def bottom_z(self) -> float:
        """Height [m] of its lowest corner."""
        half = 0.5 * np.asarray(self.size)
        return float(self.center[2] - np.abs(self.rotation[2, :]) @ half)

    @property
    def speed_xy(self) -> float:
        return float(math.hypot(self.velocity[0], self.velocity[1]))

    def far_end(self, from_xy: FloatArray) -> FloatArray:
        """The centre of its vertical face farthest from ``from_xy`` (world, (3,)) [m]."""
        faces = []
        for axis in (0, 1):
            for sign in (-1.0, 1.0):
                faces.append(self.center + sign * 0.5 * self.size[axis] * self.rotation[:, axis])
        return max(faces, key=lambda p: float(math.dist(p[:2], from_xy)))


@dataclass(frozen=True)
class WorldSnapshot:
    """The world's physical state at ``time`` [s]."""

    time: float
    base: Pose2D
    base_velocity: FloatArray  # world frame: vx, vy [m/s], wz [rad/s]
    bodies: tuple[BodyState, ...]
    grippers_open: bool

    @property
    def base_speed(self) -> float:
        return float(math.hypot(self.base_velocity[0], self.base_velocity[1]))

    @property
    def base_moving(self) -> bool:
        return self.base_speed > MOVING or abs(float(self.base_velocity[2])) > 2 * MOVING

    def carried(self) -> BodyState | None:
        """A body off the floor moving while the base moves, near it: the load being carried."""
        if not self.base_moving:
            return None
        for body in self.bodies:
            near = math.dist(body.center[:2], self.base.xy) < 1.6
            if near and body.bottom_z > LIFTED_Z and body.speed_xy > MOVING:
                return body
        return None


class WorldObserver:
    """Takes :class:`WorldSnapshot` s of a built world (ground truth, for the world's own use)."""

    def __init__(self, scenario: Scenario, pr2: PR2, objects: dict[str, sapien.Entity]) -> None:
        self._pr2 = pr2
        self._loose: list[tuple[SceneObject, sapien.physx.PhysxRigidDynamicComponent]] = [
            (o, objects[o.name].find_component_by_type(sapien.physx.PhysxRigidDynamicComponent))
            for o in scenario.unknown.objects
            if not o.static
        ]
        self._fingers = [GROUP_JOINTS[g][0] for g in GRIPPERS]

    def snapshot(self, time: float) -> WorldSnapshot:
        pose = self._pr2.base_pose()
        vx, vy, wz = self._pr2.base_velocity_body()
        c, s = math.cos(pose.yaw), math.sin(pose.yaw)
        bodies = []
        for obj, body in self._loose:
            matrix = np.asarray(body.entity_pose.to_transformation_matrix(), dtype=float)
            velocity = np.asarray(body.get_linear_velocity(), dtype=float)
            bodies.append(BodyState(obj.name, matrix[:3, 3], matrix[:3, :3], velocity, obj.size))
        fingers = self._pr2.positions(tuple(self._fingers))
        return WorldSnapshot(
            time=time,
            base=pose,
            base_velocity=np.array([c * vx - s * vy, s * vx + c * vy, wz]),
            bodies=tuple(bodies),
            grippers_open=bool(np.all(fingers > OPEN_GRIPPER)),
        )

    def body(self, name: str) -> sapien.physx.PhysxRigidDynamicComponent:
        return next(b for o, b in self._loose if o.name == name)


def obstruction_polygons(scenario: Scenario) -> list[FloatArray]:
    """The holes' and spills' polygons (world, (N, 2)) [m]."""
    unknown = scenario.unknown
    return [np.asarray(h.polygon, dtype=float) for h in unknown.holes] + [
        np.asarray(s.polygon, dtype=float) for s in unknown.spills
    ]
