"""A simulated holonomic base for the follower tests: the base-frame twist is held for the
whole control tick (as the SAPIEN base does) and followed with a first-order lag; the
tick's velocity is integrated in small sub-steps while the base turns."""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from bt_envtool.geometry import Pose2D, wrap_angle
from bt_envtool.skills.map.footprint import Footprint, bare_base, footprint_cells
from bt_envtool.skills.map.grid import GridSpec


class Twist(Protocol):
    vx: float
    vy: float
    wz: float


DT = 0.05  # control tick [s]
LAG = 0.08  # base velocity time constant [s]
SUBSTEPS = 10


def grid_path(corners: list[tuple[float, float]], step: float = 0.05) -> list[Pose2D]:
    """Poses every ``step`` [m] along the polyline, yaw along it (like a planner's output)."""
    pts: list[tuple[float, float]] = []
    for a, b in itertools.pairwise(corners):
        n = max(1, math.ceil(math.dist(a, b) / step))
        pts += [(a[0] + (b[0] - a[0]) * k / n, a[1] + (b[1] - a[1]) * k / n) for k in range(n)]
    pts.append(corners[-1])
    yaws = [math.atan2(q[1] - p[1], q[0] - p[0]) for p, q in itertools.pairwise(pts)]
    yaws.append(yaws[-1] if yaws else 0.0)
    return [Pose2D(x, y, yaw) for (x, y), yaw in zip(pts, yaws, strict=True)]


@dataclass
class SimBase:
    """A holonomic base: base-frame twist held over a tick, first-order lag."""

    pose: Pose2D
    velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))  # base frame
    trace: list[Pose2D] = field(default_factory=list)

    def step(self, cmd: Twist) -> np.ndarray:
        """Advance one tick; returns the tick's mean world velocity (vx, vy, wz)."""
        u = np.array([cmd.vx, cmd.vy, cmd.wz])
        x, y, th = self.pose.x, self.pose.y, self.pose.yaw
        h = DT / SUBSTEPS
        for _ in range(SUBSTEPS):
            self.velocity += (u - self.velocity) * (h / LAG)
            c, s = math.cos(th), math.sin(th)
            vb = self.velocity
            x += (c * vb[0] - s * vb[1]) * h
            y += (s * vb[0] + c * vb[1]) * h
            th += vb[2] * h
            self.trace.append(Pose2D(x, y, th))
        mean = np.array([x - self.pose.x, y - self.pose.y, th - self.pose.yaw]) / DT
        self.pose = Pose2D(x, y, wrap_angle(th))
        return mean


def footprint_touches(mask: np.ndarray, grid: GridSpec, pose: Pose2D, footprint: Footprint | None = None) -> bool:
    """Whether the footprint (the bare base square by default) at ``pose`` overlaps a True
    cell of ``mask`` (or reaches outside the grid)."""
    for part in (footprint or bare_base()).parts():
        rows, cols = footprint_cells(grid, part, pose)
        ok = (rows >= 0) & (rows < grid.height) & (cols >= 0) & (cols < grid.width)
        if not ok.all() or mask[rows, cols].any():
            return True
    return False
