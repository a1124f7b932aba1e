"""Candidate objects for tool use (paper IV-C): clusters from a frame, their measurement,
rejection and scoring against a query, and fusion across views.

**Clusters** (:func:`find_object_clusters`). A frame's world points lose the floor
(``z <= floor_tol``, which also drops everything below the floor), points the static map
explains (cells within ``static_margin_cells`` of static-occupied ones), points out of
range or too high, and self-filter boxes. The rest is voxelised (``voxel_size``) and split
into 26-connected components of occupied voxels (sparse: neighbours found with
``np.searchsorted`` on voxel keys, components with ``scipy.sparse.csgraph``).

**Measurement** (per component). A board lying on a pedestal is one connected blob; the
object is its *highest flat layer*: the highest 1 cm height bin holding at least
``layer_fraction`` of the fullest bin. Points within ``top_band`` of that height are the
top face: their minimum-area rectangle gives length >= width, yaw and centre; a plane fit
(with outlier rejection) gives the top's flatness RMS. A camera above an object sees its
sides only along the top's outline, so the points within ``edge_band`` of the outline
that form a vertical chain down from the top (no gap above ``side_gap``) are its side
faces: the lowest of them is its bottom, hence the thickness. What lies below the bottom
inside the footprint is what it rests on: the floor when the bottom is within
``floor_contact_tol`` of z = 0, else a support whose top is at the object's bottom. Points
outside the footprint are measured again as further objects.

Units: metres, radians, kilograms; world frame, floor at z = 0.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Generic, TypeVar

import cv2
import numpy as np
from numpy.typing import NDArray
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from bt_envtool.geometry import FloatArray, convex_polygons_overlap, points_in_convex_polygon, wrap_angle
from bt_envtool.robot import CameraFrame
from bt_envtool.skills.map.grid import GridSpec
from bt_envtool.skills.perception.boxes import OrientedBox, inside_any_box
from bt_envtool.skills.perception.observations import (
    Candidate,
    CandidateQuery,
    CandidateStatus,
    ObjectCluster,
    ObjectMeasurement,
    RestsOn,
    frame_problem,
)
from bt_envtool.skills.perception.polygons import convex_hull_xy
from bt_envtool.skills.perception.scanned_space import cell_indices, static_explained

logger = logging.getLogger(__name__)

# Voxel grids up to this many cells [count] are labelled through a dense table (8 MB at most).
_DENSE_VOXEL_LIMIT = 4_000_000


@dataclass(frozen=True)
class ClusterConfig:
    """Segmentation and measurement settings. Lengths [m]; counts of points.

    Attributes:
        floor_tol: points up to this height are floor (or below it) and dropped.
        max_height: points at or above this height are dropped.
        max_range: points farther than this along the optical axis (the depth) are dropped.
        static_margin_cells: points within this many cells of static-occupied cells are
            the map's (walls, furniture) and dropped.
        voxel_size: voxel edge for the connectivity of points into objects.
        min_points: smallest object (and blob) kept [points].
        stride: use every ``stride``-th pixel in each direction.
        layer_bin, layer_fraction: height histogram bin and the share of the fullest bin
            that makes a layer "well populated" (the top-face search).
        top_band: points within this of the top layer's height are the top face.
        edge_band: side-face points lie within this of the top face's outline.
        side_gap: a vertical gap larger than this ends a side face (its bottom).
        floor_contact_tol: a bottom this close to z = 0 rests on the floor.
        max_objects_per_cluster: most objects peeled off one connected blob.
    """

    floor_tol: float = 0.015
    max_height: float = 2.0
    max_range: float = 4.5
    static_margin_cells: int = 2
    voxel_size: float = 0.03
    min_points: int = 80
    stride: int = 1
    layer_bin: float = 0.01
    layer_fraction: float = 0.2
    top_band: float = 0.02
    edge_band: float = 0.025
    side_gap: float = 0.02
    floor_contact_tol: float = 0.04
    max_objects_per_cluster: int = 3

    def __post_init__(self) -> None:
        positive = (
            *("floor_tol", "max_height", "max_range", "voxel_size"),
            *("layer_bin", "top_band", "edge_band", "side_gap"),
        )
        for name in positive:
            value = getattr(self, name)
            if not (value > 0.0 and math.isfinite(value)):
                raise ValueError(f"ClusterConfig.{name} must be a positive finite number, got {value}")
        if not 0.0 < self.layer_fraction <= 1.0:
            raise ValueError(f"ClusterConfig.layer_fraction must lie in (0, 1], got {self.layer_fraction}")
        if self.static_margin_cells < 0 or self.floor_contact_tol < 0.0:
            raise ValueError("static_margin_cells and floor_contact_tol must be >= 0")
        if self.min_points < 3 or self.stride < 1 or self.max_objects_per_cluster < 1:
            raise ValueError("min_points must be >= 3, stride and max_objects_per_cluster >= 1")


def find_object_clusters(
    frame: CameraFrame,
    grid: GridSpec,
    static: NDArray[np.bool_],
    config: ClusterConfig | None = None,
    exclude: Sequence[OrientedBox] = (),
) -> list[ObjectCluster]:
    """Objects the map does not explain in one frame, measured (see the module docstring).

    Args:
        frame: the RGB-D frame.
        grid, static: the a-priori occupancy map (``LayeredCostmap.grid`` / ``.static``).
        config: settings (defaults: :class:`ClusterConfig`).
        exclude: self-filter boxes; points inside them are ignored.
    """
    cfg = config or ClusterConfig()
    problem = frame_problem(frame)
    if problem is not None:
        logger.warning("candidate search skipped: %s", problem)
        return []
    s = cfg.stride
    h, w = frame.depth.shape
    # Filter in the frame's float32 (a 640x480 frame is 300k points; every pass counts),
    # convert only what is left.
    raw = np.asarray(frame.points_world[::s, ::s]).reshape(-1, 3)
    depth = np.asarray(frame.depth[::s, ::s]).reshape(-1)
    z = raw[:, 2]
    with np.errstate(invalid="ignore"):
        keep = (depth > 0) & (depth <= cfg.max_range) & (z > cfg.floor_tol) & (z < cfg.max_height)
    keep_idx = np.flatnonzero(keep)
    candidates32 = raw[keep_idx]
    cell, inside = cell_indices(grid, candidates32[:, :2])
    explained = static_explained(static, cfg.static_margin_cells).reshape(-1)
    unexplained = inside & ~explained[cell]
    if exclude:
        unexplained &= ~inside_any_box(candidates32, exclude)
    keep_idx = keep_idx[unexplained]
    if len(keep_idx) < cfg.min_points:
        return []
    pts32 = candidates32[unexplained]
    pts = pts32.astype(np.float64)
    strided_height, strided_width = len(range(0, h, s)), len(range(0, w, s))
    row, col = keep_idx // strided_width, keep_idx % strided_width
    border = (row == 0) | (row == strided_height - 1) | (col == 0) | (col == strided_width - 1)
    # Pixel of each point in a strided image padded by one empty column (see _row_ends).
    pixel = row * (strided_width + 1) + col
    pixel_count = strided_height * (strided_width + 1) + 1
    labels = _voxel_components(pts32, cfg.voxel_size)
    measured: list[tuple[ObjectCluster, FloatArray]] = []
    order = np.argsort(labels, kind="stable")
    bounds = np.flatnonzero(np.diff(labels[order])) + 1
    for members in np.split(order, bounds):
        if len(members) >= cfg.min_points:
            blob = _Blob(pts[members], pixel[members], pixel_count)
            measured.extend(_measure_objects(blob, bool(border[members].any()), frame.stamp, cfg))
    return _drop_supports(measured, cfg)


def _drop_supports(measured: list[tuple[ObjectCluster, FloatArray]], cfg: ClusterConfig) -> list[ObjectCluster]:
    """Drop what other objects rest on: a blob whose points lie (>= 80 %) inside a higher
    object's footprint and no higher than its bottom (a pedestal whose upper part the board
    hides, so that it is not even connected to it)."""
    out: list[ObjectCluster] = []
    for i, (cluster, xy) in enumerate(measured):
        supports_other = False
        for j, (other, _) in enumerate(measured):
            if i == j or other.rests_on != "support" or cluster.top_height > other.bottom_height + cfg.side_gap:
                continue
            inside = points_in_convex_polygon(xy, other.footprint, margin=cfg.edge_band)
            if inside.mean() >= 0.8:
                supports_other = True
                break
        if not supports_other:
            out.append(cluster)
    return out


def _voxel_components(pts: NDArray[np.floating], voxel: float) -> NDArray[np.intp]:
    """Label of each point's 26-connected component of occupied voxels."""
    # One contiguous array per axis: reductions over an (N, 3) array's columns are slow.
    ijk = [np.floor(pts[:, k] * (1.0 / voxel)).astype(np.int64) for k in range(3)]
    for axis in ijk:
        axis -= axis.min() - 1  # >= 1 so neighbours never wrap
    span = [int(axis.max()) + 2 for axis in ijk]
    keys = (ijk[0] * span[1] + ijk[1]) * span[2] + ijk[2]
    n_keys = span[0] * span[1] * span[2]
    if n_keys <= _DENSE_VOXEL_LIMIT:
        # A dense occupancy table beats sorting every point (np.unique) several times over.
        occupied = np.zeros(n_keys, dtype=bool)
        occupied[keys] = True
        uniq = np.flatnonzero(occupied)
        lookup = np.zeros(n_keys, dtype=np.intp)
        lookup[uniq] = np.arange(len(uniq))
        inverse = lookup[keys]
    else:
        uniq, inverse = np.unique(keys, return_inverse=True)
    src: list[NDArray[np.intp]] = []
    dst: list[NDArray[np.intp]] = []
    for dx in (-1, 0, 1):
        for dy in (-1, 0, 1):
            for dz in (-1, 0, 1):
                offset = (dx * span[1] + dy) * span[2] + dz
                if offset <= 0:
                    continue  # each undirected pair once
                pos = np.searchsorted(uniq, uniq + offset)
                pos_ok = pos < len(uniq)
                hit = np.flatnonzero(pos_ok)[uniq[pos[pos_ok]] == uniq[pos_ok] + offset]
                src.append(hit)
                dst.append(pos[hit])
    a, b = np.concatenate(src), np.concatenate(dst)
    graph = coo_matrix((np.ones(len(a), dtype=np.int8), (a, b)), shape=(len(uniq), len(uniq)))
    _, voxel_labels = connected_components(graph, directed=False)
    return np.asarray(voxel_labels[inverse.reshape(-1)], dtype=np.intp)


@dataclass(frozen=True, eq=False)
class _Blob:
    """Points (N, 3) [m] of one connected blob, the flat index of each one's pixel in the
    padded strided image, and that image's size [pixels]."""

    points: FloatArray
    pixel: NDArray[np.intp]
    pixel_count: int

    def subset(self, keep: NDArray[np.bool_]) -> _Blob:
        return _Blob(self.points[keep], self.pixel[keep], self.pixel_count)


def _row_ends(pixel: NDArray[np.intp], pixel_count: int) -> NDArray[np.bool_]:
    """Which of a set of pixels lack a left or right neighbour in the set.

    A pixel with both neighbours in the set sees a point between theirs (a row of pixels is
    a line on a plane, and a projective map keeps points between their neighbours), so
    it cannot be a convex-hull vertex: keeping only the row ends shrinks the hull's input
    from the whole face to its outline. The padding column keeps rows from touching.
    """
    mask = np.zeros(pixel_count + 1, dtype=bool)
    mask[pixel] = True
    return np.asarray(~(mask[pixel - 1] & mask[pixel + 1]))


def _measure_objects(
    blob: _Blob, clipped: bool, stamp: float, cfg: ClusterConfig
) -> list[tuple[ObjectCluster, FloatArray]]:
    """Peel objects off a connected blob, highest flat layer first; each with its points' xy."""
    out: list[tuple[ObjectCluster, FloatArray]] = []
    remaining = blob
    for _ in range(cfg.max_objects_per_cluster):
        if len(remaining.points) < cfg.min_points:
            break
        measured = _measure_top_object(remaining, clipped, stamp, cfg)
        if measured is None:
            break
        cluster, outside = measured
        out.append((cluster, remaining.points[~outside, :2]))
        remaining = remaining.subset(outside)
    return out


def _top_layer_height(z: FloatArray, cfg: ClusterConfig) -> float:
    """Height [m] of the highest well-populated horizontal layer."""
    bins = np.floor(z / cfg.layer_bin).astype(np.int64)
    base = bins.min()
    counts = np.bincount(bins - base)
    threshold = max(cfg.layer_fraction * counts.max(), 3)
    top_bin = int(np.flatnonzero(counts >= threshold).max()) + base
    in_layer = (bins >= top_bin - 1) & (bins <= top_bin + 1)
    return float(np.median(z[in_layer]))


def _measure_top_object(
    blob: _Blob, clipped: bool, stamp: float, cfg: ClusterConfig
) -> tuple[ObjectCluster, NDArray[np.bool_]] | None:
    """The object forming the blob's highest flat layer, and which points lie outside it."""
    pts = blob.points
    z = pts[:, 2]
    top_z = _top_layer_height(z, cfg)
    top = np.abs(z - top_z) <= cfg.top_band
    if top.sum() < 3:
        return None
    top_pts = pts[top]
    hull = _exact_hull(top_pts[_row_ends(blob.pixel[top], blob.pixel_count), :2])
    center, yaw, length, width = _min_area_rect(hull)
    # Signed depth inside the rectangle (positive inside) of every point.
    c, s = math.cos(yaw), math.sin(yaw)
    d = pts[:, :2] - center
    u, v = c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]
    du, dv = np.abs(u) - length / 2, np.abs(v) - width / 2
    depth_inside = -np.maximum(du, dv)
    outside_dist = np.hypot(np.maximum(du, 0.0), np.maximum(dv, 0.0))
    in_footprint = outside_dist <= cfg.edge_band
    # The side chain runs down from the top face's lowest point through the edge points
    # below it (sorting the whole top face as well would cost a lot and change nothing).
    top_low = float(z[top].min())
    near_edge = in_footprint & (depth_inside <= cfg.edge_band) & (z < top_low)
    chain_z = np.concatenate([[top_low], np.sort(z[near_edge])[::-1]])
    gaps = np.flatnonzero(-np.diff(chain_z) > cfg.side_gap)
    bottom = float(chain_z[gaps[0]] if len(gaps) else chain_z[-1])
    rests_on: RestsOn = "support"
    if bottom <= cfg.floor_contact_tol:
        rests_on, bottom = "floor", 0.0
    object_points = in_footprint & (z >= bottom - cfg.side_gap / 2)
    flatness, tilt = _plane_fit(top_pts[:: max(1, len(top_pts) // 4000)])
    cluster = ObjectCluster(
        center_xy=(float(center[0]), float(center[1])),
        yaw=yaw,
        length=length,
        width=width,
        thickness=max(top_z - bottom, 0.0),
        top_height=top_z,
        flatness_rms=flatness,
        tilt=tilt,
        rests_on=rests_on,
        support_height=bottom,
        top_hull=convex_hull_xy(hull),
        n_points=int(object_points.sum()),
        n_top_points=int(top.sum()),
        clipped=clipped,
        stamp=stamp,
    )
    return cluster, ~in_footprint


def _exact_hull(xy: FloatArray) -> FloatArray:
    """Vertices (M, 2) of the convex hull of (N, 2) points [m] (not simplified)."""
    origin = xy.mean(axis=0)
    hull = cv2.convexHull((xy - origin).astype(np.float32))
    return np.asarray(hull.reshape(-1, 2), dtype=np.float64) + origin


def _min_area_rect(xy: FloatArray) -> tuple[FloatArray, float, float, float]:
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


def _plane_fit(top: FloatArray, iterations: int = 3) -> tuple[float, float]:
    """(residual RMS [m], tilt [rad]) of a least-squares plane z = ax + by + c through the
    top points, refit after dropping points beyond 3 RMS (at least 3 mm): side-face points
    near the rim are outliers, not roughness."""
    p = top - top.mean(axis=0)
    keep = np.ones(len(p), dtype=bool)
    coef = np.zeros(3)
    rms = 0.0
    for _ in range(iterations):
        a = np.column_stack([p[keep, 0], p[keep, 1], np.ones(int(keep.sum()))])
        coef, *_ = np.linalg.lstsq(a, p[keep, 2], rcond=None)
        residual = p[:, 2] - (coef[0] * p[:, 0] + coef[1] * p[:, 1] + coef[2])
        rms = float(np.sqrt(np.mean(residual[keep] ** 2)))
        new_keep = np.abs(residual) <= max(3.0 * rms, 0.003)
        if new_keep.sum() < 3 or np.array_equal(new_keep, keep):
            break
        keep = new_keep
    return rms, float(math.atan(math.hypot(coef[0], coef[1])))


# --- evaluation against a query ------------------------------------------------------
T = TypeVar("T", bound=ObjectMeasurement)


@dataclass(frozen=True)
class EvaluationConfig:
    """How candidates are judged beyond the query.

    The cost (lower is better) is a weighted sum of terms that are each ~0..1:

    * ``roughness = flatness_rms / roughness_scale`` (weight ``w_roughness`` = 1.0): the
      paper's surface smoothness; a board with a plane-fit residual of 5 mm costs 1.
    * ``excess_width = (width - min_width) / (max_width - min_width)``, clipped to [0, 1]
      (weight ``w_width`` = 0.5): the paper's width term for "manipulable"; anything wider
      than needed is heavier and harder to pinch edge to edge.
    * ``distance = |centre - robot| / distance_scale`` (weight ``w_distance`` = 0.3, scale
      5 m): prefer what is near; 0 when no robot position is given.
    * ``on_floor`` = 1 for an object lying on the floor (weight ``w_floor`` = 1.0): the PR2
      cannot get its fingers under a thin board on the floor, but can pinch one resting on
      a support (notes/sapien-pr2.md).

    ``density`` [kg/m^3] turns the bounding-box volume into an estimated mass for the
    query's ``max_mass`` (300: light wood; a 1.0 x 0.8 x 0.03 m board -> 7.2 kg).
    ``max_flatness_rms`` [m] is what ``require_flat_top`` tolerates.
    """

    density: float = 300.0
    max_flatness_rms: float = 0.01
    roughness_scale: float = 0.005
    distance_scale: float = 5.0
    w_roughness: float = 1.0
    w_width: float = 0.5
    w_distance: float = 0.3
    w_floor: float = 1.0

    def __post_init__(self) -> None:
        for name in ("density", "max_flatness_rms", "roughness_scale", "distance_scale"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"EvaluationConfig.{name} must be > 0, got {getattr(self, name)}")
        for name in ("w_roughness", "w_width", "w_distance", "w_floor"):
            if not getattr(self, name) >= 0.0:
                raise ValueError(f"EvaluationConfig.{name} must be >= 0, got {getattr(self, name)}")


@dataclass(frozen=True)
class Rejection:
    """Why an object does not fit: a code (``too_short``, ``too_narrow``, ``too_thick``,
    ``too_long``, ``too_wide``, ``too_heavy``, ``not_flat``) and a sentence with numbers."""

    code: str
    message: str


@dataclass(frozen=True)
class ScoredCandidate(Generic[T]):
    """An accepted object, its cost (lower is better), the weighted cost terms, its estimated
    mass [kg], and whether it fits only turned round (its width along the crossing)."""

    item: T
    cost: float
    terms: tuple[tuple[str, float], ...]
    mass: float
    turned: bool = False


@dataclass(frozen=True)
class RejectedCandidate(Generic[T]):
    """A rejected object and every reason it fails the query."""

    item: T
    reasons: tuple[Rejection, ...]

    @property
    def codes(self) -> tuple[str, ...]:
        return tuple(r.code for r in self.reasons)

    @property
    def reason(self) -> str:
        return "; ".join(r.message for r in self.reasons)


@dataclass(frozen=True)
class CandidateEvaluation(Generic[T]):
    """Accepted objects best first, and rejected ones with their reasons."""

    accepted: tuple[ScoredCandidate[T], ...]
    rejected: tuple[RejectedCandidate[T], ...]

    @property
    def best(self) -> T | None:
        return self.accepted[0].item if self.accepted else None


def _density(query: CandidateQuery, cfg: EvaluationConfig) -> float:
    density = getattr(query, "assumed_density", None)
    return float(density) if density else cfg.density


def _reasons(
    length: float, width: float, obj: ObjectMeasurement, query: CandidateQuery, mass: float, cfg: EvaluationConfig
) -> tuple[Rejection, ...]:
    checks = (
        (length < query.min_length, "too_short", f"length {length:.2f} m < min_length {query.min_length:.2f} m"),
        (width < query.min_width, "too_narrow", f"width {width:.2f} m < min_width {query.min_width:.2f} m"),
        (
            obj.thickness > query.max_thickness,
            "too_thick",
            f"thickness {obj.thickness:.3f} m > max_thickness {query.max_thickness:.3f} m",
        ),
        (length > query.max_length, "too_long", f"length {length:.2f} m > max_length {query.max_length:.2f} m"),
        (width > query.max_width, "too_wide", f"width {width:.2f} m > max_width {query.max_width:.2f} m"),
        (mass > query.max_mass, "too_heavy", f"estimated mass {mass:.1f} kg > max_mass {query.max_mass:.1f} kg"),
        (
            query.require_flat_top and obj.flatness_rms > cfg.max_flatness_rms,
            "not_flat",
            f"top residual {obj.flatness_rms * 1000:.1f} mm RMS > {cfg.max_flatness_rms * 1000:.1f} mm",
        ),
    )
    return tuple(Rejection(code, message) for failed, code, message in checks if failed)


def rejection_reasons(
    obj: ObjectMeasurement, query: CandidateQuery, config: EvaluationConfig | None = None
) -> tuple[tuple[Rejection, ...], bool]:
    """Every way ``obj`` fails ``query`` (empty when it fits), and whether it fits (or fails
    least) turned round: its width laid along the crossing and its length across.

    The object's own length >= width; the query's ``min_length``/``max_length`` apply along
    the crossing and ``min_width``/``max_width`` across it. Both ways round are tried; the
    one with fewer failures wins, the object's own orientation on a tie. The mass is the
    bounding-box volume times the query's ``assumed_density`` when it has one, else
    ``config.density``.
    """
    cfg = config or EvaluationConfig()
    mass = obj.length * obj.width * obj.thickness * _density(query, cfg)
    as_is = _reasons(obj.length, obj.width, obj, query, mass, cfg)
    if not as_is:
        return as_is, False
    turned = _reasons(obj.width, obj.length, obj, query, mass, cfg)
    return (turned, True) if len(turned) < len(as_is) else (as_is, False)


def evaluate_candidates(
    objects: Sequence[T],
    query: CandidateQuery,
    robot_xy: tuple[float, float] | None = None,
    config: EvaluationConfig | None = None,
) -> CandidateEvaluation[T]:
    """Reject objects that fail ``query`` (with reasons) and rank the rest by cost.

    Args:
        objects: clusters (:class:`ObjectCluster`) or fused candidates.
        query: dimensions needed and manipulability caps (see :class:`CandidateQuery`).
        robot_xy: the robot's position [m] for the distance term, or None.
        config: density and cost weights (see :class:`EvaluationConfig`).
    """
    cfg = config or EvaluationConfig()
    accepted: list[ScoredCandidate[T]] = []
    rejected: list[RejectedCandidate[T]] = []
    width_span = max(query.max_width - query.min_width, 1e-6)
    for obj in objects:
        reasons, turned = rejection_reasons(obj, query, cfg)
        if reasons:
            rejected.append(RejectedCandidate(obj, reasons))
            continue
        across = obj.length if turned else obj.width
        distance = 0.0
        if robot_xy is not None:
            distance = math.hypot(obj.center_xy[0] - robot_xy[0], obj.center_xy[1] - robot_xy[1])
        terms = (
            ("roughness", cfg.w_roughness * obj.flatness_rms / cfg.roughness_scale),
            ("excess_width", cfg.w_width * float(np.clip((across - query.min_width) / width_span, 0.0, 1.0))),
            ("distance", cfg.w_distance * distance / cfg.distance_scale),
            ("on_floor", cfg.w_floor * (1.0 if obj.rests_on == "floor" else 0.0)),
        )
        mass = obj.length * obj.width * obj.thickness * _density(query, cfg)
        accepted.append(ScoredCandidate(obj, float(sum(v for _, v in terms)), terms, mass, turned))
    accepted.sort(key=lambda c: c.cost)
    return CandidateEvaluation(tuple(accepted), tuple(rejected))


# --- fusion across views -------------------------------------------------------------
@dataclass(frozen=True)
class FusionConfig:
    """How clusters from many views become persistent candidates.

    Attributes:
        association_distance: a cluster joins a candidate whose top hull it overlaps or
            whose centre lies within this [m]...
        max_height_difference: ...and whose top height differs by less than this [m].
        refind_tolerance: a cluster matching no present candidate re-finds a missing one
            whose length, width and thickness all lie within this [m].
        absence_grid: samples per side of the top face for :meth:`CandidateTracker.check_absence`.
        absence_depth_tol: a sample is seen through when the measured depth exceeds the
            expected one by more than this [m], seen as present within it.
        absence_fraction: share of decided samples seen through to call a candidate missing.
        min_absence_samples: fewest seen-through samples to call a candidate missing.
    """

    association_distance: float = 0.3
    max_height_difference: float = 0.1
    refind_tolerance: float = 0.05
    absence_grid: int = 6
    absence_depth_tol: float = 0.05
    absence_fraction: float = 0.6
    min_absence_samples: int = 8

    def __post_init__(self) -> None:
        for name in ("association_distance", "max_height_difference", "refind_tolerance", "absence_depth_tol"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"FusionConfig.{name} must be > 0, got {getattr(self, name)}")
        if self.absence_grid < 2 or self.min_absence_samples < 1 or not 0.0 < self.absence_fraction <= 1.0:
            raise ValueError("absence_grid >= 2, min_absence_samples >= 1 and absence_fraction in (0, 1] required")


@dataclass
class _Fused:
    candidate_id: int
    hull: FloatArray  # union of the top hulls seen [m]
    views: list[ObjectCluster]
    status: CandidateStatus
    moves: int
    first_seen: float
    cached: Candidate | None = None

    def estimate(self) -> Candidate:
        """Dimensions from the union of the top hulls (each view's hull lies inside the true
        top face, so their union converges on it); thickness is the largest seen (side faces
        are only ever under-seen); heights and flatness are medians."""
        if self.cached is None:
            center, yaw, length, width = _min_area_rect(self.hull)
            views = self.views
            floor_votes = sum(v.rests_on == "floor" for v in views)
            rests_on: RestsOn = "floor" if 2 * floor_votes > len(views) else "support"
            self.cached = Candidate(
                candidate_id=self.candidate_id,
                center_xy=(float(center[0]), float(center[1])),
                yaw=yaw,
                length=length,
                width=width,
                thickness=max(v.thickness for v in views),
                top_height=float(np.median([v.top_height for v in views])),
                flatness_rms=float(np.median([v.flatness_rms for v in views])),
                rests_on=rests_on,
                support_height=float(np.median([v.support_height for v in views if v.rests_on == rests_on])),
                top_hull=self.hull.copy(),
                views=len(views),
                status=self.status,
                moves=self.moves,
                first_seen=self.first_seen,
                last_seen=max(v.stamp for v in views),
            )
        return self.cached

    def add(self, cluster: ObjectCluster) -> None:
        self.hull = convex_hull_xy(np.vstack([self.hull, cluster.top_hull]))
        self.views.append(cluster)
        self.cached = None

    def reset(self, cluster: ObjectCluster) -> None:
        """Re-found elsewhere: start again from this view."""
        self.hull = cluster.top_hull.copy()
        self.views = [cluster]
        self.status = "present"
        self.moves += 1
        self.cached = None


class CandidateTracker:
    """Persistent candidate objects fused from per-view clusters (ids are ints from 1)."""

    def __init__(self, config: FusionConfig | None = None) -> None:
        self.config = config or FusionConfig()
        self._fused: list[_Fused] = []
        self._next_id = 1

    def candidates(self, include_missing: bool = False) -> list[Candidate]:
        """Current estimates, by id; missing ones only when asked."""
        return [f.estimate() for f in self._fused if include_missing or f.status == "present"]

    def get(self, candidate_id: int) -> Candidate:
        """One candidate by id (KeyError when unknown)."""
        for f in self._fused:
            if f.candidate_id == candidate_id:
                return f.estimate()
        raise KeyError(f"no candidate {candidate_id}")

    def mark_missing(self, candidate_id: int) -> None:
        """Declare a candidate gone from where it was (picked up, seen moved)."""
        for f in self._fused:
            if f.candidate_id == candidate_id:
                f.status, f.cached = "missing", None
                return
        raise KeyError(f"no candidate {candidate_id}")

    def update(self, clusters: Sequence[ObjectCluster]) -> list[Candidate]:
        """Fold one view's clusters in; returns the present candidates.

        A cluster joins the nearest present candidate it overlaps (or whose centre is
        within ``association_distance``) at a similar top height; failing that it re-finds
        a missing candidate of the same dimensions (``moves`` + 1); failing that it starts
        a new candidate.
        """
        for cluster in clusters:
            target = self._associate(cluster)
            if target is not None:
                target.add(cluster)
                continue
            refound = self._refind(cluster)
            if refound is not None:
                refound.reset(cluster)
                continue
            self._fused.append(_Fused(self._next_id, cluster.top_hull.copy(), [cluster], "present", 0, cluster.stamp))
            self._next_id += 1
        return self.candidates()

    def _associate(self, cluster: ObjectCluster) -> _Fused | None:
        cfg = self.config
        best: _Fused | None = None
        best_distance = math.inf
        for f in self._fused:
            if f.status != "present":
                continue
            estimate = f.estimate()
            if abs(estimate.top_height - cluster.top_height) > cfg.max_height_difference:
                continue
            distance = math.dist(estimate.center_xy, cluster.center_xy)
            overlap = (
                len(f.hull) >= 3 and len(cluster.top_hull) >= 3 and convex_polygons_overlap(f.hull, cluster.top_hull)
            )
            if (overlap or distance <= cfg.association_distance) and distance < best_distance:
                best, best_distance = f, distance
        return best

    def _refind(self, cluster: ObjectCluster) -> _Fused | None:
        tol = self.config.refind_tolerance
        for f in self._fused:
            if f.status != "missing":
                continue
            e = f.estimate()
            dims = (abs(e.length - cluster.length), abs(e.width - cluster.width), abs(e.thickness - cluster.thickness))
            if max(dims) <= tol:
                return f
        return None

    def check_absence(self, frame: CameraFrame, exclude: Sequence[OrientedBox] = ()) -> list[int]:
        """Mark present candidates missing where this frame sees through their top face.

        Samples on each top face (inset 3 cm) are projected into the image; a sample is
        *seen through* when the measured depth exceeds its expected depth by more than
        ``absence_depth_tol``, *present* within it, and undecided when something nearer
        hides it, when there is no return or when the measured point is in a self-filter
        box. Returns the ids newly marked missing.
        """
        cfg = self.config
        if frame_problem(frame) is not None:
            return []
        h, w = frame.depth.shape
        newly: list[int] = []
        for f in self._fused:
            if f.status != "present":
                continue
            e = f.estimate()
            g = (np.arange(cfg.absence_grid) + 0.5) / cfg.absence_grid - 0.5
            gu, gv = np.meshgrid(g * max(e.length - 0.06, 0.0), g * max(e.width - 0.06, 0.0))
            c, s = math.cos(e.yaw), math.sin(e.yaw)
            world = np.column_stack(
                [
                    e.center_xy[0] + c * gu.ravel() - s * gv.ravel(),
                    e.center_xy[1] + s * gu.ravel() + c * gv.ravel(),
                    np.full(gu.size, e.top_height),
                ]
            )
            uv, expected_depth, ahead = frame.project(world)
            u, v = np.floor(uv[:, 0]).astype(np.int64), np.floor(uv[:, 1]).astype(np.int64)
            ok = ahead & (u >= 0) & (u < w) & (v >= 0) & (v < h)
            measured = np.zeros(len(world))
            measured[ok] = frame.depth[v[ok], u[ok]]
            ok &= measured > 0
            if exclude and ok.any():
                ok[ok] &= ~inside_any_box(frame.points_world[v[ok], u[ok]], exclude)
            through = ok & (measured > expected_depth + cfg.absence_depth_tol)
            present = ok & (np.abs(measured - expected_depth) <= cfg.absence_depth_tol)
            n_through, n_decided = int(through.sum()), int(through.sum() + present.sum())
            if n_through >= cfg.min_absence_samples and n_through >= cfg.absence_fraction * n_decided:
                f.status, f.cached = "missing", None
                newly.append(f.candidate_id)
                logger.info(
                    "candidate %d seen missing (%d/%d samples see through)", f.candidate_id, n_through, n_decided
                )
        return newly
