"""Small planar geometry used across layers: poses, angles and convex polygons.

Units: metres and radians. Frame: world, x/y on the floor, z up (REP-103).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]
BoolArray = NDArray[np.bool_]
BoolGrid = NDArray[np.bool_]  # a layer on a GridSpec, indexed [row, col]
Validity = Callable[[FloatArray], bool]  # is a configuration (e.g. an arm's joints) valid


def wrap_angle(angle: float) -> float:
    """Wrap an angle [rad] into [-pi, pi)."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


@dataclass(frozen=True)
class Pose2D:
    """A planar pose: position [m] and yaw [rad], counter-clockwise about +z."""

    x: float
    y: float
    yaw: float = 0.0

    @property
    def xy(self) -> FloatArray:
        return np.array([self.x, self.y], dtype=float)

    def distance_to(self, other: Pose2D) -> float:
        """Euclidean distance [m] between the positions."""
        return math.hypot(other.x - self.x, other.y - self.y)

    def to_local(self, point_xy: ArrayLike) -> FloatArray:
        """A world point expressed in this pose's frame."""
        p = np.asarray(point_xy, dtype=float) - self.xy
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return np.array([c * p[0] + s * p[1], -s * p[0] + c * p[1]])

    def to_world(self, point_xy: ArrayLike) -> FloatArray:
        """A point (2,) or points (N, 2) given in this pose's frame expressed in the world."""
        p = np.asarray(point_xy, dtype=float)
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        x, y = p[..., 0], p[..., 1]
        return np.stack([self.x + c * x - s * y, self.y + s * x + c * y], axis=-1)


def polygon_area(polygon: ArrayLike) -> float:
    """Signed area [m^2] of a simple polygon (positive when counter-clockwise)."""
    p = np.asarray(polygon, dtype=float)
    x, y = p[:, 0], p[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def is_convex(polygon: ArrayLike, tol: float = 1e-9) -> bool:
    """True when the polygon (>= 3 distinct points, either winding) is strictly convex."""
    p = np.asarray(polygon, dtype=float)
    n = len(p)
    if n < 3:
        return False
    edges = np.roll(p, -1, axis=0) - p
    cross = edges[:, 0] * np.roll(edges, -1, axis=0)[:, 1] - edges[:, 1] * np.roll(edges, -1, axis=0)[:, 0]
    if np.all(np.abs(cross) <= tol):
        return False
    return bool(np.all(cross >= -tol) or np.all(cross <= tol))


def counter_clockwise(polygon: ArrayLike) -> FloatArray:
    """The polygon's vertices in counter-clockwise order."""
    p = np.asarray(polygon, dtype=float)
    return p if polygon_area(p) >= 0 else p[::-1].copy()


def points_in_convex_polygon(points: ArrayLike, polygon: ArrayLike, margin: float = 0.0) -> NDArray[np.bool_]:
    """Which points lie inside a convex polygon grown by ``margin`` [m] (negative shrinks)."""
    pts = np.atleast_2d(np.asarray(points, dtype=float))
    poly = counter_clockwise(polygon)
    inside = np.ones(len(pts), dtype=bool)
    for a, b in zip(poly, np.roll(poly, -1, axis=0), strict=True):
        edge = b - a
        length = math.hypot(edge[0], edge[1])
        if length == 0.0:
            continue
        # Signed distance to the left of the edge (inside for a CCW polygon).
        d = (edge[0] * (pts[:, 1] - a[1]) - edge[1] * (pts[:, 0] - a[0])) / length
        inside &= d >= -margin
    return inside


def rectangle_corners(center: ArrayLike, size: Sequence[float], yaw: float) -> FloatArray:
    """Corners (4x2, counter-clockwise) of a rectangle of ``size`` (x, y extents) at ``yaw``."""
    cx, cy = np.asarray(center, dtype=float)[:2]
    hx, hy = 0.5 * float(size[0]), 0.5 * float(size[1])
    local = np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]])
    c, s = math.cos(yaw), math.sin(yaw)
    rot = np.array([[c, -s], [s, c]])
    return local @ rot.T + np.array([cx, cy])


def convex_polygons_overlap(a: ArrayLike, b: ArrayLike, tol: float = 1e-9) -> bool:
    """Separating-axis test: True when two convex polygons share interior area."""
    pa, pb = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    for poly in (pa, pb):
        edges = np.roll(poly, -1, axis=0) - poly
        for ex, ey in edges:
            axis = np.array([-ey, ex])
            norm = math.hypot(axis[0], axis[1])
            if norm == 0.0:
                continue
            axis /= norm
            proj_a, proj_b = pa @ axis, pb @ axis
            if proj_a.max() <= proj_b.min() + tol or proj_b.max() <= proj_a.min() + tol:
                return False
    return True
