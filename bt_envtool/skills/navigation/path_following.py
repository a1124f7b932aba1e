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
* ``track_heading``: the base holds the path's planned heading instead
  (:class:`~bt_envtool.skills.navigation.path_profile.PathProfile`: a footprint path's yaw
  is what fits there, near walls and through doors not the travel direction). Along a yaw
  ramp the yaw rate is fed forward and the speed bounded so that the ramp's rate stays
  within ``max_yaw_rate`` and its change from segment to segment within ``max_yaw_accel``
  (the base slows where a ramp starts or ends abruptly); translation slows from ``heading_track_full`` and stops at
  ``heading_track_stop`` of heading error. At a turn in place the base decelerates to a
  stop on the turn point, turns there within ``yaw_tolerance`` (holding its position), and
  goes on; the end's turn is made on the end point.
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

import numpy as np
from numpy.typing import ArrayLike

from bt_envtool.geometry import FloatArray, Pose2D, wrap_angle
from bt_envtool.skills.navigation.follower_types import FollowCommand, FollowerConfig
from bt_envtool.skills.navigation.path_profile import PathProfile

__all__ = ["FollowCommand", "FollowerConfig", "PathFollower"]


class PathFollower:
    """Follows one path at a time; see the module docstring. Not thread-safe."""

    def __init__(self, config: FollowerConfig | None = None) -> None:
        self.config = config or FollowerConfig()
        self._profile = PathProfile([Pose2D(0.0, 0.0, 0.0)])
        self._index = 0
        self._prev: FloatArray | None = None  # world-frame (vx, vy, wz) of the last command
        self._done = False
        self._started = False
        self._turn_done = -1  # track mode: turn points up to this index are done
        self._speed_limit = self.config.max_speed  # [m/s] this tick's bound (command's speed_limit)

    @property
    def check_distance(self) -> float:
        """How far ahead [m] the footprint should be checked: the braking distance from
        full speed plus a margin for one tick of delay and the base's lag."""
        c = self.config
        return c.max_speed**2 / (2.0 * c.max_accel) + 0.5 * c.max_speed + c.min_lookahead

    @property
    def path_length(self) -> float:
        """Length [m] of the current path."""
        return self._profile.length

    def start(self, path: Sequence[Pose2D], final_yaw: float | None = None) -> None:
        """Follow ``path`` (world frame, at least one pose); end at ``final_yaw`` [rad], or
        at the last pose's yaw when None. Consecutive duplicate points are one point (in
        track mode, one that carries a turn)."""
        self._profile = PathProfile(path, final_yaw)
        self._index = 0
        self._prev = None
        self._done = False
        self._started = True
        self._turn_done = -1

    def command(
        self,
        pose: Pose2D,
        velocity: ArrayLike,
        dt: float,
        clear_ahead: bool = True,
        clear_distance: float | None = None,
        speed_limit: float | None = None,
    ) -> FollowCommand:
        """The twist for the next ``dt`` [s] given the odometry ``pose`` (world) and the
        measured ``velocity`` (vx, vy [m/s] base frame, wz [rad/s]). With ``clear_ahead``
        False the base brakes; ``clear_distance`` [m], when given, is how far along the path
        it may still go (it then stops smoothly before that point). ``speed_limit`` [m/s],
        when given, bounds the translation speed for this tick (below ``max_speed``)."""
        if not self._started:
            raise RuntimeError("PathFollower.command called before start()")
        if not (math.isfinite(dt) and dt > 0.0):
            raise ValueError(f"dt must be a finite value > 0, got {dt!r}")
        c = self.config
        self._speed_limit = c.max_speed if speed_limit is None else max(float(speed_limit), 0.0)
        vel = np.asarray(velocity, dtype=float).reshape(3)
        cy, sy = math.cos(pose.yaw), math.sin(pose.yaw)
        if self._prev is None:
            self._prev = np.array([cy * vel[0] - sy * vel[1], sy * vel[0] + cy * vel[1], vel[2]])
        p = np.array([pose.x, pose.y])
        s_now = self._project(p)
        remaining = max(self.path_length - s_now, float(np.hypot(*(self._profile.xy[-1] - p))))
        progress = 1.0 if self.path_length == 0.0 else min(max(s_now / self.path_length, 0.0), 1.0)
        blocked = not clear_ahead
        if self._done:
            return self._output(np.zeros(3), pose.yaw, dt, True, 1.0, remaining, blocked, s_now)
        final_yaw = self._profile.final_yaw
        yaw_error_final = wrap_angle(final_yaw - pose.yaw)
        settled_xy = remaining <= c.settle_fraction * c.position_tolerance
        settled_yaw = abs(yaw_error_final) <= c.settle_fraction * c.yaw_tolerance
        if c.track_heading:
            target = self._track(pose, p, s_now, remaining, blocked, clear_distance, settled_xy, settled_yaw)
        else:
            target = self._face(pose, p, s_now, remaining, blocked, clear_distance, settled_xy, settled_yaw)
        cmd = self._rate_limit(target, dt)
        stopped = math.hypot(vel[0], vel[1]) <= c.stop_speed and abs(vel[2]) <= c.stop_yaw_rate and not np.any(cmd)
        if settled_xy and settled_yaw and stopped:
            self._done = True
            return self._output(np.zeros(3), pose.yaw, dt, True, 1.0, remaining, blocked, s_now)
        return self._output(cmd, pose.yaw, dt, False, progress, remaining, blocked, s_now)

    # --- the two heading modes -------------------------------------------------------------------------
    def _face(
        self,
        pose: Pose2D,
        p: FloatArray,
        s_now: float,
        remaining: float,
        blocked: bool,
        clear_distance: float | None,
        settled_xy: bool,
        settled_yaw: bool,
    ) -> FloatArray:
        """Target world twist: face the travel direction (or hold the final yaw)."""
        c = self.config
        carrot = self._carrot(p, s_now, remaining, self.path_length)
        travel_yaw = self._travel_yaw(p, s_now)
        turning_final = remaining <= c.final_turn_distance or not c.face_travel
        yaw_target = self._profile.final_yaw if turning_final else travel_yaw
        speed = self._speed(s_now, remaining, blocked, clear_distance)
        if not turning_final:
            speed *= self._heading_scale(abs(wrap_angle(travel_yaw - pose.yaw)), c.heading_full_speed, c.heading_stop)
        v_world = self._towards(p, carrot, speed, settled_xy)
        wz = self._yaw_rate(wrap_angle(yaw_target - pose.yaw), 0.0, turning_final and settled_yaw)
        return np.array([v_world[0], v_world[1], wz])

    def _track(
        self,
        pose: Pose2D,
        p: FloatArray,
        s_now: float,
        remaining: float,
        blocked: bool,
        clear_distance: float | None,
        settled_xy: bool,
        settled_yaw: bool,
    ) -> FloatArray:
        """Target world twist: hold the path's planned heading, turning in place on turn points."""
        c = self.config
        prof = self._profile
        turn = prof.next_turn(self._turn_done, c.turn_in_place_min)
        if turn is not None and prof.s[turn] - s_now <= c.turn_reach:
            error = wrap_angle(prof.yaw_out[turn] - pose.yaw)
            if abs(error) > c.yaw_tolerance:  # turn standing on the point
                v_world = self._towards(
                    p, prof.xy[turn], min(c.kp_position * float(np.hypot(*(prof.xy[turn] - p))), 0.1), False
                )
                return np.array([v_world[0], v_world[1], self._yaw_rate(error, 0.0, False)])
            self._turn_done = turn
            turn = prof.next_turn(self._turn_done, c.turn_in_place_min)
        stop_s = self.path_length if turn is None else float(prof.s[turn])
        if remaining <= c.turn_reach:  # the end's own turn, on the end point
            v_world = self._towards(
                p,
                self._carrot(p, s_now, remaining, stop_s),
                self._speed(s_now, remaining, blocked, clear_distance),
                settled_xy,
            )
            return np.array(
                [v_world[0], v_world[1], self._yaw_rate(wrap_angle(prof.final_yaw - pose.yaw), 0.0, settled_yaw)]
            )
        to_stop = max(stop_s - s_now, 0.0)
        speed = self._speed(s_now, max(to_stop, 0.0) if turn is not None else remaining, blocked, clear_distance)
        decel = c.brake_fraction * c.max_accel
        speed = min(
            speed,
            prof.yaw_rate_speed_limit(
                s_now,
                c.brake_fraction * c.max_yaw_rate,
                0.5 * c.brake_fraction * c.max_yaw_accel,  # the other half corrects errors
                decel,
                c.max_speed**2 / (2 * decel),
            ),
        )
        assert self._prev is not None
        v_now = float(np.hypot(self._prev[0], self._prev[1]))
        error = wrap_angle(prof.yaw_at(s_now) - pose.yaw)
        speed *= self._heading_scale(abs(error), c.heading_track_full, c.heading_track_stop)
        v_world = self._towards(p, self._carrot(p, s_now, to_stop, stop_s), speed, settled_xy and turn is None)
        return np.array([v_world[0], v_world[1], self._yaw_rate(error, prof.yaw_slope(s_now) * v_now, False)])

    # --- pieces -----------------------------------------------------------------------------------------
    def _carrot(self, p: FloatArray, s_now: float, to_go: float, limit_s: float) -> FloatArray:
        """The pure-pursuit carrot, not beyond arc length ``limit_s``."""
        c = self.config
        assert self._prev is not None
        lookahead = min(
            max(c.lookahead_time * float(np.hypot(self._prev[0], self._prev[1])), c.min_lookahead), c.lookahead
        )
        return (
            self._profile.point_at(min(s_now + lookahead, limit_s))
            if to_go > lookahead
            else self._profile.point_at(limit_s)
        )

    def _speed(self, s_now: float, to_go: float, blocked: bool, clear_distance: float | None) -> float:
        """The translation speed bound [m/s]: stop in ``to_go`` [m], slow for corners, brake
        before ``clear_distance`` when blocked."""
        c = self.config
        speed = min(
            c.max_speed,
            self._speed_limit,
            math.sqrt(2.0 * c.brake_fraction * c.max_accel * to_go),
            c.kp_position * to_go,
            self._profile.corner_speed_limit(
                s_now, c.max_speed, c.brake_fraction * c.max_accel, c.lookahead, c.corner_min_speed_fraction
            ),
        )
        if blocked:
            free = 0.0 if clear_distance is None else max(clear_distance - c.min_lookahead, 0.0)
            speed = min(speed, math.sqrt(2.0 * c.brake_fraction * c.max_accel * free))
        return speed

    @staticmethod
    def _heading_scale(error: float, full: float, stop: float) -> float:
        return min(max((stop - error) / (stop - full), 0.0), 1.0)

    @staticmethod
    def _towards(p: FloatArray, carrot: FloatArray, speed: float, settled: bool) -> FloatArray:
        to_carrot = carrot - p
        norm = float(np.hypot(*to_carrot))
        if settled or norm <= 1e-9:
            return np.zeros(2)
        return np.asarray(speed * to_carrot / norm)

    def _yaw_rate(self, error: float, feed: float, settled: bool) -> float:
        """P control on ``error`` [rad] with the deceleration bound, plus ``feed`` [rad/s]."""
        c = self.config
        if settled:
            return 0.0
        mag = min(
            c.max_yaw_rate, c.kp_yaw * abs(error), math.sqrt(2.0 * c.brake_fraction * c.max_yaw_accel * abs(error))
        )
        return float(min(max(math.copysign(mag, error) + feed, -c.max_yaw_rate), c.max_yaw_rate))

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
        xy, s_arr = self._profile.xy, self._profile.s
        n = len(xy)
        if n == 1:
            self._index = 0
            return 0.0
        window_end = int(np.searchsorted(s_arr, s_arr[self._index] + 1.0 + self.config.lookahead, side="right"))
        hi = min(max(window_end, self._index + 2), n)
        a = xy[self._index : hi - 1]
        b = xy[self._index + 1 : hi]
        ab = b - a
        length2 = np.einsum("ij,ij->i", ab, ab)
        t = np.clip(np.einsum("ij,ij->i", p - a, ab) / length2, 0.0, 1.0)
        closest = a + t[:, None] * ab
        d = np.hypot(*(closest - p).T)
        k = int(np.argmin(d))
        self._index += k
        return float(s_arr[self._index] + t[k] * math.sqrt(length2[k]))

    def _travel_yaw(self, p: FloatArray, s_now: float) -> float:
        """Direction [rad] from ``p`` to the path point ``heading_lookahead`` ahead (the
        last segment's direction when that point is too close)."""
        if self.path_length == 0.0:
            return self._profile.final_yaw
        d = self._profile.point_at(s_now + self.config.heading_lookahead) - p
        if np.hypot(*d) < 0.25 * self.config.heading_lookahead:
            d = self._profile.xy[-1] - self._profile.xy[-2]
        return math.atan2(d[1], d[0])
