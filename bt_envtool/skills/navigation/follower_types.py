"""The path follower's parameters (:class:`FollowerConfig`) and its per-tick output
(:class:`FollowCommand`); the follower is :mod:`bt_envtool.skills.navigation.path_following`,
which re-exports both.

Units: metres, radians, seconds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class FollowerConfig:
    """Parameters of :class:`PathFollower`.

    Attributes:
        max_speed: translational speed bound [m/s].
        max_accel: translational acceleration bound [m/s^2] (world frame).
        max_yaw_rate: yaw rate bound [rad/s].
        max_yaw_accel: yaw acceleration bound [rad/s^2].
        brake_fraction: planned decelerations use this fraction of the bounds (margin for
            the base's lag), in (0, 1].
        lookahead: longest carrot distance [m]; ``min_lookahead`` the shortest.
        lookahead_time: carrot distance grows as speed x this [s].
        position_tolerance: the end is reached within this distance [m].
        yaw_tolerance: and within this yaw error [rad].
        settle_fraction: the controllers stop correcting (deadband) inside this fraction
            of the tolerances, in (0, 1].
        kp_position: final-approach gain [1/s].
        kp_yaw: yaw gain [1/s].
        final_turn_distance: within this remaining distance [m] the yaw targets the final yaw.
        face_travel: face the direction of travel while moving (else hold the final yaw).
        track_heading: hold the path's planned headings (module docstring); overrides
            ``face_travel``.
        heading_track_full: track mode: heading error [rad] up to which translation runs
            at full speed; ``heading_track_stop`` where it stops (linear in between).
        turn_in_place_min: track mode: a turn at a point larger than this [rad] is made
            standing on the point.
        turn_reach: track mode: within this distance [m] of a turn point the base turns.
        heading_lookahead: the direction of travel is the one from the robot to the path
            point this far [m] ahead of its projection (smooth around corners).
        heading_full_speed: heading error [rad] up to which translation runs at full speed;
            ``heading_stop`` the error at which it stops (linear in between).
        corner_min_speed_fraction: speed fraction kept at a turn of 90 deg or more; a turn
            of angle ``a`` below that keeps ``cos(a)^2`` (so pure pursuit cuts corners by
            about 1.5 cm at 90 deg and 2.5 cm at 45 deg).
        stop_speed: measured speed [m/s] below which the base counts as stopped.
        stop_yaw_rate: measured yaw rate [rad/s] below which it counts as stopped.
    """

    max_speed: float = 0.45
    max_accel: float = 0.5
    max_yaw_rate: float = 0.8
    max_yaw_accel: float = 1.0
    brake_fraction: float = 0.8
    lookahead: float = 0.35
    min_lookahead: float = 0.05
    lookahead_time: float = 0.5
    position_tolerance: float = 0.02
    yaw_tolerance: float = math.radians(2.0)
    settle_fraction: float = 0.5
    kp_position: float = 1.5
    kp_yaw: float = 2.0
    final_turn_distance: float = 0.4
    face_travel: bool = True
    track_heading: bool = False
    heading_track_full: float = math.radians(6.0)
    heading_track_stop: float = math.radians(20.0)
    turn_in_place_min: float = math.radians(1.0)
    turn_reach: float = 0.03
    heading_lookahead: float = 0.5
    heading_full_speed: float = math.radians(45.0)
    heading_stop: float = math.radians(120.0)
    corner_min_speed_fraction: float = 0.1
    stop_speed: float = 0.01
    stop_yaw_rate: float = 0.02

    def __post_init__(self) -> None:
        positive = (
            "max_speed",
            "max_accel",
            "max_yaw_rate",
            "max_yaw_accel",
            "lookahead",
            "min_lookahead",
            "position_tolerance",
            "yaw_tolerance",
            "kp_position",
            "kp_yaw",
            "stop_speed",
            "stop_yaw_rate",
        )
        non_negative = (
            "lookahead_time",
            "final_turn_distance",
            "heading_lookahead",
            "heading_full_speed",
            "heading_stop",
            "corner_min_speed_fraction",
            "heading_track_full",
            "heading_track_stop",
            "turn_in_place_min",
            "turn_reach",
        )
        for name in positive + non_negative:
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ValueError(f"FollowerConfig.{name} must be a finite number, got {value!r}")
            if value < 0.0 or (name in positive and value == 0.0):
                raise ValueError(
                    f"FollowerConfig.{name} must be {'> 0' if name in positive else '>= 0'}, got {value!r}"
                )
        for name in ("brake_fraction", "settle_fraction"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and 0.0 < value <= 1.0):
                raise ValueError(f"FollowerConfig.{name} must lie in (0, 1], got {value!r}")
        if self.min_lookahead > self.lookahead:
            raise ValueError(
                f"FollowerConfig.min_lookahead ({self.min_lookahead}) exceeds lookahead ({self.lookahead})"
            )
        if not self.heading_full_speed < self.heading_stop <= math.pi:
            raise ValueError(
                "FollowerConfig needs heading_full_speed < heading_stop <= pi, got "
                f"{self.heading_full_speed} and {self.heading_stop}"
            )
        if not self.heading_track_full < self.heading_track_stop:
            raise ValueError(
                "FollowerConfig needs heading_track_full < heading_track_stop, got "
                f"{self.heading_track_full} and {self.heading_track_stop}"
            )
        if self.corner_min_speed_fraction > 1.0:
            raise ValueError(
                f"FollowerConfig.corner_min_speed_fraction must be <= 1, got {self.corner_min_speed_fraction}"
            )


@dataclass(frozen=True)
class FollowCommand:
    """One tick's output.

    Attributes:
        vx, vy: translational velocity [m/s] in the base frame.
        wz: yaw rate [rad/s].
        done: the end pose is reached (within tolerance) and the base has stopped; latched.
        progress: arc length travelled along the path over its length, in [0, 1].
        distance_remaining: distance [m] still to go (along the path, at least the
            straight-line distance to the end).
        blocked: ``clear_ahead`` was False: the base is braking or standing still.
        path_index: index of the path segment the robot is on (``path[i] -> path[i+1]``).
        path_s: arc length [m] of the robot's projection onto the path.
    """

    vx: float
    vy: float
    wz: float
    done: bool
    progress: float
    distance_remaining: float
    blocked: bool
    path_index: int
    path_s: float
