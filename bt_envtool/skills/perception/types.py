"""Small types and helpers shared by the perception skills.

* :class:`OrientedBox`: a world-frame box used as a self filter (the robot's arms, a
  carried board): points inside any such box are ignored by every function that turns
  camera points into map knowledge. :func:`robot_self_filter` makes the robot's own.
* :class:`CandidateQuery`: the duck-typed object-search query (``AffordanceQuery`` in
  :mod:`bt_envtool.skills.affordance.inverse_affordance` satisfies it without being imported here).
* :class:`ObjectMeasurement`: what candidate evaluation reads from a cluster or a fused
  candidate; :class:`ObjectCluster` (one view) and :class:`Candidate` (fused) provide it.
* :class:`ObstructionObservation`: one hole or spill seen in one frame.
* Frame validation (:func:`frame_problem`) and convex-polygon helpers.

Dataclasses that hold numpy arrays compare by identity (``eq=False``).

Units: metres, radians. Frame: world, x/y on the floor, z up; the floor is z = 0.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal, Protocol, runtime_checkable

import cv2
import numpy as np
from numpy.typing import ArrayLike

from bt_envtool.geometry import (
    BoolArray,
    FloatArray,
    Pose2D,
    convex_polygons_overlap,
    counter_clockwise,
    points_in_convex_polygon,
    rectangle_corners,
)
from bt_envtool.robot import CameraFrame

ObstructionKind = Literal["hole", "spill"]
RestsOn = Literal["floor", "support"]
CandidateStatus = Literal["present", "missing"]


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


@dataclass(frozen=True)
class SelfFilterConfig:
    """Sizes of the robot's self-filter boxes (:func:`robot_self_filter`) [m].

    Attributes:
        base_size: the base box (x, y, z extents), centred on the base and standing on
            the floor: the PR2's 0.67 m square base, its torso, shoulders and tucked arms
            (the camera sees the base top, ~0.35 m high, at steep tilts, and the shoulders
            and upper arms when it pans far round).
        grip_margin: the carried box grows by this on every side: the fingers and wrists
            holding its edges.
        shoulder_height: top of the arms box (the shoulders with the torso down, plus room).
    """

    base_size: tuple[float, float, float] = (0.70, 0.70, 1.5)
    grip_margin: float = 0.10
    shoulder_height: float = 1.0

    def __post_init__(self) -> None:
        if len(self.base_size) != 3 or min(self.base_size) <= 0.0:
            raise ValueError(f"base_size must be three positive extents, got {self.base_size}")
        if self.grip_margin < 0.0 or self.shoulder_height <= 0.0:
            raise ValueError("grip_margin must be >= 0 and shoulder_height > 0")


def robot_self_filter(
    base_pose: Pose2D, carried: OrientedBox | None = None, config: SelfFilterConfig | None = None
) -> list[OrientedBox]:
    """World boxes around the robot's own body, for the ``exclude`` argument of the
    perception skills: points inside them are the robot, not the world.

    Always the base box (:attr:`SelfFilterConfig.base_size`, around the base centre). With a
    ``carried`` object (its world box, e.g. ``Candidate.as_box()`` moved to where the
    grippers hold it) also that box grown by ``grip_margin`` (the grippers on its edges),
    and an arms box: in the base frame, the span from the base centre to the far side of
    the grown carried box, as wide as the wider of the two, from the grown box's bottom up
    to ``shoulder_height`` (the forearms reaching out to the grip). Floor points inside it
    are lost while a board is held low, which only hides floor, never invents any.
    """
    cfg = config or SelfFilterConfig()
    sx, sy, sz = cfg.base_size
    boxes = [OrientedBox.in_base_frame(base_pose, (0.0, 0.0, sz / 2), (sx, sy, sz))]
    if carried is None:
        return boxes
    m = cfg.grip_margin
    grown = OrientedBox(
        carried.center, (carried.size[0] + 2 * m, carried.size[1] + 2 * m, carried.size[2] + 2 * m), carried.yaw
    )
    boxes.append(grown)
    corners = rectangle_corners(grown.center[:2], grown.size[:2], grown.yaw)
    local = np.array([base_pose.to_local(c) for c in corners])
    x0, x1 = 0.0, max(float(local[:, 0].max()), 0.0)
    y0, y1 = min(float(local[:, 1].min()), -sy / 2), max(float(local[:, 1].max()), sy / 2)
    z0 = max(grown.center[2] - grown.size[2] / 2, 0.0)
    z1 = max(cfg.shoulder_height, z0)
    if x1 > x0:
        boxes.append(
            OrientedBox.in_base_frame(
                base_pose, ((x0 + x1) / 2, (y0 + y1) / 2, (z0 + z1) / 2), (x1 - x0, y1 - y0, z1 - z0)
            )
        )
    return boxes


@runtime_checkable
class CandidateQuery(Protocol):
    """What object search needs to know about a suitable object (inverse affordance).

    Lengths [m], mass [kg]. ``min_*`` are what the obstruction demands; ``max_*`` are what
    the robot can manipulate. ``require_flat_top``: the top must be a plane (to drive on).
    """

    @property
    def min_length(self) -> float: ...

    @property
    def min_width(self) -> float: ...

    @property
    def max_thickness(self) -> float: ...

    @property
    def max_length(self) -> float: ...

    @property
    def max_width(self) -> float: ...

    @property
    def max_mass(self) -> float: ...

    @property
    def require_flat_top(self) -> bool: ...


class ObjectMeasurement(Protocol):
    """What candidate evaluation reads from a measured object (a cluster or a candidate)."""

    @property
    def center_xy(self) -> tuple[float, float]: ...  # [m]

    @property
    def length(self) -> float: ...  # longer top-face extent [m]

    @property
    def width(self) -> float: ...  # shorter top-face extent [m]

    @property
    def thickness(self) -> float: ...  # [m]

    @property
    def flatness_rms(self) -> float: ...  # top-face plane-fit residual RMS [m]

    @property
    def rests_on(self) -> RestsOn: ...


@dataclass(frozen=True, eq=False)
class ObstructionObservation:
    """One obstruction seen in one frame.

    Attributes:
        kind: ``"hole"`` (a negative obstacle) or ``"spill"`` (a dark patch flush with the floor).
        polygon: (M, 2) convex, counter-clockwise, world xy [m].
        area: polygon area [m^2].
        confidence: in [0, 1]; grows with the pixel count, shrinks with border clipping.
        n_pixels: supporting (sampled) pixels after mask cleaning.
        clipped_fraction: share in [0, 1] of the component's outline on the image border.
        stamp: frame time [s].
    """

    kind: ObstructionKind
    polygon: FloatArray
    area: float
    confidence: float
    n_pixels: int
    clipped_fraction: float
    stamp: float

    @property
    def centroid(self) -> FloatArray:
        """Mean of the polygon's vertices [m] (enough for association)."""
        return np.asarray(self.polygon.mean(axis=0), dtype=float)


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


@dataclass(frozen=True, eq=False)
class ObjectCluster(TopFaceBox):
    """One object measured in one frame.

    Attributes:
        center_xy: centre of the top-face rectangle [m].
        yaw: direction of the length axis [rad], in [-pi/2, pi/2).
        length, width: top-face extents [m], length >= width.
        thickness: top to bottom [m].
        top_height: z of the top face [m]; the bottom is at ``top_height - thickness``.
        flatness_rms: plane-fit residual RMS of the top face [m].
        tilt: angle of the top face's normal from vertical [rad].
        rests_on: ``"floor"`` or ``"support"``; ``support_height`` is the support's top [m]
            (0 for the floor).
        top_hull: (M, 2) convex hull of the top face's points [m] (for fusion).
        n_points, n_top_points: points of the object and of its top face.
        clipped: the cluster touches the image border (maybe partly seen).
        stamp: frame time [s].
    """

    center_xy: tuple[float, float]
    yaw: float
    length: float
    width: float
    thickness: float
    top_height: float
    flatness_rms: float
    tilt: float
    rests_on: RestsOn
    support_height: float
    top_hull: FloatArray
    n_points: int
    n_top_points: int
    clipped: bool
    stamp: float

    @property
    def volume(self) -> float:
        """Bounding-box volume [m^3]."""
        return self.length * self.width * self.thickness


@dataclass(frozen=True, eq=False)
class Candidate(TopFaceBox):
    """An object fused over the views that saw it (see ``candidates.CandidateTracker``).

    Attributes as in :class:`ObjectCluster`, plus:
        candidate_id: stable id (ints from 1).
        views: frames that contributed since it was last (re-)found.
        status: ``"present"``, or ``"missing"`` once its place was seen empty.
        moves: how often it was re-found elsewhere after going missing.
        first_seen, last_seen: stamps [s].
    """

    candidate_id: int
    center_xy: tuple[float, float]
    yaw: float
    length: float
    width: float
    thickness: float
    top_height: float
    flatness_rms: float
    rests_on: RestsOn
    support_height: float
    top_hull: FloatArray
    views: int
    status: CandidateStatus
    moves: int
    first_seen: float
    last_seen: float

    def as_box(self) -> OrientedBox:
        """The object's bounding box in the world (e.g. for a self filter once carried)."""
        z = self.top_height - self.thickness / 2
        return OrientedBox(
            (self.center_xy[0], self.center_xy[1], z), (self.length, self.width, self.thickness), self.yaw
        )


# --- frames -------------------------------------------------------------------------
def frame_problem(frame: CameraFrame) -> str | None:
    """Why a frame cannot be used (one sentence), or None when it can.

    Checks: non-empty images, consistent shapes, at least one pixel with a depth return
    and a finite world point.
    """
    depth = np.asarray(frame.depth)
    points = np.asarray(frame.points_world)
    rgb = np.asarray(frame.rgb)
    if depth.size == 0 or points.size == 0 or rgb.size == 0:
        return "empty frame (no pixels)"
    if depth.ndim != 2 or points.shape != (*depth.shape, 3) or rgb.shape != (*depth.shape, 3):
        return f"inconsistent frame shapes: rgb {rgb.shape}, depth {depth.shape}, points {points.shape}"
    if not np.all(np.isfinite(np.asarray(frame.camera_to_world, dtype=float))):
        return "camera pose is not finite"
    if not np.any(frame.valid_mask()):
        return "no valid depth in frame (all zero depth or NaN points)"
    return None


# --- convex polygons ----------------------------------------------------------------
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
