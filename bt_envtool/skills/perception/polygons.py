"""Convex polygons in the floor plane: hulls of points, the minimum-area rectangle around
them, extents, and distances between points and polygons.

Units: metres; world xy.
"""

from __future__ import annotations

import math

import cv2
import numpy as np
from numpy.typing import ArrayLike

from bt_envtool.geometry import (
    FloatArray,
    convex_polygons_overlap,
    counter_clockwise,
    points_in_convex_polygon,
    wrap_angle,
)


def convex_hull_xy(points: ArrayLike, simplify_tol: float = 0.001) -> FloatArray:
    """Counter-clockwise convex hull (M, 2) of (N, 2) points [m]; M may be < 3 when degenerate.

    Vertices that deviate less than ``simplify_tol`` [m] from the line through their
    neighbours are dropped (Douglas-Peucker on the closed hull), so the result stays inside
    the exact hull and within ``simplify_tol`` of it.
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    if len(p) == 0:
        return np.zeros((0, 2))
    # cv2 works in float32: shift to the mean first so that precision is ~1e-7 m.
    origin = p.mean(axis=0)
    hull = cv2.convexHull((p - origin).astype(np.float32), clockwise=False)
    if simplify_tol > 0.0 and len(hull) > 3:
        simplified = cv2.approxPolyDP(hull, simplify_tol, closed=True)
        if len(simplified) >= 3:
            hull = simplified
    out = hull.reshape(-1, 2).astype(np.float64) + origin
    return counter_clockwise(out) if len(out) >= 3 else out


def polygon_extent(polygon: ArrayLike) -> FloatArray:
    """Axis-aligned bounds (xmin, ymin, xmax, ymax) [m]."""
    p = np.asarray(polygon, dtype=float).reshape(-1, 2)
    return np.array([p[:, 0].min(), p[:, 1].min(), p[:, 0].max(), p[:, 1].max()])


def _point_segment_distance(points: FloatArray, a: FloatArray, b: FloatArray) -> FloatArray:
    ab = b - a
    denom = float(ab @ ab)
    t = np.zeros(len(points)) if denom == 0.0 else np.clip((points - a) @ ab / denom, 0.0, 1.0)
    closest = a + t[:, None] * ab
    return np.asarray(np.hypot(*(points - closest).T))


def point_polygon_distance(point: ArrayLike, polygon: ArrayLike) -> float:
    """Distance [m] from a point to a convex polygon (0 inside)."""
    q = np.asarray(point, dtype=float).reshape(1, 2)
    poly = np.asarray(polygon, dtype=float).reshape(-1, 2)
    if len(poly) >= 3 and bool(points_in_convex_polygon(q, poly)[0]):
        return 0.0
    if len(poly) == 1:
        return float(np.hypot(*(q[0] - poly[0])))
    return float(min(_point_segment_distance(q, a, b)[0] for a, b in zip(poly, np.roll(poly, -1, axis=0), strict=True)))


def polygon_distance(a: ArrayLike, b: ArrayLike) -> float:
    """Gap [m] between two convex polygons (0 when they touch or overlap)."""
    pa = np.asarray(a, dtype=float).reshape(-1, 2)
    pb = np.asarray(b, dtype=float).reshape(-1, 2)
    if len(pa) >= 3 and len(pb) >= 3 and convex_polygons_overlap(pa, pb):
        return 0.0
    best = math.inf
    for src, dst in ((pa, pb), (pb, pa)):
        if len(dst) == 1:
            best = min(best, float(np.min(np.hypot(*(src - dst[0]).T))))
            continue
        for p0, p1 in zip(dst, np.roll(dst, -1, axis=0), strict=True):
            best = min(best, float(_point_segment_distance(src, p0, p1).min()))
    return best


def min_area_rect(xy: FloatArray) -> tuple[FloatArray, float, float, float]:
    """(centre [m], yaw of the long side in [-pi/2, pi/2), length, width) of the minimum-area
    rectangle around (N, 2) points (a hull's vertices are enough)."""
    origin = xy.mean(axis=0)
    hull = cv2.convexHull((xy - origin).astype(np.float32))
    rect = cv2.minAreaRect(hull)
    corners = cv2.boxPoints(rect).astype(np.float64)
    e1, e2 = corners[1] - corners[0], corners[2] - corners[1]
    l1, l2 = float(np.hypot(*e1)), float(np.hypot(*e2))
    long_edge = e1 if l1 >= l2 else e2
    yaw = wrap_angle(2.0 * math.atan2(long_edge[1], long_edge[0])) / 2.0
    center = corners.mean(axis=0) + origin
    return center, yaw, max(l1, l2), min(l1, l2)
