"""Declarative PR2 geometry the skills need (from ``pr2_description``), in the base frame:
the base (:class:`BaseGeometry`), the head (:class:`HeadGeometry`), the head camera and
the arm keyframes. The simulator's drive and joint gains stay in ``sim_sapien``.

The base frame is ``base_footprint``: on the floor under the base centre, x forward,
y left, z up. Values are taken from the real PR2 URDF shipped by ``example-robot-data``.
:func:`base_footprint_world` places the body's rectangle at a world pose (navigation and
manipulation both check it against the costmap).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from bt_envtool.geometry import FloatArray, Pose2D, rectangle_corners


@dataclass(frozen=True)
class BaseGeometry:
    """The mobile base: body footprint and caster layout [m]."""

    body_length: float = 0.668  # x extent of the base body
    body_width: float = 0.668  # y extent
    body_clearance: float = 0.051  # lowest point of the body collision above the floor
    caster_offset: float = 0.2246  # |x| and |y| of each caster's rotation axis
    wheel_offset: float = 0.049  # |y| of each of a caster's two wheels from its axis
    wheel_half_width: float = 0.017  # half the wheel width
    wheel_radius: float = 0.074
    wheel_contact_half_length: float = 0.02  # along the wheel's rolling direction

    @property
    def wheel_track(self) -> float:
        """Outer distance across the wheels (y) [m]."""
        return 2.0 * (self.caster_offset + self.wheel_offset + self.wheel_half_width)

    def wheel_contacts(self) -> FloatArray:
        """The 8 wheel contact points (x, y) in the base frame [m]."""
        pts = []
        for sx in (1.0, -1.0):
            for sy in (1.0, -1.0):
                for dw in (self.wheel_offset, -self.wheel_offset):
                    pts.append((sx * self.caster_offset, sy * self.caster_offset + dw))
        return np.array(pts, dtype=float)

    @property
    def support_radius(self) -> float:
        """Radius [m] of the smallest base-centred disc holding every wheel contact."""
        return float(np.max(np.hypot(*self.wheel_contacts().T)))

    @property
    def support_half_extents(self) -> tuple[float, float]:
        """Half length and half width [m] of the rectangle holding the wheel contacts (base
        frame): the casters' axes plus the wheels' contact patch along x, the wheel track
        across."""
        return (self.caster_offset + self.wheel_contact_half_length, self.wheel_track / 2)

    @property
    def body_radius(self) -> float:
        """Circumscribed radius [m] of the body footprint (rotation-invariant)."""
        return 0.5 * math.hypot(self.body_length, self.body_width)


PR2_BASE = BaseGeometry()


@dataclass(frozen=True)
class HeadGeometry:
    """PR2 head kinematics and joint limits [m, rad].

    Attributes:
        pan_axis_x: x of the pan axis in the base frame (y = 0).
        tilt_offset: distance of the tilt axis in front of the pan axis.
        tilt_height_at_zero_torso: height of the tilt axis above the floor, torso down.
        camera_forward: camera position along the tilt link's x.
        camera_up: camera position along the tilt link's z (above the optical axis
            through the tilt axis).
        pan_limits: usable pan range (inside the URDF's soft limits).
        tilt_limits: usable tilt range.
    """

    pan_axis_x: float = -0.05 - 0.01707
    tilt_offset: float = 0.068
    tilt_height_at_zero_torso: float = 0.051 + 0.739675 + 0.38145
    camera_forward: float = 0.0232
    camera_up: float = 0.0645 + 0.05
    pan_limits: tuple[float, float] = (-2.8, 2.8)
    tilt_limits: tuple[float, float] = (-0.4, 1.3)

    def tilt_axis_height(self, torso: float = 0.0) -> float:
        """Height [m] of the tilt axis above the floor for a torso lift [m]."""
        return self.tilt_height_at_zero_torso + torso


PR2_HEAD = HeadGeometry()


def base_footprint_world(pose: Pose2D, margin: float = 0.0) -> FloatArray:
    """Corners (4, 2) [m] of the PR2 base body's rectangle at ``pose`` (world frame), grown
    by ``margin`` [m] on every side."""
    return rectangle_corners(pose.xy, (PR2_BASE.body_length + 2 * margin, PR2_BASE.body_width + 2 * margin), pose.yaw)


# Head camera: Kinect-like (640x480, 57 deg horizontal field of view).
HEAD_CAMERA_WIDTH = 640
HEAD_CAMERA_HEIGHT = 480
HEAD_CAMERA_FOVX = math.radians(57.0)
# The depth noise the world gives that camera: "kinect" (the measured noise of a Kinect v1,
# ``sim_sapien/kinect_noise.py``) or "none" (the renderer's exact depth).
SensorNoise = Literal["kinect", "none"]
SENSOR_NOISE_MODELS: tuple[SensorNoise, ...] = ("kinect", "none")

# Arm keyframes [rad], in the order shoulder_pan, shoulder_lift, upper_arm_roll, elbow_flex,
# forearm_roll, wrist_flex, wrist_roll. "Tucked" is the standard PR2 tuck
# (pr2_tuck_arms_action): the arms folded in front of the torso, one above the other, out of
# the head camera's view and inside the base footprint. It is not symmetric: mirroring the
# left tuck makes the forearms cross at the same height.
ARM_TUCKED_LEFT: tuple[float, ...] = (0.06, 1.25, 1.79, -1.68, -1.73, -0.10, -0.09)
ARM_TUCKED_RIGHT: tuple[float, ...] = (-0.023593, 1.10728, -1.5566882, -2.124408, -1.4175, -1.8417, 0.21436)
