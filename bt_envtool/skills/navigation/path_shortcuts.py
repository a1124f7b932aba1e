"""Straight lines where the lattice path zigzags: the footprint planner's 8-connected path
pulled taut (line-of-sight shortcuts) where the footprint, grown by the planner's
clearance, stays free along the straight segment at the interpolated heading.

An 8-connected path is a staircase of straight and diagonal moves; equally short ones
differ only in where they turn, and the robot would drive (and look) along that
staircase. From each anchor pose, the farthest later pose of the same stretch (between
turns in place, outside obstructions) that a straight segment reaches is found by doubling
then bisecting the step; the segment becomes the cells of a digital straight line
(8-connected, so every pose is a configuration of the footprint space, exactly checked), the yaw interpolated, and every
one is checked: free at its yaw, free of the clearance margin unless the original path
was not (a shortcut never hugs a wall closer than the search chose to), and out of every
obstruction.

Units: metres, radians.
"""

from __future__ import annotations

import math

import numpy as np

from bt_envtool.geometry import FloatArray, Pose2D
from bt_envtool.skills.navigation.footprint_space import FootprintSpace


def _layer_lookup(space: FootprintSpace, xy: FloatArray, yaw: FloatArray, tight_too: bool) -> bool:
    """Whether every sample (xy [m], yaw [rad]) is free: its lattice heading's layer, or
    the sweep between the two it lies between; also out of ``tight`` with ``tight_too``,
    and out of every obstruction."""
    grid = space.grid
    cols = np.floor((xy[:, 0] - grid.origin_x) / grid.resolution).astype(np.intp)
    rows = np.floor((xy[:, 1] - grid.origin_y) / grid.resolution).astype(np.intp)
    if rows.min() < 0 or cols.min() < 0 or rows.max() >= grid.height or cols.max() >= grid.width:
        return False
    kk = space.headings
    q = (yaw % (2.0 * math.pi)) / (2.0 * math.pi / kk)
    nearest = np.round(q)
    exact = np.abs(q - nearest) * (2.0 * math.pi / kk) <= 1e-6
    k_lo = np.where(exact, nearest, np.floor(q)).astype(np.intp) % kk
    k_hi = (k_lo + 1) % kk
    bad = np.where(exact, space.blocked[k_lo, rows, cols], space.sweep[k_lo, rows, cols])
    bad |= space.obstruction[k_lo, rows, cols] != 0
    bad |= ~exact & (space.obstruction[k_hi, rows, cols] != 0)
    if tight_too:
        bad |= space.tight[k_lo, rows, cols] | (~exact & space.tight[k_hi, rows, cols])
    return not bool(bad.any())


def _segment(space: FootprintSpace, a: Pose2D, b: Pose2D) -> tuple[FloatArray, FloatArray]:
    """The cells of a digital straight line from ``a``'s cell to ``b``'s (one step along the
    major axis per cell, the minor axis rounded: 8-connected, each centre within half a cell
    of the line), as cell centres [m], the yaw interpolated along it; the first and last
    samples are ``a`` and ``b`` themselves."""
    grid = space.grid
    ra, ca = grid.world_to_cell(a.x, a.y)
    rb, cb = grid.world_to_cell(b.x, b.y)
    n = max(abs(rb - ra), abs(cb - ca), 1)
    t = np.linspace(0.0, 1.0, n + 1)
    cols = np.rint(ca + t * (cb - ca))
    rows = np.rint(ra + t * (rb - ra))
    xy = np.column_stack(
        [grid.origin_x + (cols + 0.5) * grid.resolution, grid.origin_y + (rows + 0.5) * grid.resolution]
    )
    xy[0], xy[-1] = (a.x, a.y), (b.x, b.y)
    return xy, a.yaw + t * (b.yaw - a.yaw)


def _fits(space: FootprintSpace, poses: list[Pose2D], i: int, j: int) -> bool:
    """Whether the straight segment from pose ``i`` to pose ``j`` is free (module docstring)."""
    xy, yaw = _segment(space, poses[i], poses[j])
    tight_before = any(
        bool(space.tight[space.bracket(p.yaw)[0], *space.grid.world_to_cell(p.x, p.y)]) for p in poses[i : j + 1]
    )
    return _layer_lookup(space, xy, yaw, tight_too=not tight_before)


def _farthest(space: FootprintSpace, poses: list[Pose2D], i: int, end: int) -> int:
    """The farthest pose index in ``(i, end]`` a straight segment from ``i`` reaches."""
    good, step = i + 1, 2
    while i + step <= end and _fits(space, poses, i, i + step):
        good, step = i + step, step * 2
    lo, hi = good, min(i + step, end + 1)  # good fits; hi does not (or is past the end)
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if _fits(space, poses, i, mid):
            lo = mid
        else:
            hi = mid
    return lo


def _stretch_shortcut(space: FootprintSpace, poses: list[Pose2D]) -> list[Pose2D]:
    """One stretch (no turn in place inside) pulled taut, resampled every cell."""
    out = [poses[0]]
    i = 0
    while i < len(poses) - 1:
        j = _farthest(space, poses, i, len(poses) - 1)
        if j > i + 1:
            xy, yaw = _segment(space, poses[i], poses[j])
            out += [Pose2D(float(x), float(y), float(w)) for (x, y), w in zip(xy[1:-1], yaw[1:-1], strict=True)]
        out.append(poses[j])
        i = j
    return out


def shortcut(space: FootprintSpace, poses: list[Pose2D]) -> list[Pose2D]:
    """``poses`` (unwrapped yaws) with each stretch between turns in place, outside
    obstructions, pulled taut (module docstring); turns in place and the stretches inside
    obstructions are kept as they are."""
    out: list[Pose2D] = []
    start = 0
    inside = [space.pose_obstruction(p) != 0 for p in poses]
    for i in range(len(poses)):
        last = i == len(poses) - 1
        boundary = last or (poses[i].x, poses[i].y) == (poses[i + 1].x, poses[i + 1].y) or inside[i] != inside[i + 1]
        if boundary:
            part = poses[start : i + 1]
            out += _stretch_shortcut(space, part) if len(part) > 2 and not inside[i] else part
            start = i + 1
    return out
