"""The base's footprint as planning, following and manipulation check it: convex parts in
the base frame (the body, and a carried load), and which grid cells they overlap at a pose.

A :class:`Footprint` is the body polygon, optionally the load's polygon (held ahead of the
base), a margin every part is grown by, and the wheels' support rectangle. "Overlaps a
cell" is exact: a convex polygon overlaps the square of cell ``q`` exactly when the cell's
centre lies strictly inside the Minkowski sum of the polygon and the cell's square
(:func:`cell_overlap_polygon`); so :func:`overlap_kernel` (a pose at a cell centre, as the
planner's layers need) and :func:`footprint_cells` (any pose) mark a cell when the part
reaches into it at all, and never a cell it only touches along an edge.

The load may be lifted above cells the body may not enter (the support it came from): a
``load_exempt`` mask exempts cells from the load's test only.

Units: metres, radians. Base frame: x forward, y left; poses in the world frame.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from bt_envtool.geometry import BoolGrid, FloatArray, Pose2D, counter_clockwise, rectangle_corners
from bt_envtool.robot_model import PR2_BASE
from bt_envtool.skills.map.costmap import LayeredCostmap
from bt_envtool.skills.map.grid import GridSpec

Polygon = tuple[tuple[float, float], ...]
_STRICT = 1e-9  # [m] a cell centre must lie this far inside the Minkowski sum to count


def _as_polygon(points: Sequence[Sequence[float]] | FloatArray) -> Polygon:
    return tuple((float(p[0]), float(p[1])) for p in np.asarray(points, dtype=float))


def grow_convex(polygon: Sequence[Sequence[float]] | FloatArray, margin: float) -> FloatArray:
    """A convex polygon (any winding) with every edge moved out by ``margin`` [m]: the mitred
    offset (a rectangle grows by ``margin`` on every side), counter-clockwise."""
    p = counter_clockwise(np.asarray(polygon, dtype=float))
    if margin == 0.0:
        return p
    edges = np.roll(p, -1, axis=0) - p
    normals = np.stack([edges[:, 1], -edges[:, 0]], axis=1) / np.hypot(edges[:, 0], edges[:, 1])[:, None]
    offsets = np.einsum("ij,ij->i", normals, p) + margin
    out = []
    for i in range(len(p)):
        j = i - 1  # the edge ending at vertex i
        a = np.array([normals[j], normals[i]])
        out.append(np.linalg.solve(a, np.array([offsets[j], offsets[i]])))
    return np.array(out)


@dataclass(frozen=True)
class Footprint:
    """The robot as the planner checks it (base frame).

    Attributes:
        body: convex polygon of the base body [m] (every lethal cell counts against it).
        load: convex polygon of a carried object [m], or None (lethal cells in a caller's
            ``load_exempt`` mask do not count against it).
        margin: every part is grown by this [m] on every side.
        support_half_extents: half length and half width [m] of the rectangle holding the
            wheel contacts: what must stay out of obstructions (the planner's soft layer).
    """

    body: Polygon
    load: Polygon | None = None
    margin: float = 0.0
    support_half_extents: tuple[float, float] = PR2_BASE.support_half_extents

    def __post_init__(self) -> None:
        if not (math.isfinite(self.margin) and self.margin >= 0.0):
            raise ValueError(f"Footprint.margin must be a finite value >= 0, got {self.margin!r}")
        for name, part in (("body", self.body), ("load", self.load)):
            if part is not None and len(part) < 3:
                raise ValueError(f"Footprint.{name} needs at least 3 vertices, got {len(part)}")

    def parts(self) -> list[FloatArray]:
        """The grown convex parts (counter-clockwise, base frame [m]): the body, then the load."""
        out = [grow_convex(self.body, self.margin)]
        if self.load is not None:
            out.append(grow_convex(self.load, self.margin))
        return out

    @property
    def circumradius(self) -> float:
        """Radius [m] of the disc about the base centre that holds every grown part (the
        disc the footprint sweeps turning in place)."""
        return float(max(np.max(np.hypot(p[:, 0], p[:, 1])) for p in self.parts()))

    def support_polygon(self) -> FloatArray:
        """The wheel-support rectangle (4, 2) [m], base frame."""
        hl, hw = self.support_half_extents
        return rectangle_corners((0.0, 0.0), (2.0 * hl, 2.0 * hw), 0.0)

    def symmetry(self) -> int:
        """How many rotations about the base centre (by 2 pi / n) map every part onto itself:
        4 for a centred square, 2 for a centred rectangle, else 1."""
        for n in (4, 2):
            c, s = math.cos(2.0 * math.pi / n), math.sin(2.0 * math.pi / n)
            rot = np.array([[c, -s], [s, c]])
            if all(_same_vertex_set(p @ rot.T, p) for p in self.parts()):
                return n
        return 1

    def with_margin(self, margin: float) -> Footprint:
        return replace(self, margin=margin)


def _same_vertex_set(a: FloatArray, b: FloatArray, tol: float = 1e-9) -> bool:
    if len(a) != len(b):
        return False
    d = np.hypot(a[:, None, 0] - b[None, :, 0], a[:, None, 1] - b[None, :, 1])
    return bool(np.all(d.min(axis=1) <= tol))


def bare_base(margin: float = 0.0) -> Footprint:
    """The PR2 base body (a 0.668 m square), grown by ``margin`` [m]."""
    body = rectangle_corners((0.0, 0.0), (PR2_BASE.body_length, PR2_BASE.body_width), 0.0)
    return Footprint(body=_as_polygon(body), margin=margin)


def loaded_base(load: Sequence[Sequence[float]] | FloatArray, margin: float = 0.0) -> Footprint:
    """The PR2 base carrying an object whose base-frame polygon is ``load`` [m]."""
    return replace(bare_base(margin), load=_as_polygon(counter_clockwise(np.asarray(load, dtype=float))))


def cell_overlap_polygon(polygon: FloatArray, resolution: float) -> FloatArray:
    """The Minkowski sum (counter-clockwise convex hull) of a convex polygon and one cell's
    square: a cell overlaps the polygon exactly when its centre lies strictly inside."""
    h = 0.5 * resolution
    pts = (polygon[:, None, :] + np.array([[-h, -h], [h, -h], [h, h], [-h, h]])[None]).reshape(-1, 2)
    return _convex_hull(pts)


def _convex_hull(points: FloatArray) -> FloatArray:
    """Andrew's monotone chain: the hull's vertices, counter-clockwise."""
    pts = sorted({(float(x), float(y)) for x, y in points})
    if len(pts) < 3:
        return np.array(pts)

    def half(seq: list[tuple[float, float]]) -> list[tuple[float, float]]:
        out: list[tuple[float, float]] = []
        for p in seq:
            while len(out) >= 2 and _cross(out[-2], out[-1], p) <= 0.0:
                out.pop()
            out.append(p)
        return out

    lower, upper = half(pts), half(pts[::-1])
    return np.array(lower[:-1] + upper[:-1])


def _cross(o: tuple[float, float], a: tuple[float, float], b: tuple[float, float]) -> float:
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])


def strictly_inside(points: FloatArray, polygon: FloatArray) -> NDArray[np.bool_]:
    """Which points (N, 2) lie strictly inside a counter-clockwise convex polygon."""
    inside = np.ones(len(points), dtype=bool)
    for a, b in zip(polygon, np.roll(polygon, -1, axis=0), strict=True):
        e = b - a
        inside &= e[0] * (points[:, 1] - a[1]) - e[1] * (points[:, 0] - a[0]) > _STRICT * math.hypot(e[0], e[1])
    return inside


def rotate(polygon: FloatArray, yaw: float) -> FloatArray:
    """A base-frame polygon turned by ``yaw`` [rad] about the base centre."""
    c, s = math.cos(yaw), math.sin(yaw)
    return polygon @ np.array([[c, s], [-s, c]])


def overlap_kernel(polygon: FloatArray, yaw: float, resolution: float) -> NDArray[np.uint8]:
    """Cells (a centred ``uint8`` kernel of odd side, rows = y) a convex base-frame polygon
    at heading ``yaw`` [rad] overlaps when the base centre is at a cell centre (exact)."""
    hull = cell_overlap_polygon(rotate(polygon, yaw), resolution)
    reach = math.ceil(float(np.max(np.abs(hull))) / resolution) + 1
    d = np.arange(-reach, reach + 1, dtype=float) * resolution
    gx, gy = np.meshgrid(d, d)
    inside = strictly_inside(np.column_stack([gx.ravel(), gy.ravel()]), hull)
    return inside.reshape(gx.shape).astype(np.uint8)


def footprint_cells(grid: GridSpec, polygon: FloatArray, pose: Pose2D) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """Rows and columns (possibly outside the grid) of every cell a convex base-frame
    polygon [m] overlaps at ``pose`` (exact, any pose)."""
    world = rotate(polygon, pose.yaw) + np.array([pose.x, pose.y])
    hull = cell_overlap_polygon(world, grid.resolution)
    lo, hi = hull.min(axis=0), hull.max(axis=0)
    c0, c1 = math.floor((lo[0] - grid.origin_x) / grid.resolution), math.ceil((hi[0] - grid.origin_x) / grid.resolution)
    r0, r1 = math.floor((lo[1] - grid.origin_y) / grid.resolution), math.ceil((hi[1] - grid.origin_y) / grid.resolution)
    cols, rows = np.meshgrid(np.arange(c0, c1 + 1), np.arange(r0, r1 + 1))
    cx = grid.origin_x + (cols.ravel() + 0.5) * grid.resolution
    cy = grid.origin_y + (rows.ravel() + 0.5) * grid.resolution
    inside = strictly_inside(np.column_stack([cx, cy]), hull)
    return rows.ravel()[inside], cols.ravel()[inside]


def footprint_mask(grid: GridSpec, polygon: FloatArray, poses: Sequence[Pose2D]) -> BoolGrid:
    """The grid's cells a convex base-frame polygon [m] overlaps at any of ``poses``."""
    out = np.zeros(grid.shape, dtype=bool)
    for pose in poses:
        rows, cols = footprint_cells(grid, polygon, pose)
        ok = (rows >= 0) & (rows < grid.height) & (cols >= 0) & (cols < grid.width)
        out[rows[ok], cols[ok]] = True
    return out


def _any_true(mask: BoolGrid, rows: NDArray[np.intp], cols: NDArray[np.intp]) -> bool:
    """Whether any of the cells is True in ``mask`` or lies outside it."""
    h, w = mask.shape
    ok = (rows >= 0) & (rows < h) & (cols >= 0) & (cols < w)
    return bool((~ok).any() or mask[rows[ok], cols[ok]].any())


def pose_is_free(
    costmap: LayeredCostmap,
    footprint: Footprint,
    pose: Pose2D,
    unscanned_is_lethal: bool = True,
    load_exempt: BoolGrid | None = None,
) -> bool:
    """Whether ``footprint`` at ``pose`` overlaps no lethal cell (map, seen obstacles,
    unscanned space when ``unscanned_is_lethal``, anything outside the map); the load part
    passes above the floor, so only the map and seen obstacles stop it, and not in the
    cells of ``load_exempt``. Obstructions do not count here."""
    lethal = costmap.lethal(unscanned_is_lethal)
    parts = footprint.parts()
    if _any_true(lethal, *footprint_cells(costmap.grid, parts[0], pose)):
        return False
    if len(parts) > 1:
        hard = costmap.lethal(False)
        load_lethal = hard if load_exempt is None else hard & ~load_exempt
        if _any_true(load_lethal, *footprint_cells(costmap.grid, parts[1], pose)):
            return False
    return True
