"""Seeing where a dropped object lies, and whether it bridges the obstruction (paper IV-D).

From head-camera frames only: the object is the set of points slightly above the floor
(a 3 cm board: its top at ~0.03 m) in the region around the crossing, fitted with a
minimum-area rectangle. The placement is good when, along the object's own long axis,
the strip the wheels will use (``min_width`` wide, centred on the object) holds the
obstruction with at least the bearing margin of object on both sides, and the object lies
flat. Then its footprint is marked traversable in the costmap.

Units: metres, radians; world frame.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import ArrayLike

from bt_envtool.geometry import FloatArray, Pose2D, points_in_convex_polygon, rectangle_corners
from bt_envtool.robot import CameraFrame
from bt_envtool.skills.map.costmap import LayeredCostmap
from bt_envtool.skills.perception.boxes import OrientedBox, inside_any_box

_log = logging.getLogger(__name__)


@dataclass(frozen=True)
class PlacementConfig:
    """Parameters of the placement check.

    Attributes:
        min_height, max_height: z band [m] of points that belong to a flat object on the
            floor (above the floor's own points, below anything tall).
        region_margin: how far around the obstruction to look for the object [m].
        min_points: fewer points than this: no object seen.
        max_tilt_spread: z spread (5th-95th percentile) of the top above which the object
            does not lie flat [m].
        erode: the traversable override is the object's rectangle shrunk by this [m].
    """

    min_height: float = 0.012
    max_height: float = 0.08
    region_margin: float = 0.8
    min_points: int = 200
    max_tilt_spread: float = 0.025
    erode: float = 0.01

    def __post_init__(self) -> None:
        if not 0.0 <= self.min_height < self.max_height:
            raise ValueError("PlacementConfig: need 0 <= min_height < max_height")
        if self.region_margin <= 0 or self.min_points < 1 or self.max_tilt_spread <= 0 or self.erode < 0:
            raise ValueError("PlacementConfig: margins and counts must be positive")


@dataclass(frozen=True)
class PlacedObject:
    """A flat object seen lying near the crossing: its rectangle and how flat it is."""

    center_xy: tuple[float, float]
    yaw: float  # direction of the length axis [rad]
    length: float
    width: float
    top_height: float
    tilt_spread: float
    n_points: int

    @property
    def corners(self) -> FloatArray:
        return rectangle_corners(self.center_xy, (self.length, self.width), self.yaw)

    @property
    def pose(self) -> Pose2D:
        return Pose2D(self.center_xy[0], self.center_xy[1], self.yaw)


@dataclass(frozen=True)
class PlacementCheck:
    ok: bool
    reasons: tuple[str, ...]
    margin_near: float  # object beyond the obstruction's near side, along the object [m]
    margin_far: float


def observe_placed_object(
    frames: Sequence[CameraFrame],
    region: Sequence[Sequence[float]],
    exclude: Sequence[OrientedBox] = (),
    config: PlacementConfig | None = None,
) -> PlacedObject | None:
    """The flat object lying in the convex ``region`` (grown by ``region_margin``), from the
    points of one or more frames; None when too few points are seen."""
    c = config or PlacementConfig()
    chunks: list[FloatArray] = []
    for frame in frames:
        raw = frame.points_world.reshape(-1, 3)
        ok = np.isfinite(raw[:, 0]) & (raw[:, 2] > c.min_height) & (raw[:, 2] < c.max_height)
        pts: FloatArray = raw[ok].astype(float)
        if len(pts) and exclude:
            pts = pts[~inside_any_box(pts, exclude)]
        if len(pts):
            pts = pts[points_in_convex_polygon(pts[:, :2], region, margin=c.region_margin)]
        chunks.append(pts)
    pts = np.concatenate(chunks) if chunks else np.zeros((0, 3))
    if len(pts) < c.min_points:
        _log.info("placement: %d points near the crossing, too few to see an object", len(pts))
        return None
    # The largest blob in xy (a 2 cm raster), so that stray points do not stretch the box.
    xy = pts[:, :2]
    lo = xy.min(axis=0)
    cells = np.floor((xy - lo) / 0.02).astype(int)
    img = np.zeros(cells.max(axis=0)[::-1] + 1, dtype=np.uint8)
    img[cells[:, 1], cells[:, 0]] = 1
    n, labels = cv2.connectedComponents(cv2.morphologyEx(img, cv2.MORPH_CLOSE, np.ones((3, 3), np.uint8)))
    lab = labels[cells[:, 1], cells[:, 0]]
    counts = np.bincount(lab.ravel(), minlength=n)
    counts[0] = 0
    keep = lab == int(np.argmax(counts))
    xy, z = xy[keep], pts[keep, 2]
    (cx, cy), (w, h), angle = cv2.minAreaRect(xy.astype(np.float32))
    yaw = math.radians(angle)
    length, width = float(w), float(h)
    if width > length:
        length, width, yaw = width, length, yaw + math.pi / 2
    yaw = (yaw + math.pi / 2) % math.pi - math.pi / 2
    top = float(np.median(z))
    spread = float(np.percentile(z, 95) - np.percentile(z, 5))
    return PlacedObject((float(cx), float(cy)), yaw, length, width, top, spread, len(xy))


def check_placement(
    placed: PlacedObject,
    obstruction: Sequence[Sequence[float]],
    crossing_yaw: float,
    min_width: float,
    bearing_margin: float,
    config: PlacementConfig | None = None,
) -> PlacementCheck:
    """Does ``placed`` bridge (or cover) the ``obstruction`` polygon for a robot crossing at
    heading ``crossing_yaw`` [rad]?

    The robot drives along whichever of the object's axes is nearer the crossing heading
    (``u``). The wheel strip ``|v| <= min_width / 2`` must hold the part of the obstruction
    it crosses with at least ``bearing_margin`` of object on both sides along ``u``; the
    object must be ``min_width`` wide across ``u`` and lie flat.
    """
    c = config or PlacementConfig()
    reasons = []
    along, across, u_yaw = placed.length, placed.width, placed.yaw
    if abs(math.cos(crossing_yaw - placed.yaw)) < abs(math.sin(crossing_yaw - placed.yaw)):
        along, across, u_yaw = placed.width, placed.length, placed.yaw + math.pi / 2
    local = _to_local(placed.center_xy, u_yaw, np.asarray(obstruction, dtype=float))
    strip = _clip_to_strip(local, min_width / 2)
    if across + 1e-9 < min_width:
        reasons.append(
            f"the object is {across:.2f} m wide across the crossing, less than the {min_width:.2f} m the wheels need"
        )
    if placed.tilt_spread > c.max_tilt_spread:
        reasons.append(f"the object does not lie flat (its top varies by {placed.tilt_spread:.3f} m)")
    if strip is None:
        reasons.append("the object does not cross the obstruction")
        return PlacementCheck(False, tuple(reasons), -math.inf, -math.inf)
    u0, u1 = float(strip[:, 0].min()), float(strip[:, 0].max())
    near = u0 + along / 2  # object beyond the obstruction's -u side
    far = along / 2 - u1
    if u1 < -along / 2 or u0 > along / 2:
        reasons.append("the object does not cross the obstruction")
        return PlacementCheck(False, tuple(reasons), near, far)
    for side, m in (("one", near), ("the other", far)):
        if m < bearing_margin - 1e-6:
            reasons.append(
                f"on {side} side only {m:.2f} m of object rests beyond the obstruction (needs {bearing_margin:.2f} m)"
            )
    return PlacementCheck(not reasons, tuple(reasons), near, far)


def _to_local(center: tuple[float, float], yaw: float, pts: FloatArray) -> FloatArray:
    c, s = math.cos(yaw), math.sin(yaw)
    d = pts - np.asarray(center)
    return np.column_stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]])


def _clip_to_strip(poly: FloatArray, half_width: float) -> FloatArray | None:
    """The convex polygon clipped to ``|v| <= half_width`` (Sutherland-Hodgman), or None."""
    out = poly
    for sign in (1.0, -1.0):
        pts = []
        n = len(out)
        for i in range(n):
            a, b = out[i], out[(i + 1) % n]
            ina, inb = sign * a[1] <= half_width, sign * b[1] <= half_width
            if ina:
                pts.append(a)
            if ina != inb:
                t = (sign * half_width - a[1]) / (b[1] - a[1])
                pts.append(a + t * (b - a))
        if len(pts) < 3:
            return None
        out = np.array(pts)
    return out


def traversable_polygon(placed: PlacedObject, config: PlacementConfig | None = None) -> FloatArray:
    """The region a verified placement makes drivable: its rectangle shrunk by ``erode``."""
    c = config or PlacementConfig()
    return rectangle_corners(placed.center_xy, (placed.length - 2 * c.erode, placed.width - 2 * c.erode), placed.yaw)


def mark_traversable(costmap: LayeredCostmap, polygon: ArrayLike) -> int:
    """Make the cells whose centres lie in the convex ``polygon`` drivable (the traversable
    override) and clear the obstacle marks there: they are the placed object itself, seen
    while it was carried or falling. Returns how many obstruction cells became drivable."""
    grid = costmap.grid
    xs, ys = grid.cell_centers()
    inside = points_in_convex_polygon(np.column_stack([xs.ravel(), ys.ravel()]), polygon).reshape(grid.shape)
    newly = int(np.count_nonzero(inside & (costmap.obstructions > 0) & ~costmap.traversable))
    costmap.traversable |= inside
    costmap.obstacles &= ~inside
    return newly
