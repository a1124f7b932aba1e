"""A path follower for the holonomic base.

:class:`PathFollower` turns a planned path (world-frame :class:`Pose2D` sequence) into
base twists ``(vx, vy)`` [m/s] in the base frame and ``wz`` [rad/s], one per control tick:

* Translation: drive towards a *carrot* on the path, ``lookahead`` [m] ahead of the
  robot's projection (pure pursuit for a holonomic base: the direction to the carrot also
  corrects the cross-track error). The lookahead shrinks with speed, so slow corners are
  tracked tightly. Speed is bounded by ``max_speed``, by ``sqrt(2 a d)`` for the remaining
  distance ``d`` (it decelerates in time), by the same profile ahead of sharp turns, and by
  a proportional term near the end (the final approach is a P controller on position with
  a small deadband).
* Rotation: while far from the end the base faces the direction of travel (the path
  tangent at the carrot; translation slows while the heading error is large, so the head
  camera looks where the base goes); within ``final_turn_distance`` it turns to the final
  yaw. A P controller with the same ``sqrt(2 alpha e)`` deceleration bound.
* Rate limits: the commanded world-frame velocity changes by at most ``max_accel * dt`` and
  the yaw rate by ``max_yaw_accel * dt`` per tick, from the previous command (the first
  tick starts from the measured velocity).
* ``clear_ahead=False``: the follower brakes to a stop (at ``max_accel``, or smoothly before
  ``clear_distance`` when given) and reports ``blocked``; it resumes when the way is clear.
  :func:`~bt_envtool.skills.navigation.path_clearance.free_distance_ahead` gives both from
  the costmap (``clear_ahead`` is "no offending cell", ``clear_distance`` the free distance);
  check at least :attr:`PathFollower.check_distance` ahead so that the brake fits.

The follower is pure and deterministic: no clock, no I/O; the caller passes ``dt``.

Units: metres, radians, seconds. Frames: path and pose in the world, commands and
measured velocity in the base frame (x forward, y left).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from bt_envtool.geometry import FloatArray, Pose2D, wrap_angle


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


class PathFollower:
    """Follows one path at a time; see the module docstring. Not thread-safe."""

    def __init__(self, config: FollowerConfig | None = None) -> None:
        self.config = config or FollowerConfig()
        self._xy: FloatArray = np.zeros((1, 2))
        self._s: FloatArray = np.zeros(1)
        self._final_yaw = 0.0
        self._index = 0
        self._prev: FloatArray | None = None  # world-frame (vx, vy, wz) of the last command
        self._done = False
        self._started = False

    @property
    def check_distance(self) -> float:
        """How far ahead [m] the footprint should be checked: the braking distance from
        full speed plus a margin for one tick of delay and the base's lag."""
        c = self.config
        return c.max_speed**2 / (2.0 * c.max_accel) + 0.5 * c.max_speed + c.min_lookahead

    @property
    def path_length(self) -> float:
        """Length [m] of the current path."""
        return float(self._s[-1])

    def start(self, path: Sequence[Pose2D], final_yaw: float | None = None) -> None:
        """Follow ``path`` (world frame, at least one pose); end at ``final_yaw`` [rad], or
        at the last pose's yaw when None. Consecutive duplicate points are dropped."""
        if len(path) == 0:
            raise ValueError("PathFollower.start needs a path with at least one pose")
        xy = np.array([(p.x, p.y) for p in path], dtype=float)
        if not np.all(np.isfinite(xy)):
            raise ValueError("PathFollower.start: path positions must be finite")
        keep = np.ones(len(xy), dtype=bool)
        keep[1:] = np.hypot(*np.diff(xy, axis=0).T) > 1e-9
        self._xy = xy[keep]
        self._s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(self._xy, axis=0).T))])
        yaw = path[-1].yaw if final_yaw is None else final_yaw
        if not math.isfinite(yaw):
            raise ValueError(f"PathFollower.start: final yaw must be finite, got {yaw!r}")
        self._final_yaw = wrap_angle(yaw)
        self._index = 0
        self._prev = None
        self._done = False
        self._started = True

    def command(
        self,
        pose: Pose2D,
        velocity: ArrayLike,
        dt: float,
        clear_ahead: bool = True,
        clear_distance: float | None = None,
    ) -> FollowCommand:
        """The twist for the next ``dt`` [s] given the odometry ``pose`` (world) and the
        measured ``velocity`` (vx, vy [m/s] base frame, wz [rad/s]). With ``clear_ahead``
        False the base brakes; ``clear_distance`` [m], when given, is how far along the path
        it may still go (it then stops smoothly before that point)."""
        if not self._started:
            raise RuntimeError("PathFollower.command called before start()")
        if not (math.isfinite(dt) and dt > 0.0):
            raise ValueError(f"dt must be a finite value > 0, got {dt!r}")
        c = self.config
        vel = np.asarray(velocity, dtype=float).reshape(3)
        cy, sy = math.cos(pose.yaw), math.sin(pose.yaw)
        if self._prev is None:
            self._prev = np.array([cy * vel[0] - sy * vel[1], sy * vel[0] + cy * vel[1], vel[2]])
        p = np.array([pose.x, pose.y])
        s_now = self._project(p)
        remaining = max(self.path_length - s_now, float(np.hypot(*(self._xy[-1] - p))))
        progress = 1.0 if self.path_length == 0.0 else min(max(s_now / self.path_length, 0.0), 1.0)
        blocked = not clear_ahead
        if self._done:
            return self._output(np.zeros(3), pose.yaw, dt, True, 1.0, remaining, blocked, s_now)

        yaw_error_final = wrap_angle(self._final_yaw - pose.yaw)
        settled_xy = remaining <= c.settle_fraction * c.position_tolerance
        settled_yaw = abs(yaw_error_final) <= c.settle_fraction * c.yaw_tolerance
        prev_speed = float(np.hypot(self._prev[0], self._prev[1]))

        # Translation: towards the carrot, speed bounded by the profiles.
        lookahead = min(max(c.lookahead_time * prev_speed, c.min_lookahead), c.lookahead)
        carrot = self._point_at(s_now + lookahead) if remaining > lookahead else self._xy[-1]
        to_carrot = carrot - p
        travel_yaw = self._travel_yaw(p, s_now)
        turning_final = remaining <= c.final_turn_distance or not c.face_travel
        yaw_target = self._final_yaw if turning_final else travel_yaw
        v_world = np.zeros(2)
        if not settled_xy and np.hypot(*to_carrot) > 1e-9:
            speed = min(
                c.max_speed,
                math.sqrt(2.0 * c.brake_fraction * c.max_accel * remaining),
                c.kp_position * remaining,
                self._corner_speed_limit(s_now),
            )
            if not turning_final:
                err = abs(wrap_angle(travel_yaw - pose.yaw))
                scale = (c.heading_stop - err) / (c.heading_stop - c.heading_full_speed)
                speed *= min(max(scale, 0.0), 1.0)
            if blocked:
                free = 0.0 if clear_distance is None else max(clear_distance - c.min_lookahead, 0.0)
                speed = min(speed, math.sqrt(2.0 * c.brake_fraction * c.max_accel * free))
            v_world = speed * to_carrot / np.hypot(*to_carrot)

        # Rotation: P control with a deceleration bound.
        yaw_error = wrap_angle(yaw_target - pose.yaw)
        wz = 0.0
        if not (turning_final and settled_yaw):
            mag = min(
                c.max_yaw_rate,
                c.kp_yaw * abs(yaw_error),
                math.sqrt(2.0 * c.brake_fraction * c.max_yaw_accel * abs(yaw_error)),
            )
            wz = math.copysign(mag, yaw_error)

        target = np.array([v_world[0], v_world[1], wz])
        cmd = self._rate_limit(target, dt)
        stopped = math.hypot(vel[0], vel[1]) <= c.stop_speed and abs(vel[2]) <= c.stop_yaw_rate and not np.any(cmd)
        if settled_xy and settled_yaw and stopped:
            self._done = True
            return self._output(np.zeros(3), pose.yaw, dt, True, 1.0, remaining, blocked, s_now)
        return self._output(cmd, pose.yaw, dt, False, progress, remaining, blocked, s_now)

    # --- internals --------------------------------------------------------------------------------------
    def _output(
        self,
        cmd_world: FloatArray,
        yaw: float,
        dt: float,
        done: bool,
        progress: float,
        remaining: float,
        blocked: bool,
        s_now: float,
    ) -> FollowCommand:
        self._prev = cmd_world.copy()
        # The base holds the base-frame twist for dt while it turns: convert at mid-step.
        mid = yaw + 0.5 * cmd_world[2] * dt
        c, s = math.cos(mid), math.sin(mid)
        vx = c * cmd_world[0] + s * cmd_world[1]
        vy = -s * cmd_world[0] + c * cmd_world[1]
        return FollowCommand(
            float(vx), float(vy), float(cmd_world[2]), done, progress, remaining, blocked, self._index, s_now
        )

    def _rate_limit(self, target: FloatArray, dt: float) -> FloatArray:
        c = self.config
        assert self._prev is not None
        dv = target[:2] - self._prev[:2]
        norm = float(np.hypot(dv[0], dv[1]))
        if norm > c.max_accel * dt:
            dv *= c.max_accel * dt / norm
        v = self._prev[:2] + dv
        speed = float(np.hypot(v[0], v[1]))
        if speed > c.max_speed:
            v *= c.max_speed / speed
        dw = min(max(target[2] - self._prev[2], -c.max_yaw_accel * dt), c.max_yaw_accel * dt)
        w = min(max(self._prev[2] + dw, -c.max_yaw_rate), c.max_yaw_rate)
        return np.array([v[0], v[1], w])

    def _project(self, p: FloatArray) -> float:
        """Arc length of the closest point to ``p`` on the segments from the current index
        up to a window ahead (monotonic: the robot never jumps back along a U-turn)."""
        n = len(self._xy)
        if n == 1:
            self._index = 0
            return 0.0
        window_end = int(np.searchsorted(self._s, self._s[self._index] + 1.0 + self.config.lookahead, side="right"))
        hi = min(max(window_end, self._index + 2), n)
        a = self._xy[self._index : hi - 1]
        b = self._xy[self._index + 1 : hi]
        ab = b - a
        length2 = np.einsum("ij,ij->i", ab, ab)
        t = np.clip(np.einsum("ij,ij->i", p - a, ab) / length2, 0.0, 1.0)
        closest = a + t[:, None] * ab
        d = np.hypot(*(closest - p).T)
        k = int(np.argmin(d))
        self._index += k
        return float(self._s[self._index] + t[k] * math.sqrt(length2[k]))

    def _point_at(self, s: float) -> FloatArray:
        s = min(max(s, 0.0), self.path_length)
        return np.array([np.interp(s, self._s, self._xy[:, 0]), np.interp(s, self._s, self._xy[:, 1])])

    def _travel_yaw(self, p: FloatArray, s_now: float) -> float:
        """Direction [rad] from ``p`` to the path point ``heading_lookahead`` ahead (the
        last segment's direction when that point is too close)."""
        if self.path_length == 0.0:
            return self._final_yaw
        d = self._point_at(s_now + self.config.heading_lookahead) - p
        if np.hypot(*d) < 0.25 * self.config.heading_lookahead:
            d = self._xy[-1] - self._xy[-2]
        return math.atan2(d[1], d[0])

    def _corner_speed_limit(self, s_now: float) -> float:
        """The speed [m/s] from which the base can slow down for the turns ahead. A turn's
        angle is measured between chords one ``lookahead`` long on either side, so the
        staircase of a grid path does not count as a turn."""
        c = self.config
        a = c.brake_fraction * c.max_accel
        horizon = c.max_speed**2 / (2.0 * a)
        if self.path_length == 0.0:
            return c.max_speed
        s = s_now + np.arange(0.0, horizon + 1e-9, 0.05)
        s = s[s < self.path_length]
        if s.size == 0:
            return c.max_speed
        w = c.lookahead
        before = self._points(s) - self._points(s - w)
        after = self._points(s + w) - self._points(s)
        cross = before[:, 0] * after[:, 1] - before[:, 1] * after[:, 0]
        dot = np.einsum("ij,ij->i", before, after)
        angle = np.abs(np.arctan2(cross, dot))
        allowed = c.max_speed * np.maximum(np.cos(np.minimum(angle, 0.5 * math.pi)) ** 2, c.corner_min_speed_fraction)
        return float(np.min(np.sqrt(allowed**2 + 2.0 * a * (s - s_now))))

    def _points(self, s: FloatArray) -> FloatArray:
        s = np.clip(s, 0.0, self.path_length)
        return np.stack([np.interp(s, self._s, self._xy[:, 0]), np.interp(s, self._s, self._xy[:, 1])], axis=1)
