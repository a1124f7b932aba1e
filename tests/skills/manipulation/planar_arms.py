"""A toy robot for the arm skill tests: two planar 3-link arms (revolute joints about z, the
last one continuous) on a box-shaped body, implementing the :class:`ArmKinematics` subset
the arm skills use."""

from __future__ import annotations

import math

import numpy as np

from bt_envtool.robot import JointGroup

LEFT, RIGHT = JointGroup.LEFT_ARM, JointGroup.RIGHT_ARM
HEIGHT = 0.5  # [m] the plane the arms move in
LENGTHS = (0.4, 0.3, 0.2)  # [m]
HALF_WIDTH = 0.03  # [m] links are 6 cm square in section


def _rz(theta: float) -> np.ndarray:
    c, s = math.cos(theta), math.sin(theta)
    T = np.eye(4)
    T[:2, :2] = [[c, -s], [s, c]]
    return T


def _tx(x: float) -> np.ndarray:
    T = np.eye(4)
    T[0, 3] = x
    return T


def _box_vertices(lo: tuple[float, float, float], hi: tuple[float, float, float]) -> np.ndarray:
    return np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])], dtype=float)


class PlanarArms:
    """Implements the :class:`ArmKinematics` subset the arm skills use.

    Each arm is mounted at (0, +-0.3, 0.5) and moves in the plane z = 0.5: joint i turns
    link i about z. The body is a box x in [-0.4, 0.02], |y| <= 0.32, z in [0, 0.8], so the
    first link of each arm always overlaps it at its mount."""

    def __init__(self) -> None:
        self.inverse_calls = 0

    def _prefix(self, group: JointGroup) -> str:
        return "l_" if group is LEFT else "r_"

    def _mount(self, group: JointGroup) -> np.ndarray:
        T = np.eye(4)
        T[:3, 3] = (0.0, 0.3 if group is LEFT else -0.3, HEIGHT)
        return T

    def joint_limits(self, group: JointGroup) -> tuple[np.ndarray, np.ndarray]:
        return np.array([-2.0, -2.5, -np.inf]), np.array([2.0, 2.5, np.inf])

    def link_poses(self, group: JointGroup, arm_q: np.ndarray, torso: float) -> dict[str, np.ndarray]:
        T = self._mount(group)
        out = {}
        for i, (q, length) in enumerate(zip(arm_q, LENGTHS, strict=True)):
            T = T @ _rz(float(q))
            out[f"{self._prefix(group)}link{i}"] = T
            T = T @ _tx(length)
        return out

    def tool_pose(self, group: JointGroup, arm_q: np.ndarray, torso: float) -> np.ndarray:
        return self.link_poses(group, arm_q, torso)[f"{self._prefix(group)}link2"] @ _tx(LENGTHS[2])

    def link_hulls(self, group: JointGroup) -> dict[str, list[np.ndarray]]:
        h = HALF_WIDTH
        return {
            f"{self._prefix(group)}link{i}": [_box_vertices((0.0, -h, -h), (length, h, h))]
            for i, length in enumerate(LENGTHS)
        }

    def body_hulls(self, torso: float) -> list[np.ndarray]:
        return [_box_vertices((-0.4, -0.32, 0.0), (0.02, 0.32, 0.8))]

    def inverse(
        self, group: JointGroup, tool_pose: np.ndarray, torso: float, seed: np.ndarray, max_iterations: int = 200
    ) -> tuple[np.ndarray, bool, float]:
        """Damped least squares on (x, y, yaw); ignores limits like the real solver."""
        self.inverse_calls += 1
        target = np.array([tool_pose[0, 3], tool_pose[1, 3], math.atan2(tool_pose[1, 0], tool_pose[0, 0])])
        q = np.asarray(seed, dtype=float).copy()
        err = np.full(3, np.inf)
        for _ in range(max_iterations):
            T = self.tool_pose(group, q, torso)
            err = target - np.array([T[0, 3], T[1, 3], math.atan2(T[1, 0], T[0, 0])])
            err[2] = (err[2] + math.pi) % (2 * math.pi) - math.pi
            if np.linalg.norm(err) < 1e-9:
                break
            J = self._jacobian(group, q)
            q = q + J.T @ np.linalg.solve(J @ J.T + 1e-4 * np.eye(3), err)
        residual = float(np.linalg.norm(err)) + abs(float(tool_pose[2, 3]) - HEIGHT)
        return q, residual < 1e-6, residual

    def _jacobian(self, group: JointGroup, q: np.ndarray) -> np.ndarray:
        tip = self.tool_pose(group, q, 0.0)[:2, 3]
        poses = self.link_poses(group, q, 0.0)
        J = np.zeros((3, 3))
        for i in range(3):
            r = tip - poses[f"{self._prefix(group)}link{i}"][:2, 3]
            J[:, i] = (-r[1], r[0], 1.0)
        return J


def planar_pose(x: float, y: float, yaw: float) -> np.ndarray:
    """A tool pose at (x, y) [m] in the arms' plane, turned by ``yaw`` [rad] about z."""
    T = _rz(yaw)
    T[:3, 3] = (x, y, HEIGHT)
    return T
