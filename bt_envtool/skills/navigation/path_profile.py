"""A path as the follower reads it: distinct points with arc lengths, and the planned
heading along it.

Consecutive poses at one position are one point that carries a *turn*: the yaw on arrival
(``yaw_in``) and on departure (``yaw_out``); along a segment the planned yaw goes linearly
(in arc length, unwrapped) from the departure yaw of its start to the arrival yaw of its
end. A footprint path (:mod:`~bt_envtool.skills.navigation.footprint_planner`) holds its
heading along translations and turns either in place (a turn point) or spread over a
stretch (a yaw ramp along it).

Units: metres, radians.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from bt_envtool.geometry import FloatArray, Pose2D, wrap_angle


class PathProfile:
    """Points, arc lengths and planned yaws of a path (see the module docstring).

    Attributes:
        xy: (M, 2) distinct points [m]; ``s``: (M,) arc length at each [m].
        yaw_in, yaw_out: (M,) unwrapped planned yaw on arrival at / departure from each [rad].
    """

    def __init__(self, path: Sequence[Pose2D], final_yaw: float | None = None) -> None:
        if len(path) == 0:
            raise ValueError("a path needs at least one pose")
        xy = np.array([(p.x, p.y) for p in path], dtype=float)
        if not np.all(np.isfinite(xy)):
            raise ValueError("path positions must be finite")
        yaw = np.unwrap(np.array([p.yaw for p in path], dtype=float))
        if final_yaw is not None:
            if not math.isfinite(final_yaw):
                raise ValueError(f"final yaw must be finite, got {final_yaw!r}")
            yaw = np.append(yaw, yaw[-1] + wrap_angle(final_yaw - yaw[-1]))
            xy = np.vstack([xy, xy[-1]])
        new = np.ones(len(xy), dtype=bool)
        new[1:] = np.hypot(*np.diff(xy, axis=0).T) > 1e-9
        starts = np.flatnonzero(new)
        ends = np.append(starts[1:] - 1, len(xy) - 1)
        self.xy: FloatArray = xy[starts]
        self.yaw_in: FloatArray = yaw[starts]
        self.yaw_out: FloatArray = yaw[ends]
        self.s: FloatArray = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(self.xy, axis=0).T))])

    @property
    def length(self) -> float:
        return float(self.s[-1])

    @property
    def final_yaw(self) -> float:
        return float(self.yaw_out[-1])

    def point_at(self, s: float) -> FloatArray:
        """The point [m] at arc length ``s`` (clamped to the ends)."""
        s = min(max(s, 0.0), self.length)
        return np.array([np.interp(s, self.s, self.xy[:, 0]), np.interp(s, self.s, self.xy[:, 1])])

    def points(self, s: FloatArray) -> FloatArray:
        s = np.clip(s, 0.0, self.length)
        return np.stack([np.interp(s, self.s, self.xy[:, 0]), np.interp(s, self.s, self.xy[:, 1])], axis=1)

    def segment(self, s: float) -> int:
        """Index ``j`` of the segment ``xy[j] -> xy[j+1]`` holding arc length ``s`` (the last
        segment at the end; 0 for a one-point path)."""
        if len(self.s) < 2:
            return 0
        j = int(np.searchsorted(self.s, s, side="right")) - 1
        return min(max(j, 0), len(self.s) - 2)

    def yaw_at(self, s: float) -> float:
        """The planned yaw [rad, unwrapped] at arc length ``s`` along a segment (a turn
        point's departure yaw at the point itself)."""
        if len(self.s) < 2:
            return float(self.yaw_out[0])
        j = self.segment(s)
        length = self.s[j + 1] - self.s[j]
        t = min(max((s - self.s[j]) / length, 0.0), 1.0)
        return float(self.yaw_out[j] + t * (self.yaw_in[j + 1] - self.yaw_out[j]))

    def yaw_slope(self, s: float) -> float:
        """d(yaw)/ds [rad/m] of the segment at ``s``."""
        if len(self.s) < 2:
            return 0.0
        j = self.segment(s)
        return float((self.yaw_in[j + 1] - self.yaw_out[j]) / (self.s[j + 1] - self.s[j]))

    def next_turn(self, after: int, min_turn: float) -> int | None:
        """The first point index > ``after``, before the last point, whose turn exceeds
        ``min_turn`` [rad]; None when there is none."""
        turns = np.abs(self.yaw_out - self.yaw_in) > min_turn
        turns[: after + 1] = False
        turns[-1] = False
        idx = np.flatnonzero(turns)
        return int(idx[0]) if idx.size else None

    def yaw_rate_speed_limit(
        self, s_now: float, max_yaw_rate: float, max_yaw_accel: float, decel: float, horizon: float
    ) -> float:
        """The speed [m/s] at which the planned yaw's rate stays within ``max_yaw_rate``
        [rad/s] and its change between segments within ``max_yaw_accel`` [rad/s^2], on the
        segment at ``s_now`` and, braking at ``decel`` [m/s^2], on those starting within
        ``horizon`` [m] ahead."""
        if len(self.s) < 2:
            return math.inf
        lengths = np.diff(self.s)
        slopes = np.abs(self.yaw_in[1:] - self.yaw_out[:-1]) / np.maximum(lengths, 1e-12)
        limit = math.inf
        j = self.segment(s_now)
        while j < len(self.s) - 1 and self.s[j] <= s_now + horizon:
            ahead = max(self.s[j] - s_now, 0.0)
            v = max_yaw_rate / slopes[j] if slopes[j] > 1e-9 else math.inf
            if j > 0:  # yaw acceleration: psi'' v^2 <= max_yaw_accel
                curvature = abs(slopes[j] - slopes[j - 1]) / (0.5 * (lengths[j] + lengths[j - 1]))
                if curvature > 1e-9:
                    v = min(v, math.sqrt(max_yaw_accel / curvature))
            if math.isfinite(v):
                limit = min(limit, math.sqrt(v * v + 2.0 * decel * ahead))
            j += 1
        return limit

    def corner_speed_limit(
        self, s_now: float, max_speed: float, decel: float, chord: float, min_fraction: float
    ) -> float:
        """The speed [m/s] from which the base can slow down for the turns of the path ahead
        (decelerating at ``decel``). A turn's angle is measured between chords ``chord`` [m]
        long on either side, so a grid path's staircase does not count as a turn; a turn of
        angle ``a`` keeps ``max(cos(a)^2, min_fraction)`` of ``max_speed``."""
        horizon = max_speed**2 / (2.0 * decel)
        if self.length == 0.0:
            return max_speed
        s = s_now + np.arange(0.0, horizon + 1e-9, 0.05)
        s = s[s < self.length]
        if s.size == 0:
            return max_speed
        before = self.points(s) - self.points(s - chord)
        after = self.points(s + chord) - self.points(s)
        cross = before[:, 0] * after[:, 1] - before[:, 1] * after[:, 0]
        dot = np.einsum("ij,ij->i", before, after)
        angle = np.abs(np.arctan2(cross, dot))
        allowed = max_speed * np.maximum(np.cos(np.minimum(angle, 0.5 * math.pi)) ** 2, min_fraction)
        return float(np.min(np.sqrt(allowed**2 + 2.0 * decel * (s - s_now))))
