"""Grid geometry shared by the map, the costmap and the planner.

Arrays are indexed ``[row, col] = [iy, ix]``; cell ``(iy, ix)`` covers
``[x0 + ix*res, x0 + (ix+1)*res) x [y0 + iy*res, y0 + (iy+1)*res)`` in the world frame,
so row 0 is at the smallest y (the ROS map_server image flips this on save/load).

:func:`block_reduce` coarsens a layer by square blocks of cells (max or sum per block).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray


@dataclass(frozen=True)
class GridSpec:
    """Placement of a 2-D grid in the world: origin of cell (0, 0)'s corner [m], cell size [m]."""

    origin_x: float
    origin_y: float
    resolution: float
    width: int  # number of columns (x)
    height: int  # number of rows (y)

    @classmethod
    def covering(cls, size_x: float, size_y: float, resolution: float) -> GridSpec:
        """The grid that covers the floor ``[0, size_x] x [0, size_y]``."""
        return cls(0.0, 0.0, resolution, math.ceil(size_x / resolution - 1e-9), math.ceil(size_y / resolution - 1e-9))

    @property
    def shape(self) -> tuple[int, int]:
        return (self.height, self.width)

    def world_to_cell(self, x: float, y: float) -> tuple[int, int]:
        """The (row, col) containing a world point (may lie outside the grid)."""
        return (math.floor((y - self.origin_y) / self.resolution), math.floor((x - self.origin_x) / self.resolution))

    def cell_to_world(self, row: int, col: int) -> tuple[float, float]:
        """The world (x, y) of a cell's centre."""
        return (self.origin_x + (col + 0.5) * self.resolution, self.origin_y + (row + 0.5) * self.resolution)

    def in_bounds(self, row: int, col: int) -> bool:
        return 0 <= row < self.height and 0 <= col < self.width

    def points_to_cells(self, xy: ArrayLike) -> tuple[NDArray[np.intp], NDArray[np.intp], NDArray[np.bool_]]:
        """Rows, cols and an in-bounds mask for an (N, 2) array of world points."""
        p = np.asarray(xy, dtype=float).reshape(-1, 2)
        cols = np.floor((p[:, 0] - self.origin_x) / self.resolution).astype(np.intp)
        rows = np.floor((p[:, 1] - self.origin_y) / self.resolution).astype(np.intp)
        ok = (rows >= 0) & (rows < self.height) & (cols >= 0) & (cols < self.width)
        return rows, cols, ok

    def cell_centers(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """World x and y of every cell centre, each of shape (height, width)."""
        xs = self.origin_x + (np.arange(self.width) + 0.5) * self.resolution
        ys = self.origin_y + (np.arange(self.height) + 0.5) * self.resolution
        gx, gy = np.meshgrid(xs, ys)
        return gx, gy


def block_reduce(a: NDArray[np.float64], f: int, how: Literal["max", "sum"]) -> NDArray[np.float64]:
    """``a`` coarsened by ``f`` x ``f`` blocks, each the max or the sum of its cells; the
    grid is padded with zeros to a multiple of ``f`` (cell ``(r, c)`` lands in block
    ``(r // f, c // f)``)."""
    h, w = a.shape
    hc, wc = -(-h // f), -(-w // f)
    padded = np.zeros((hc * f, wc * f), dtype=a.dtype)
    padded[:h, :w] = a
    blocks = padded.reshape(hc, f, wc, f)
    return np.asarray(blocks.max(axis=(1, 3)) if how == "max" else blocks.sum(axis=(1, 3)))
