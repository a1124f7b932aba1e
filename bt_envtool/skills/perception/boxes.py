"""Boxes around things: :class:`OrientedBox` (a box yawed about +z: a self-filter box in the
world, an obstacle for the arms in the base frame), :func:`inside_any_box`, and
:class:`TopFaceBox`, the geometry shared by flat objects measured by their top face.

Units: metres, radians. Frame: world (x/y on the floor, z up, floor at z = 0) unless said.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from bt_envtool.geometry import BoolArray, FloatArray, Pose2D, rectangle_corners


@dataclass(frozen=True)
class OrientedBox:
    """A box in the world: centre (x, y, z) [m], full extents (x, y, z) [m] in its own
    frame, and yaw [rad] about +z."""

    center: tuple[float, float, float]
    size: tuple[float, float, float]
    yaw: float = 0.0

    def __post_init__(self) -> None:
        if len(self.center) != 3 or len(self.size) != 3:
            raise ValueError("OrientedBox needs a 3-D centre and a 3-D size")
        if not all(math.isfinite(v) for v in (*self.center, *self.size, self.yaw)):
            raise ValueError(f"OrientedBox values must be finite, got {self}")
        if min(self.size) < 0.0:
            raise ValueError(f"OrientedBox size must be >= 0, got {self.size}")

    @classmethod
    def in_base_frame(
        cls,
        base: Pose2D,
        center: tuple[float, float, float],
        size: tuple[float, float, float],
        yaw: float = 0.0,
    ) -> OrientedBox:
        """A box given in the robot's base frame (x forward, y left, z up from the floor),
        placed in the world at the base pose: e.g. the base itself for a self filter."""
        xy = base.to_world(center[:2])
        return cls((float(xy[0]), float(xy[1]), center[2]), size, base.yaw + yaw)

    def contains(self, points: ArrayLike) -> BoolArray:
        """Which of the (..., 3) points [m] lie inside (boundary included). float32 points
        are tested in float32 (about 1 um at 10 m), anything else in float64."""
        p = np.asarray(points)
        if p.dtype != np.float32:
            p = p.astype(np.float64)
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        dx = p[..., 0] - self.center[0]
        dy = p[..., 1] - self.center[1]
        dz = p[..., 2] - self.center[2]
        lx = c * dx + s * dy
        ly = -s * dx + c * dy
        hx, hy, hz = 0.5 * self.size[0], 0.5 * self.size[1], 0.5 * self.size[2]
        return np.asarray((np.abs(lx) <= hx) & (np.abs(ly) <= hy) & (np.abs(dz) <= hz))


def inside_any_box(points: ArrayLike, boxes: Sequence[OrientedBox]) -> BoolArray:
    """Which of the (..., 3) points lie inside at least one box (NaN points: False)."""
    p = np.asarray(points)
    if p.dtype != np.float32:
        p = p.astype(np.float64)
    out = np.zeros(p.shape[:-1], dtype=bool)
    for box in boxes:
        out |= box.contains(p)
    return out


class TopFaceBox:
    """Shared geometry of a flat object measured by its top face (mixed into the
    frozen dataclasses that carry these attributes)."""

    center_xy: tuple[float, float]
    yaw: float
    length: float
    width: float
    thickness: float
    top_height: float

    @property
    def bottom_height(self) -> float:
        """z of the underside [m]."""
        return self.top_height - self.thickness

    @property
    def footprint(self) -> FloatArray:
        """Top-face rectangle corners (4, 2), counter-clockwise [m]."""
        return rectangle_corners(self.center_xy, (self.length, self.width), self.yaw)
