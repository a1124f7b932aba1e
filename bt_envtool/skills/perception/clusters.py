"""Objects in one camera frame that the map does not explain, found and measured (paper
IV-C): the clusters that candidate evaluation judges and candidate fusion tracks.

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

Units: metres, radians; world frame, floor at z = 0.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from bt_envtool.geometry import FloatArray, points_in_convex_polygon
from bt_envtool.robot import CameraFrame
from bt_envtool.skills.map.grid import GridSpec
from bt_envtool.skills.perception.boxes import OrientedBox
from bt_envtool.skills.perception.frame_points import FramePoints, prepare_frame_points
from bt_envtool.skills.perception.observations import ObjectCluster, RestsOn
from bt_envtool.skills.perception.polygons import convex_hull_xy, min_area_rect
from bt_envtool.skills.perception.scanned_space import static_explained_flat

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
    points: FramePoints | None = None,
) -> list[ObjectCluster]:
    """Objects the map does not explain in one frame, measured (see the module docstring).

    Args:
        frame: the RGB-D frame.
        grid, static: the a-priori occupancy map (``LayeredCostmap.grid`` / ``.static``).
        config: settings (defaults: :class:`ClusterConfig`).
        exclude: self-filter boxes; points inside them are ignored.
        points: the frame's points prepared for this grid and these boxes
            (:func:`~bt_envtool.skills.perception.frame_points.prepare_frame_points`);
            prepared here when None or prepared for another frame.
    """
    cfg = config or ClusterConfig()
    if points is None or not points.matches(frame, grid, exclude):
        points = prepare_frame_points(frame, grid, exclude)
    if points.problem is not None:
        logger.warning("candidate search skipped: %s", points.problem)
        return []
    s = cfg.stride
    h, w = frame.depth.shape
    # The points on the stride (flat pixel index ``on``), filtered in the frame's float32
    # (a 640x480 frame is 300k points; every pass counts); only what is left is converted.
    on = np.arange(h * w).reshape(h, w)[::s, ::s].reshape(-1) if s > 1 else None
    z, depth = (points.z, points.depth) if on is None else (points.z[on], points.depth[on])
    with np.errstate(invalid="ignore"):
        keep = (depth > 0) & (depth <= cfg.max_range) & (z > cfg.floor_tol) & (z < cfg.max_height)
    keep_idx = np.flatnonzero(keep)
    pixel_idx = keep_idx if on is None else on[keep_idx]
    explained = static_explained_flat(static, cfg.static_margin_cells)
    unexplained = points.in_grid[pixel_idx] & ~points.robot[pixel_idx]
    unexplained &= ~explained[points.cell[pixel_idx]]
    keep_idx = keep_idx[unexplained]
    if len(keep_idx) < cfg.min_points:
        return []
    pts32 = np.asarray(frame.points_world).reshape(-1, 3)[pixel_idx[unexplained]]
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


def _top_layer_height(z: FloatArray, cfg: ClusterConfig) -> float | None:
    """Height [m] of the highest well-populated horizontal layer, or None when no height bin
    holds 3 points (a sparse vertical thing, e.g. a thin pole or a door frame's edge seen
    from afar: a column of points a pixel wide, under 3 per ``layer_bin``, has no flat top)."""
    bins = np.floor(z / cfg.layer_bin).astype(np.int64)
    base = bins.min()
    counts = np.bincount(bins - base)
    threshold = max(cfg.layer_fraction * counts.max(), 3)
    populated = np.flatnonzero(counts >= threshold)
    if len(populated) == 0:
        return None
    top_bin = int(populated.max()) + base
    in_layer = (bins >= top_bin - 1) & (bins <= top_bin + 1)
    return float(np.median(z[in_layer]))


def _measure_top_object(
    blob: _Blob, clipped: bool, stamp: float, cfg: ClusterConfig
) -> tuple[ObjectCluster, NDArray[np.bool_]] | None:
    """The object forming the blob's highest flat layer, and which points lie outside it."""
    pts = blob.points
    z = pts[:, 2]
    top_z = _top_layer_height(z, cfg)
    if top_z is None:
        return None
    top = np.abs(z - top_z) <= cfg.top_band
    if top.sum() < 3:
        return None
    top_pts = pts[top]
    hull = _exact_hull(top_pts[_row_ends(blob.pixel[top], blob.pixel_count), :2])
    center, yaw, length, width = min_area_rect(hull)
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
