"""The static map's furniture (its boxes) as the carry sees it: which cells a carried
object passes above, and whether a point lies on a piece of furniture.

Pure. Units: metres; world frame.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

from bt_envtool.geometry import BoolGrid, points_in_convex_polygon, rectangle_corners
from bt_envtool.scenario import MapBox
from bt_envtool.skills.map.grid import GridSpec


def box_cells(grid: GridSpec, box: MapBox, grow: float = 0.0) -> BoolGrid:
    """The cells whose centres lie in ``box``'s top face grown by ``grow`` [m] on every side."""
    xs, ys = grid.cell_centers()
    corners = rectangle_corners(box.center, (box.size[0] + 2 * grow, box.size[1] + 2 * grow), box.yaw)
    inside = points_in_convex_polygon(np.column_stack([xs.ravel(), ys.ravel()]), corners)
    return np.asarray(inside, dtype=bool).reshape(grid.shape)


def furniture_below(grid: GridSpec, boxes: Sequence[MapBox], load_bottom: float, clearance: float) -> BoolGrid:
    """The cells of the boxes whose tops stand at least ``clearance`` [m] below
    ``load_bottom`` [m] (a carried object's lowest point above the floor): a table of
    pedestal height under a board carried lifted. Each box is grown by one cell, as the
    static map rasterises its edge cells too. The base itself still keeps off them."""
    out = np.zeros(grid.shape, dtype=bool)
    for box in boxes:
        if box.size[2] <= load_bottom - clearance:
            out |= box_cells(grid, box, grow=grid.resolution)
    return out


def on_furniture(point: ArrayLike, boxes: Sequence[MapBox]) -> bool:
    """Whether the world point (x, y) [m] lies on the top face of one of ``boxes``."""
    xy = np.asarray(point, dtype=float)[:2].reshape(1, 2)
    return any(bool(points_in_convex_polygon(xy, rectangle_corners(b.center, b.size[:2], b.yaw)).any()) for b in boxes)
