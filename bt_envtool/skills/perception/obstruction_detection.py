"""Per-frame detection of ground obstructions (paper IV-A): holes and spills.

Colour and geometry are fused per pixel on a strided copy of the frame:

* **hole**: a pixel whose 3-D point lies below the floor (``z < -below_floor_tol``), a
  negative obstacle, whatever its colour. Darkness (HSV V below a threshold) only raises
  the confidence. The opening polygon is the convex hull of (a) where the camera rays
  through those points cross z = 0 (every ray that reaches below the floor passed through
  the opening: this gives the near edge and the sides exactly) and (b) the xy of the
  points that lie within ``rim_reach`` of their own ray's crossing: the pit walls just
  under the far rim, which stand exactly under the far edge (the crossings fall short of
  it by about ``below_floor_tol`` times the ray's run over its drop). Points deeper down a
  side wall are left out: where something stands over the pit's edge (a corridor wall
  across a collapsed floor) the camera sees the pit wall beneath it, and its xy would put
  the edge under that wall, beyond the part of the opening that can be seen and reached.
  Both sets lie inside the true opening, so the estimate only grows towards the truth as
  views add up; this fixes the far-edge error of projecting dark pixels onto the floor
  plane (the pit wall's top band shows floor colour inside the hole).
* **spill**: a pixel that matches the spill colour (dark, saturated, brownish hue in
  HSV) AND lies at floor height (``|z| <= floor_tol``). Its polygon is the convex hull of
  the points' xy.

Masks are cleaned with a morphological opening and split into 8-connected components;
tiny components are dropped. Each polygon is then measured on the full-resolution pixels
along its component's outline (one strided pixel either side): a convex outline depends
only on them, and the strided samples alone fall up to a stride short of every edge
(~3 cm on the floor along the view at 3 m). Points inside self-filter boxes (the robot's
arms, a carried board) and beyond ``max_range`` are ignored.

Units: metres, seconds; HSV hue in degrees [0, 360), saturation and value in [0, 1].
"""

from __future__ import annotations

import functools
import logging
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from bt_envtool.geometry import polygon_area
from bt_envtool.robot import CameraFrame
from bt_envtool.skills.perception.boxes import OrientedBox, inside_any_box
from bt_envtool.skills.perception.frame_points import FramePoints
from bt_envtool.skills.perception.observations import ObstructionKind, ObstructionObservation, frame_problem
from bt_envtool.skills.perception.polygons import convex_hull_xy

logger = logging.getLogger(__name__)

__all__ = [
    "DetectionConfig",
    "HoleClassConfig",
    "HsvThreshold",
    "ObstructionObservation",
    "SpillClassConfig",
    "detect_obstructions",
]


def _check(condition: bool, message: str) -> None:
    if not condition:
        raise ValueError(message)


@dataclass(frozen=True)
class HsvThreshold:
    """A box in HSV space. Hue [deg] may wrap (``hue_min > hue_max`` means through 0)."""

    hue_min: float = 0.0
    hue_max: float = 360.0
    sat_min: float = 0.0
    sat_max: float = 1.0
    val_min: float = 0.0
    val_max: float = 1.0

    def __post_init__(self) -> None:
        _check(
            0.0 <= self.hue_min <= 360.0 and 0.0 <= self.hue_max <= 360.0, f"hue bounds must lie in [0, 360]: {self}"
        )
        _check(
            0.0 <= self.sat_min <= self.sat_max <= 1.0, f"saturation bounds must satisfy 0 <= min <= max <= 1: {self}"
        )
        _check(0.0 <= self.val_min <= self.val_max <= 1.0, f"value bounds must satisfy 0 <= min <= max <= 1: {self}")

    def matches(self, hsv: NDArray[np.uint8]) -> NDArray[np.bool_]:
        """Mask of an OpenCV HSV image (H in [0, 180), S and V in [0, 255]) inside the box.

        Each channel's test is looked up in a table of its 256 values (:meth:`channel_tables`)."""
        hue, sat, val = self.channel_tables()
        return np.asarray(hue[hsv[..., 0]] & sat[hsv[..., 1]] & val[hsv[..., 2]])

    def channel_tables(self) -> tuple[NDArray[np.bool_], NDArray[np.bool_], NDArray[np.bool_]]:
        """For each channel value 0..255 (H, S, V in OpenCV's units), whether it passes the
        box's test on that channel; the box holds a pixel when all three pass. The tests
        read the value as float32 degrees (2 H) or fraction (S / 255, V / 255)."""
        return _channel_tables(self)


@functools.lru_cache(maxsize=32)
def _channel_tables(box: HsvThreshold) -> tuple[NDArray[np.bool_], NDArray[np.bool_], NDArray[np.bool_]]:
    values = np.arange(256, dtype=np.uint8).astype(np.float32)
    h, s, v = values * 2.0, values / 255.0, values / 255.0
    sat = (s >= box.sat_min) & (s <= box.sat_max)
    val = (v >= box.val_min) & (v <= box.val_max)
    hue = np.ones(256, dtype=bool)
    if box.hue_min <= box.hue_max:
        if box.hue_min > 0.0 or box.hue_max < 360.0:
            hue = (h >= box.hue_min) & (h <= box.hue_max)
    else:
        hue = (h >= box.hue_min) | (h <= box.hue_max)
    for table in (hue, sat, val):
        table.setflags(write=False)
    return hue, sat, val


@dataclass(frozen=True)
class HoleClassConfig:
    """Hole pixels: points more than ``below_floor_tol`` [m] below the floor. ``dark`` is
    the colour a pit is expected to have; matching it raises confidence, it is not required.
    ``rim_reach`` [m]: a point's own xy joins the outline only this close to where its ray
    crossed the floor (the pit wall under the far rim; see the module docstring).

    The tolerance trades robustness against corner accuracy: a ray grazing a corner of the
    opening meets the pit's side wall just below the rim, and is lost when that point is
    less than the tolerance deep (about ``2 * tol`` of the corner is cut from a 1.3 m high
    camera 2.5 m away), and the far edge falls short by the tolerance times the ray's run
    over its drop (1 cm -> 2.7 cm from 3.5 m). The tolerance grows with the depth d along
    the optical axis as ``below_floor_tol + below_floor_growth * d^2`` [m], as a Kinect's
    noise does: on a frame cleaned by :mod:`~bt_envtool.skills.perception.depth_filter`
    the floor's points lie within ~3.5 mm (1 in 1000) of z = 0 at 2 m, ~7 mm at 3.5 m and
    ~10 mm at 5 m; the tolerance is 6, 8 and 11 mm there, which keeps the far edge within
    ~2.2 cm at 3.5 m.
    """

    below_floor_tol: float = 0.005
    below_floor_growth: float = 0.00025  # [m per m^2 of depth] see above
    rim_reach: float = 0.03  # [m] see the module docstring
    # SAPIEN's lit pits measure V ~0.16-0.19; 0.3 leaves room for brighter lighting.
    dark: HsvThreshold = field(default_factory=lambda: HsvThreshold(val_max=0.3))
    min_pixels: int = 30  # sampled pixels after cleaning
    min_area: float = 0.005  # [m^2]

    def __post_init__(self) -> None:
        _check(self.below_floor_tol > 0.0 and math.isfinite(self.below_floor_tol), "hole below_floor_tol must be > 0")
        _check(self.rim_reach >= 0.0 and math.isfinite(self.rim_reach), "hole rim_reach must be >= 0")
        _check(self.below_floor_growth >= 0.0, "hole below_floor_growth must be >= 0")
        _check(self.min_pixels >= 1, "hole min_pixels must be >= 1")
        _check(self.min_area >= 0.0, "hole min_area must be >= 0")


@dataclass(frozen=True)
class SpillClassConfig:
    """Spill pixels: colour inside ``color`` AND a point within ``floor_tol`` [m] of z = 0.

    The default colour box takes the scenes' oil, RGB ~(0.08, 0.07, 0.03): hue ~48 deg,
    saturation ~0.6, very dark; it is widened to survive shading and an sRGB transfer
    (which lifts V to ~0.3 and lowers S to ~0.4). Light-grey floor (S ~ 0) never matches.
    """

    floor_tol: float = 0.01
    color: HsvThreshold = field(
        default_factory=lambda: HsvThreshold(hue_min=15.0, hue_max=75.0, sat_min=0.25, val_max=0.45)
    )
    min_pixels: int = 30
    min_area: float = 0.005  # [m^2]

    def __post_init__(self) -> None:
        _check(self.floor_tol > 0.0 and math.isfinite(self.floor_tol), "spill floor_tol must be > 0")
        _check(self.min_pixels >= 1, "spill min_pixels must be >= 1")
        _check(self.min_area >= 0.0, "spill min_area must be >= 0")


@dataclass(frozen=True)
class DetectionConfig:
    """Per-frame detection settings.

    Attributes:
        stride: find components on every ``stride``-th pixel in each direction (2 keeps
            a 640x480 SAPIEN frame at ~3-6 ms); outlines are measured at full resolution.
        max_range: ignore points farther than this along the optical axis [m]. 4 m, a
            Kinect's rated range: beyond it the depth noise (sigma 2.6 cm at 4 m, 6 cm at
            6 m, along the ray; disparity steps of 4.6 cm at 4 m) puts whole bands of
            floor pixels below the hole threshold at the grazing angles there, and the
            track's union of per-frame outlines kept those bands: a 0.55 m hole measured
            0.66-0.70 m long in a run with the noise on (spill_then_hole).
        opening_px: side of the square kernel of the morphological opening [sampled px];
            1 disables it.
        full_confidence_pixels: pixel count at which the size factor reaches ~63 %.
    """

    hole: HoleClassConfig = field(default_factory=HoleClassConfig)
    spill: SpillClassConfig = field(default_factory=SpillClassConfig)
    stride: int = 2
    max_range: float = 4.0
    opening_px: int = 3
    full_confidence_pixels: float = 150.0

    def __post_init__(self) -> None:
        _check(self.stride >= 1, f"stride must be >= 1, got {self.stride}")
        _check(self.max_range > 0.0, f"max_range must be > 0, got {self.max_range}")
        _check(self.opening_px >= 1, f"opening_px must be >= 1, got {self.opening_px}")
        _check(self.full_confidence_pixels > 0.0, "full_confidence_pixels must be > 0")


def detect_obstructions(
    frame: CameraFrame,
    config: DetectionConfig | None = None,
    exclude: Sequence[OrientedBox] = (),
    points: FramePoints | None = None,
) -> list[ObstructionObservation]:
    """Holes and spills visible in one frame, as world-frame polygons.

    Args:
        frame: the RGB-D frame.
        config: thresholds (defaults: :class:`DetectionConfig`).
        exclude: self-filter boxes; points inside them are ignored.
        points: the frame's points prepared for these boxes (any grid;
            :func:`~bt_envtool.skills.perception.frame_points.prepare_frame_points`): its
            ``robot`` mask replaces the box test. None, or prepared for another frame or
            other boxes: the boxes are tested here.

    Returns:
        One :class:`ObstructionObservation` per cleaned connected component; empty (with a
        logged warning) when the frame is unusable.
    """
    cfg = config or DetectionConfig()
    prepared = points is not None and points.matches(frame, None, exclude)
    problem = points.problem if points is not None and prepared else frame_problem(frame)
    if problem is None and np.asarray(frame.rgb).dtype != np.uint8:
        problem = f"rgb must be uint8, got {np.asarray(frame.rgb).dtype}"
    if problem is not None:
        logger.warning("obstruction detection skipped: %s", problem)
        return []
    s = cfg.stride
    full = np.asarray(frame.points_world, dtype=np.float32)
    if points is not None and prepared:
        robot_image = points.robot.reshape(full.shape[:2])

        def robot(rows: Any, cols: Any) -> NDArray[np.bool_]:
            return np.asarray(robot_image[rows, cols])
    else:

        def robot(rows: Any, cols: Any) -> NDArray[np.bool_]:
            return inside_any_box(full[rows, cols], exclude)

    sampled = full[::s, ::s]
    every = slice(None, None, s)
    masks = _class_masks(
        sampled, np.asarray(frame.depth[::s, ::s]), np.asarray(frame.rgb[::s, ::s]), cfg, robot(every, every)
    )
    out: list[ObstructionObservation] = []
    for kind in ("hole", "spill"):
        out.extend(_components(kind, masks, sampled, frame, cfg, robot))
    return out


# Which of the full-resolution pixels at (rows, cols) (index arrays or slices) hold a point
# inside a self-filter box.
_RobotMask = Callable[[Any, Any], NDArray[np.bool_]]


@dataclass(frozen=True, eq=False)
class _ClassMasks:
    """Per-pixel class masks of an image (or of a gathered list of pixels)."""

    hole: NDArray[np.bool_]
    spill: NDArray[np.bool_]
    dark: NDArray[np.bool_]

    def of(self, kind: ObstructionKind) -> NDArray[np.bool_]:
        return self.hole if kind == "hole" else self.spill


def _class_masks(
    points: NDArray[np.float32],
    depth: NDArray[np.float32],
    rgb: NDArray[np.uint8],
    cfg: DetectionConfig,
    robot: NDArray[np.bool_],
) -> _ClassMasks:
    """Hole, spill and dark masks of pixels given as (..., 3) points, (...) depths, (..., 3)
    colours and (...) self-filter hits: an image, or a list of pixels shaped (N, 1)."""
    z = points[..., 2]
    valid = np.isfinite(z) & (depth > 0) & (depth <= cfg.max_range) & ~robot
    hsv: NDArray[np.uint8] = np.asarray(cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2HSV))
    with np.errstate(invalid="ignore"):
        below = valid & (z < -(cfg.hole.below_floor_tol + cfg.hole.below_floor_growth * depth * depth))
        at_floor = valid & (np.abs(z) <= cfg.spill.floor_tol)
    return _ClassMasks(below, at_floor & cfg.spill.color.matches(hsv), cfg.hole.dark.matches(hsv))


def _components(
    kind: ObstructionKind,
    masks: _ClassMasks,
    points: NDArray[np.float32],
    frame: CameraFrame,
    cfg: DetectionConfig,
    robot: _RobotMask,
) -> list[ObstructionObservation]:
    """Clean a class mask (on the strided image), split it into components and measure each."""
    mask = masks.of(kind)
    if not mask.any():
        return []
    m = mask.astype(np.uint8)
    if cfg.opening_px > 1:
        kernel = np.ones((cfg.opening_px, cfg.opening_px), np.uint8)
        m = np.asarray(cv2.morphologyEx(m, cv2.MORPH_OPEN, kernel), dtype=np.uint8)
    n_labels, labels, stats, _ = cv2.connectedComponentsWithStats(m, connectivity=8)
    class_cfg = cfg.hole if kind == "hole" else cfg.spill
    height, width = mask.shape
    camera = frame.camera_position
    out: list[ObstructionObservation] = []
    for label in range(1, n_labels):
        x0, y0, w, h, n_px = (int(v) for v in stats[label])
        if n_px < class_cfg.min_pixels:
            continue
        sub = labels[y0 : y0 + h, x0 : x0 + w] == label
        # The polygon is convex: the component's outline pixels decide it, read at full
        # resolution; its inner pixels (between their neighbours) add nothing.
        pts = _outline_at_full_resolution(kind, sub, (x0, y0), frame, cfg, robot) if cfg.stride > 1 else None
        if pts is None or len(pts) < 3:
            pts = points[y0 : y0 + h, x0 : x0 + w][sub].astype(np.float64)
        polygon = _outline_polygon(kind, pts, camera, cfg)
        if len(polygon) < 3:
            continue
        area = polygon_area(polygon)
        if area < class_cfg.min_area:
            continue
        clipped = _clipped_fraction(sub, x0, y0, width, height)
        size_factor = 1.0 - math.exp(-n_px / cfg.full_confidence_pixels)
        confidence = size_factor * (1.0 - 0.5 * clipped)
        if kind == "hole":
            dark_share = float(masks.dark[y0 : y0 + h, x0 : x0 + w][sub].mean())
            confidence *= 0.75 + 0.25 * dark_share
        out.append(
            ObstructionObservation(
                kind=kind,
                polygon=polygon,
                area=area,
                confidence=float(np.clip(confidence, 0.0, 1.0)),
                n_pixels=n_px,
                clipped_fraction=clipped,
                stamp=frame.stamp,
            )
        )
    return out


def _outline_polygon(
    kind: ObstructionKind, pts: NDArray[np.float64], camera: NDArray[np.float64], cfg: DetectionConfig
) -> NDArray[np.float64]:
    """Convex outline (M, 2) [m] of one component's (N, 3) points (see the module docstring)."""
    if kind == "spill":
        return convex_hull_xy(pts[:, :2])
    # Where each ray from the camera through a point below the floor crossed z = 0.
    t = camera[2] / (camera[2] - pts[:, 2])
    crossings = camera[:2] + t[:, None] * (pts[:, :2] - camera[:2])
    run = pts[:, :2] - crossings
    rim = run[:, 0] ** 2 + run[:, 1] ** 2 <= cfg.hole.rim_reach**2
    return convex_hull_xy(np.vstack([pts[rim, :2], crossings]))


def _outline_at_full_resolution(
    kind: ObstructionKind,
    sub: NDArray[np.bool_],
    corner: tuple[int, int],
    frame: CameraFrame,
    cfg: DetectionConfig,
    robot: _RobotMask,
) -> NDArray[np.float64]:
    """(K, 3) points [m] of the class among the full-resolution pixels along a strided
    component's outline (one strided pixel either side of it).

    The strided mask finds and cleans components cheaply, but its samples fall up to a
    stride short of every edge: at 3 m that is ~3 cm on the floor along the view. Only the
    outline matters for a convex polygon, so only there are all pixels read.
    """
    s = cfg.stride
    x0, y0 = corner
    kernel = np.ones((3, 3), np.uint8)
    padded = cv2.copyMakeBorder(sub.astype(np.uint8), 1, 1, 1, 1, cv2.BORDER_CONSTANT, value=0)
    band = cv2.dilate(padded, kernel) > cv2.erode(padded, kernel)
    rows, cols = np.nonzero(band)
    # Each strided pixel (r, c) stands for the full pixels s*r .. s*r + s - 1 (each axis).
    offsets = np.arange(s)
    full_r = ((rows - 1 + y0) * s)[:, None, None] + offsets[None, :, None]
    full_c = ((cols - 1 + x0) * s)[:, None, None] + offsets[None, None, :]
    full_r, full_c = np.broadcast_arrays(full_r, full_c)
    height, width = frame.depth.shape
    ok = (full_r >= 0) & (full_r < height) & (full_c >= 0) & (full_c < width)
    fr, fc = full_r[ok], full_c[ok]
    pts = np.asarray(frame.points_world[fr, fc], dtype=np.float32)[:, None, :]
    masks = _class_masks(
        pts,
        np.asarray(frame.depth[fr, fc])[:, None],
        np.asarray(frame.rgb[fr, fc])[:, None, :],
        cfg,
        robot(fr, fc)[:, None],
    )
    return np.asarray(pts[masks.of(kind)[:, 0], 0], dtype=np.float64)


def _clipped_fraction(sub: NDArray[np.bool_], x0: int, y0: int, width: int, height: int) -> float:
    """Share of a component's outline that runs along the image border."""
    h, w = sub.shape
    on_border = 0
    if y0 == 0:
        on_border += int(sub[0].sum())
    if y0 + h == height:
        on_border += int(sub[-1].sum())
    if x0 == 0:
        on_border += int(sub[:, 0].sum())
    if x0 + w == width:
        on_border += int(sub[:, -1].sum())
    if on_border == 0:
        return 0.0
    contours, _ = cv2.findContours(sub.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    perimeter = max(sum(len(c) for c in contours), 1)
    return float(min(1.0, on_border / perimeter))
