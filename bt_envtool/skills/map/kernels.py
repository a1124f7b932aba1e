"""Which grid cells a footprint overlaps: the kernels the configuration-space layers are
dilated with, and the same test for one disc at a world point.

"Overlaps a cell" is exact for a disc on square cells: the disc overlaps cell ``q`` when
the distance from its centre to the square ``q`` is below the radius, so dilating a mask
by :func:`disc_kernel` gives every configuration (cell centre) whose disc touches a True
cell. Rectangles and polygons are rasterised at 1/8 cell and grown (by half a cell, or by
a margin plus half a cell diagonal) so that every cell they reach into counts.

Kernels are centred ``uint8`` arrays of odd side (OpenCV's ``cv2.dilate`` takes them as
they are). Units: metres, radians; ``resolution`` is the cell size [m].
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import cv2
import numpy as np
from numpy.typing import NDArray

from bt_envtool.geometry import BoolGrid
from bt_envtool.skills.map.grid import GridSpec


def disc_kernel(radius: float, resolution: float) -> NDArray[np.uint8]:
    """Offsets of the cells a disc of ``radius`` [m] at a cell centre overlaps, as a kernel.

    A cell at offset (dx, dy) [cells] is overlapped when the distance from the disc centre
    to its square is below the radius; the centre cell always is.
    """
    reach = math.ceil(radius / resolution + 0.5)
    d = np.arange(-reach, reach + 1, dtype=float)
    gap = np.maximum(np.abs(d) - 0.5, 0.0)
    near = np.hypot(gap[:, None], gap[None, :]) * resolution < radius
    near[reach, reach] = True
    return near.astype(np.uint8)


def dilate_disc(mask: NDArray[np.bool_], radius: float, resolution: float, outside: bool) -> NDArray[np.bool_]:
    """Configurations whose disc of ``radius`` [m] overlaps a True cell; ``outside`` is the
    value beyond the map."""
    kernel = disc_kernel(radius, resolution)
    out = cv2.dilate(mask.astype(np.uint8), kernel, borderType=cv2.BORDER_CONSTANT, borderValue=1 if outside else 0)
    return out.astype(bool)


def rectangle_kernel(half_length: float, half_width: float, yaw: float, resolution: float) -> NDArray[np.uint8]:
    """Cells a rectangle (half extents [m]) at heading ``yaw`` [rad] overlaps when centred
    on a cell centre: rasterised at 1/8 cell and grown by half a cell, so a cell counts when
    the rectangle reaches into its square."""
    c, s_ = math.cos(yaw), math.sin(yaw)
    corners = np.array([[sx * half_length, sy * half_width] for sx, sy in ((1, 1), (-1, 1), (-1, -1), (1, -1))])
    world = corners @ np.array([[c, s_], [-s_, c]])
    reach = math.ceil(np.max(np.abs(world)) / resolution + 0.5)
    size, scale = 2 * reach + 1, 8
    hi = np.zeros((size * scale, size * scale), dtype=np.uint8)
    cv2.fillConvexPoly(hi, np.round((world / resolution + reach + 0.5) * scale).astype(np.int32), 1)
    hi = cv2.dilate(hi, np.ones((scale + 1, scale + 1), np.uint8))
    return (hi.reshape(size, scale, size, scale).max(axis=(1, 3)) > 0).astype(np.uint8)


def footprint_kernel(
    polygon: Sequence[Sequence[float]], yaw: float, resolution: float, margin: float = 0.0
) -> NDArray[np.uint8]:
    """Cells (as a centred kernel) a base-frame polygon covers at heading ``yaw`` [rad]
    when the base centre is at a cell centre; grown by ``margin`` [m] (conservatively by
    half a cell's diagonal, so that any cell the polygon touches is included)."""
    poly = np.asarray(polygon, dtype=float)
    c, s = math.cos(yaw), math.sin(yaw)
    world = poly @ np.array([[c, s], [-s, c]])
    grow = margin + resolution * math.sqrt(0.5)
    reach = math.ceil((np.max(np.abs(world)) + grow) / resolution) + 1
    size = 2 * reach + 1
    scale = 8  # rasterise at 1/8 cell, then keep cells with any coverage
    hi = np.zeros((size * scale, size * scale), dtype=np.uint8)
    pts = (world / resolution + reach + 0.5) * scale
    cv2.fillConvexPoly(hi, np.round(pts).astype(np.int32), 1)
    if grow > 0:
        k = 2 * math.ceil(grow / resolution * scale) + 1
        hi = cv2.dilate(hi, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k)))
    return (hi.reshape(size, scale, size, scale).max(axis=(1, 3)) > 0).astype(np.uint8)


def disc_cells(grid: GridSpec, xy: tuple[float, float], radius: float) -> BoolGrid:
    """Cells whose square a disc of ``radius`` [m] at ``xy`` [m] overlaps (the exact
    disc-square test of :func:`disc_kernel`, for a disc anywhere, not only at a cell centre)."""
    gx, gy = grid.cell_centers()
    half = 0.5 * grid.resolution
    dx = np.maximum(np.abs(gx - xy[0]) - half, 0.0)
    dy = np.maximum(np.abs(gy - xy[1]) - half, 0.0)
    return np.asarray(np.hypot(dx, dy) < radius)
