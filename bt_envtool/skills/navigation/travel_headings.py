"""Facing where the base goes where there is room: the footprint planner's headings
replaced by the direction of travel wherever the footprint fits at it.

The search keeps the heading it starts with as long as driving a little sideways is
cheaper than turning (that keeps it fast); but the head camera sees best ahead of the
base, and a person expects the robot to face where it goes. So, after the search, each
stretch of the path between turns in place (and outside obstructions) is given the travel
direction (the chord ``±chord`` [m] along the path, the turn that keeps it nearest the
planned yaw), joined to the planned yaw at the stretch's ends by smoothstep transitions
no steeper than ``max_slope`` [rad/m]. The stretch is kept only when every pose is free
at its new yaw (:meth:`~bt_envtool.skills.navigation.footprint_space.FootprintSpace.pose_blocked`)
and its wheel support stays out of every obstruction; a stretch that does not fit is split
at its first pose that does not, and both halves are tried again (a few levels deep).
With no goal heading, the path's last stretch ends facing its travel direction.

Units: metres, radians.
"""

from __future__ import annotations

import numpy as np

from bt_envtool.geometry import FloatArray, Pose2D, wrap_angle
from bt_envtool.skills.navigation.footprint_space import FootprintSpace

_MAX_SPLITS = 4  # levels of splitting a stretch that does not fit
_MIN_STRETCH = 0.3  # [m] a stretch shorter than this keeps its planned headings


def _arc(poses: list[Pose2D]) -> FloatArray:
    xy = np.array([(p.x, p.y) for p in poses])
    return np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))])


def _travel_yaw(poses: list[Pose2D], s: FloatArray, chord: float) -> FloatArray:
    """The direction of travel at every pose: from the path point ``chord`` behind to the
    one ``chord`` ahead (clamped at the ends)."""
    xy = np.array([(p.x, p.y) for p in poses])
    ahead = np.stack([np.interp(s + chord, s, xy[:, 0]), np.interp(s + chord, s, xy[:, 1])], axis=1)
    behind = np.stack([np.interp(s - chord, s, xy[:, 0]), np.interp(s - chord, s, xy[:, 1])], axis=1)
    d = ahead - behind
    return np.arctan2(d[:, 1], d[:, 0])


def _stretches(poses: list[Pose2D]) -> list[tuple[int, int]]:
    """(first, last) pose indices of the runs between turns in place (a turn's poses share
    one position: the stretch ends at its first and starts again at its last)."""
    out = []
    start = 0
    for i in range(len(poses) - 1):
        if (poses[i].x, poses[i].y) == (poses[i + 1].x, poses[i + 1].y):
            if i > start:
                out.append((start, i))
            start = i + 1
    if len(poses) - 1 > start:
        out.append((start, len(poses) - 1))
    return out


def face_travel(
    space: FootprintSpace,
    poses: list[Pose2D],
    free_end: bool,
    chord: float = 0.3,
    max_slope: float = 1.2,
) -> list[Pose2D]:
    """``poses`` (unwrapped yaws) facing the travel direction where it fits (module
    docstring); ``free_end``: the last pose's yaw may change too (no goal heading)."""
    if len(poses) < 3:
        return poses
    s = _arc(poses)
    travel = _travel_yaw(poses, s, chord)
    out = list(poses)
    for first, last in _stretches(poses):
        _try(space, out, s, travel, first, last, free_end and last == len(poses) - 1, max_slope, 0)
    return out


def _try(
    space: FootprintSpace,
    out: list[Pose2D],
    s: FloatArray,
    travel: FloatArray,
    first: int,
    last: int,
    free_end: bool,
    max_slope: float,
    depth: int,
) -> None:
    """Give the stretch ``first..last`` the travel direction if it fits (in place in
    ``out``), else split it at its first misfit and try both halves."""
    if last <= first or depth > _MAX_SPLITS or s[last] - s[first] < _MIN_STRETCH:
        return
    profile = _profile(out, s, travel, first, last, free_end, max_slope)
    if profile is None:
        return
    misfit = None
    for i in range(first, last + 1):
        p = Pose2D(out[i].x, out[i].y, float(profile[i - first]))
        if space.pose_blocked(p) or space.pose_obstruction(p) or space.pose_obstruction(out[i]):
            misfit = i
            break
    if misfit is None:
        for i in range(first, last + 1):
            out[i] = Pose2D(out[i].x, out[i].y, float(profile[i - first]))
        return
    _try(space, out, s, travel, first, misfit - 1, False, max_slope, depth + 1)
    _try(space, out, s, travel, misfit + 1, last, free_end, max_slope, depth + 1)


def _profile(
    poses: list[Pose2D],
    s: FloatArray,
    travel: FloatArray,
    first: int,
    last: int,
    free_end: bool,
    max_slope: float,
) -> FloatArray | None:
    """Yaws for poses ``first..last``: the planned yaw at both ends (the last one free
    with ``free_end``), the travel direction between, smoothstep transitions; None when the
    transitions do not fit in the stretch."""
    planned = np.array([p.yaw for p in poses[first : last + 1]])
    offset = np.unwrap(travel[first : last + 1] - planned)
    offset += wrap_angle(float(offset[0])) - offset[0]  # the nearer way round at the start
    target = planned + offset
    if np.max(np.abs(target - planned)) < 1e-3:
        return None  # it faces the travel direction already
    length = s[last] - s[first]
    lead_in = abs(target[0] - planned[0]) / max_slope
    lead_out = 0.0 if free_end else abs(target[-1] - planned[-1]) / max_slope
    if lead_in + lead_out > length:
        return None
    local = s[first : last + 1] - s[first]
    weight = np.ones_like(local)
    if lead_in > 0.0:
        weight = np.minimum(weight, _smoothstep(local / lead_in))
    if lead_out > 0.0:
        weight = np.minimum(weight, _smoothstep((length - local) / lead_out))
    return np.asarray(planned + weight * (target - planned))


def _smoothstep(t: FloatArray) -> FloatArray:
    t = np.clip(t, 0.0, 1.0)
    return np.asarray(t * t * (3.0 - 2.0 * t))
