"""The PR2's powered, steered casters: what carries the base on the floor (or a board).

The planar motion itself comes from the stiff x / y / yaw drives (:mod:`sim_sapien.pr2`);
the wheels carry the base's weight and must roll with it, as the real PR2's base
controller makes them: each caster is steered to the direction its axis moves in, and its
two wheels spin at the matching speed. Free-rolling wheels are not enough: a free wheel
needs about 1.3 times its load horizontally to climb a 3 cm board edge, so it pushes the
board ahead instead (measured in ``shared/notes/sapien-pr2.md``, "The base on its wheels").

Every physics step, for a commanded body twist (vx, vy, wz):

* a caster at ``r`` (base frame) moves at ``v = (vx, vy) + wz x r``; its position drive is
  steered to the heading of ``v``, or that heading + pi with the wheels reversed, whichever
  lies within 90 degrees of the caster's angle now (below :attr:`WheelConfig.hold_speed`
  it keeps its angle);
* each wheel gets a velocity target of ``|v| / R`` (R: :data:`WHEEL_RADIUS`), plus the
  differential share of the caster's measured steering rate (the two wheels sit
  0.049 m either side of the caster's axis; the real PR2 steers its casters that way).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import sapien

from bt_envtool.geometry import FloatArray, wrap_angle
from bt_envtool.robot_model import PR2_BASE
from sim_sapien.pr2_description import CASTER_JOINTS, CASTERS, WHEEL_JOINTS, WHEEL_RADIUS

# Each caster's axis in the base frame [m], in CASTERS order (fl, fr, bl, br).
_SIGNS = {"fl": (1.0, 1.0), "fr": (1.0, -1.0), "bl": (-1.0, 1.0), "br": (-1.0, -1.0)}
CASTER_POSITIONS = PR2_BASE.caster_offset * np.array([_SIGNS[c] for c in CASTERS])


@dataclass(frozen=True)
class WheelConfig:
    """Gains of the caster and wheel drives.

    Measured crossing a 3 cm board at 0.05-0.45 m/s: with wheel damping 500 the base
    climbed its edge at every speed; with 50 its rear wheels stalled at the edge at 0.05 m/s.

    Attributes:
        caster_stiffness, caster_damping, caster_force_limit: the steering position drive
            [N m/rad, N m s/rad, N m].
        wheel_damping, wheel_force_limit: the wheels' velocity drive [N m s/rad, N m].
        hold_speed: a caster moving slower than this [m/s] keeps its steering angle.
    """

    caster_stiffness: float = 2000.0
    caster_damping: float = 50.0
    caster_force_limit: float = 200.0
    wheel_damping: float = 500.0
    wheel_force_limit: float = 40.0
    hold_speed: float = 0.005


class CasterSteering:
    """Steers the four casters and spins the eight wheels of one PR2 articulation."""

    def __init__(
        self,
        joints: dict[str, sapien.physx.PhysxArticulationJoint],
        joint_index: dict[str, int],
        config: WheelConfig | None = None,
    ) -> None:
        self.config = c = config or WheelConfig()
        self._casters = [joints[n] for n in CASTER_JOINTS]
        self._wheels = [(joints[left], joints[right]) for left, right in WHEEL_JOINTS]
        self._caster_index = np.array([joint_index[n] for n in CASTER_JOINTS])
        self._angle_target = np.zeros(len(CASTERS))  # [rad], wrapped to (-pi, pi]
        self._wheel_sign = np.ones(len(CASTERS))
        for joint in self._casters:
            joint.set_drive_properties(c.caster_stiffness, c.caster_damping, c.caster_force_limit, "force")
        for pair in self._wheels:
            for joint in pair:
                joint.set_drive_properties(0.0, c.wheel_damping, c.wheel_force_limit, "force")

    @staticmethod
    def joint_names() -> tuple[str, ...]:
        return CASTER_JOINTS + tuple(n for pair in WHEEL_JOINTS for n in pair)

    def reset(self) -> None:
        """Casters straight ahead (angle 0), wheels still."""
        self._angle_target[:] = 0.0
        self._wheel_sign[:] = 1.0
        for joint in self._casters:
            joint.set_drive_target(0.0)
            joint.set_drive_velocity_target(0.0)
        for pair in self._wheels:
            for joint in pair:
                joint.set_drive_velocity_target(0.0)

    def caster_velocities(self, twist_body: FloatArray) -> FloatArray:
        """Each caster axis's velocity (4, 2) [m/s] in the base frame for a body twist."""
        vx, vy, wz = (float(v) for v in twist_body)
        return np.column_stack([vx - wz * CASTER_POSITIONS[:, 1], vy + wz * CASTER_POSITIONS[:, 0]])

    def apply(self, twist_body: FloatArray, qpos: FloatArray, qvel: FloatArray) -> None:
        """Set this physics step's drive targets for the commanded body twist [m/s, rad/s]."""
        velocities = self.caster_velocities(twist_body)
        speeds = np.hypot(velocities[:, 0], velocities[:, 1])
        angles_now = qpos[self._caster_index]
        steer_rates = qvel[self._caster_index]
        for k, joint in enumerate(self._casters):
            now = float(angles_now[k])
            if speeds[k] > self.config.hold_speed:
                heading = math.atan2(float(velocities[k, 1]), float(velocities[k, 0]))
                forward, backward = wrap_angle(heading - now), wrap_angle(heading + math.pi - now)
                if abs(forward) <= abs(backward):
                    self._angle_target[k], self._wheel_sign[k] = wrap_angle(heading), 1.0
                else:
                    self._angle_target[k], self._wheel_sign[k] = wrap_angle(heading + math.pi), -1.0
            # PhysX wraps a continuous joint's position: give the target next to it.
            joint.set_drive_target(now + wrap_angle(float(self._angle_target[k]) - now))
            roll = self._wheel_sign[k] * speeds[k] / WHEEL_RADIUS
            steer = float(steer_rates[k]) * PR2_BASE.wheel_offset / WHEEL_RADIUS
            left, right = self._wheels[k]
            left.set_drive_velocity_target(float(roll - steer))
            right.set_drive_velocity_target(float(roll + steer))
