"""A fake robot for behaviour tests: a kinematic holonomic base, joints that reach their
targets at a bounded speed, and scripted head frames. It implements
:class:`bt_envtool.robot.Robot`; the kinematic model is not available."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import py_trees
from py_trees.behaviour import Behaviour
from py_trees.common import Status

from bt_envtool.behaviours import keys
from bt_envtool.geometry import FloatArray, Pose2D, wrap_angle
from bt_envtool.robot import ArmKinematics, CameraFrame, JointGroup
from bt_envtool.scenario import StaticMap, Wall
from bt_envtool.services import Services, create_services

_JOINTS = {
    JointGroup.TORSO: ("torso_lift_joint",),
    JointGroup.HEAD: ("head_pan_joint", "head_tilt_joint"),
    JointGroup.LEFT_ARM: tuple(f"l_{i}" for i in range(7)),
    JointGroup.RIGHT_ARM: tuple(f"r_{i}" for i in range(7)),
    JointGroup.LEFT_GRIPPER: ("l_gripper",),
    JointGroup.RIGHT_GRIPPER: ("r_gripper",),
}

FrameSource = Callable[["FakeRobot"], CameraFrame | None]  # None: the frame is lost


class FakeRobot:
    """Integrates the commanded twist exactly; joints move at ``joint_speed`` [rad/s]."""

    def __init__(self, pose: Pose2D | None = None, frames: FrameSource | None = None, joint_speed: float = 4.0) -> None:
        self._pose = pose or Pose2D(1.0, 1.0, 0.0)
        self._twist = np.zeros(3)
        self._time = 0.0
        self._q = {g: np.zeros(len(n)) for g, n in _JOINTS.items()}
        self._q[JointGroup.HEAD] = np.array([0.0, 0.75])
        self._targets = {g: q.copy() for g, q in self._q.items()}
        self._frames = frames
        self.joint_speed = joint_speed
        self.captures = 0
        self.twists: list[tuple[float, float, float]] = []

    @property
    def time(self) -> float:
        return self._time

    def base_pose(self) -> Pose2D:
        return self._pose

    def base_velocity(self) -> FloatArray:
        return self._twist.copy()

    def set_base_velocity(self, vx: float, vy: float, wz: float) -> None:
        self._twist = np.array([vx, vy, wz], dtype=float)
        self.twists.append((vx, vy, wz))

    def joint_names(self, group: JointGroup) -> tuple[str, ...]:
        return _JOINTS[group]

    def joint_positions(self, group: JointGroup) -> FloatArray:
        return self._q[group].copy()

    def joint_velocities(self, group: JointGroup) -> FloatArray:
        return np.zeros(len(_JOINTS[group]))

    def set_joint_targets(self, group: JointGroup, positions: FloatArray) -> None:
        self._targets[group] = np.asarray(positions, dtype=float).reshape(-1).copy()

    def set_gripper_effort_limit(self, group: JointGroup, effort: float) -> None:
        pass

    def gripper_in_contact(self, group: JointGroup) -> bool:
        return False

    def step(self, dt: float) -> None:
        vx, vy, wz = self._twist
        mid = self._pose.yaw + 0.5 * wz * dt
        c, s = math.cos(mid), math.sin(mid)
        self._pose = Pose2D(
            self._pose.x + (c * vx - s * vy) * dt,
            self._pose.y + (s * vx + c * vy) * dt,
            wrap_angle(self._pose.yaw + wz * dt),
        )
        for g, target in self._targets.items():
            delta = np.clip(target - self._q[g], -self.joint_speed * dt, self.joint_speed * dt)
            self._q[g] = self._q[g] + delta
        self._time += dt

    def capture_head(self) -> CameraFrame | None:
        if self._frames is None:
            raise RuntimeError("this FakeRobot has no frame source")
        self.captures += 1
        return self._frames(self)

    @property
    def kinematics(self) -> ArmKinematics:
        return _NoKinematics()  # type: ignore[return-value]

    def teleport(self, pose: Pose2D) -> None:
        self._pose = pose


class _NoKinematics:
    """A robot without arm geometry: no links, so arm self-filter boxes are empty; anything
    that needs IK or forward kinematics raises."""

    def link_hulls(self, group: JointGroup) -> dict[str, list[FloatArray]]:
        return {}

    def link_poses(self, group: JointGroup, arm_q: FloatArray, torso: float) -> dict[str, FloatArray]:
        return {}

    def __getattr__(self, name: str) -> object:
        raise NotImplementedError(f"the fake robot has no kinematic model ({name})")


def room(size: tuple[float, float] = (6.0, 4.0)) -> StaticMap:
    """A walled room ``size`` [m], 5 cm cells."""
    sx, sy = size
    walls = (
        Wall((0.0, 0.0), (sx, 0.0)),
        Wall((sx, 0.0), (sx, sy)),
        Wall((sx, sy), (0.0, sy)),
        Wall((0.0, sy), (0.0, 0.0)),
    )
    return StaticMap(size=size, walls=walls)


def services_for(static_map: StaticMap | None = None, seed: int = 0) -> Services:
    return create_services(static_map or room(), seed)


def writer(*keys: str) -> py_trees.blackboard.Client:
    """A blackboard client that may write ``keys`` (a test's inputs)."""
    client = py_trees.blackboard.Client(name="test")
    for key in keys:
        client.register_key(key=key, access=py_trees.common.Access.WRITE)
    return client


def setup(behaviour: py_trees.behaviour.Behaviour, robot: FakeRobot, services: Services) -> None:
    behaviour.setup(robot=robot, services=services)


def scan_everything(services: Services) -> None:
    """Mark every floor cell scanned (as if the robot had seen the whole room)."""
    services.costmap.scanned[:] = ~services.costmap.static


def odometry(robot: FakeRobot) -> None:
    """Write what ReadOdometry would: the pose, the velocity and the tick count."""
    client = writer(keys.BASE_POSE, keys.BASE_VELOCITY, keys.TICK)
    client.set(keys.BASE_POSE, robot.base_pose())
    client.set(keys.BASE_VELOCITY, robot.base_velocity())
    client.set(keys.TICK, round(robot.time / 0.05))


def task(services: Services, goal: tuple[float, float] = (5.0, 2.0)) -> None:
    """Write what the runner would: the goal, its tolerance and the costmap keys."""
    client = writer(keys.GOAL, keys.GOAL_TOLERANCE, keys.COSTMAP, keys.MAP_VERSION, keys.TRAVERSABLE_VERSION)
    client.set(keys.GOAL, goal)
    client.set(keys.GOAL_TOLERANCE, 0.3)
    client.set(keys.COSTMAP, services.costmap)
    client.set(keys.MAP_VERSION, 0)
    client.set(keys.TRAVERSABLE_VERSION, 0)


def tick(behaviour: Behaviour, robot: FakeRobot, services: Services) -> Status:
    """One runner tick: odometry, tick, wait for background compute, step 0.05 s."""
    odometry(robot)
    behaviour.tick_once()
    services.executor.wait_pending(timeout=30.0)
    robot.step(services.control_dt)
    return behaviour.status


def bump(key: str) -> None:
    """Increment an integer key (a version) by one."""
    client = writer(key)
    client.set(key, int(client.get(key)) + 1)
