"""The static occupancy map (walls and map boxes) and ROS ``map_server`` file I/O.

The grid covers exactly the floor ``[0, sx] x [0, sy]`` at the map's resolution. A cell
is occupied when a wall or map-box rectangle shares any area with it (conservative
rasterisation by an exact separating-axis test per cell), so a wall thinner than a cell
still blocks: the occupied cells along it form a 4-connected band with no diagonal gap.

``map_server`` format (``nav2_map_server`` / ROS 1 ``map_server``, mode trinary): a PGM
image whose first row is the map's top (largest y) and a YAML file with ``image``,
``resolution``, ``origin``, ``negate``, ``occupied_thresh`` and ``free_thresh``.
"""

from __future__ import annotations

import logging
import math
from pathlib import Path

import numpy as np
import yaml
from numpy.typing import ArrayLike
from PIL import Image

from bt_envtool.errors import UserInputError
from bt_envtool.geometry import BoolGrid, FloatArray, rectangle_corners
from bt_envtool.scenario import MapBox, StaticMap, Wall
from bt_envtool.skills.map.grid import GridSpec

log = logging.getLogger(__name__)


OCCUPIED_VALUE = 0  # black
FREE_VALUE = 254  # white (map_server's own saver writes 254 for free)
OCCUPIED_THRESH = 0.65
FREE_THRESH = 0.196
_EPS = 1e-9  # [m] overlap below this is touching, not sharing area


def wall_corners(wall: Wall) -> FloatArray:
    """Corners (4x2, CCW) [m] of a wall: a ``length x thickness`` rectangle around its segment."""
    (x0, y0), (x1, y1) = wall.start, wall.end
    length = math.hypot(x1 - x0, y1 - y0)
    yaw = math.atan2(y1 - y0, x1 - x0)
    return rectangle_corners(((x0 + x1) / 2, (y0 + y1) / 2), (length, wall.thickness), yaw)


def box_corners(box: MapBox) -> FloatArray:
    """Corners (4x2, CCW) [m] of a map box's floor footprint."""
    return rectangle_corners(box.center, box.size[:2], box.yaw)


def rasterise_convex(occupied: BoolGrid, grid: GridSpec, polygon: ArrayLike) -> None:
    """Mark in place every cell of ``occupied`` that shares area with a convex polygon [m]."""
    poly = np.asarray(polygon, dtype=float)
    lo, hi = poly.min(axis=0), poly.max(axis=0)
    res, half = grid.resolution, 0.5 * grid.resolution
    c0 = max(0, math.floor((lo[0] - grid.origin_x) / res))
    c1 = min(grid.width - 1, math.floor((hi[0] - grid.origin_x) / res))
    r0 = max(0, math.floor((lo[1] - grid.origin_y) / res))
    r1 = min(grid.height - 1, math.floor((hi[1] - grid.origin_y) / res))
    if c0 > c1 or r0 > r1:
        return
    xs = grid.origin_x + (np.arange(c0, c1 + 1) + 0.5) * res
    ys = grid.origin_y + (np.arange(r0, r1 + 1) + 0.5) * res
    gx, gy = np.meshgrid(xs, ys)
    # Separating axes: the cell's x and y axes, then the polygon's edge normals.
    hit = (gx + half > lo[0] + _EPS) & (gx - half < hi[0] - _EPS)
    hit &= (gy + half > lo[1] + _EPS) & (gy - half < hi[1] - _EPS)
    for ex, ey in np.roll(poly, -1, axis=0) - poly:
        norm = math.hypot(ex, ey)
        if norm == 0.0:
            continue
        nx, ny = -ey / norm, ex / norm
        proj = poly @ np.array([nx, ny])
        centre = gx * nx + gy * ny
        reach = half * (abs(nx) + abs(ny))
        hit &= (centre + reach > proj.min() + _EPS) & (centre - reach < proj.max() - _EPS)
    occupied[r0 : r1 + 1, c0 : c1 + 1] |= hit


def build_occupancy(static_map: StaticMap) -> tuple[GridSpec, BoolGrid]:
    """The occupancy grid of the map's walls and boxes over the floor at ``map.resolution``."""
    grid = GridSpec.covering(static_map.size[0], static_map.size[1], static_map.resolution)
    occupied = np.zeros(grid.shape, dtype=bool)
    for wall in static_map.walls:
        rasterise_convex(occupied, grid, wall_corners(wall))
    for box in static_map.boxes:
        rasterise_convex(occupied, grid, box_corners(box))
    log.debug("static map %dx%d cells, %d occupied", grid.width, grid.height, int(occupied.sum()))
    return grid, occupied


def save_map_server(path_yaml: Path, grid: GridSpec, occupied: BoolGrid, image_name: str | None = None) -> None:
    """Write ``occupied`` as a map_server PGM + YAML pair; the image lies beside the YAML."""
    if occupied.shape != grid.shape:
        raise ValueError(f"occupancy shape {occupied.shape} does not match grid {grid.shape}")
    path_yaml = Path(path_yaml)
    image_name = image_name or f"{path_yaml.stem}.pgm"
    pixels = np.where(occupied, OCCUPIED_VALUE, FREE_VALUE).astype(np.uint8)[::-1]  # row 0 = top
    Image.fromarray(np.ascontiguousarray(pixels)).save(path_yaml.parent / image_name, format="PPM")
    meta = {
        "image": image_name,
        "mode": "trinary",
        "resolution": float(grid.resolution),
        "origin": [float(grid.origin_x), float(grid.origin_y), 0.0],
        "negate": 0,
        "occupied_thresh": OCCUPIED_THRESH,
        "free_thresh": FREE_THRESH,
    }
    path_yaml.write_text(yaml.safe_dump(meta, sort_keys=False, default_flow_style=None))
    log.debug("saved map %s (%s)", path_yaml, image_name)


def load_map_server(path_yaml: Path) -> tuple[GridSpec, BoolGrid]:
    """Read a map_server YAML + image; a cell is occupied when its p > ``occupied_thresh``."""
    path_yaml = Path(path_yaml)
    try:
        meta = yaml.safe_load(path_yaml.read_text())
        origin = [float(v) for v in meta["origin"]]
        resolution = float(meta["resolution"])
        negate = int(meta.get("negate", 0))
        occupied_thresh = float(meta.get("occupied_thresh", OCCUPIED_THRESH))
        with Image.open(path_yaml.parent / meta["image"]) as img:
            pixels = np.asarray(img, dtype=float)
    except (OSError, yaml.YAMLError, KeyError, TypeError, ValueError) as exc:
        raise UserInputError(f"{path_yaml}: not a readable map_server map ({exc})") from exc
    if len(origin) != 3 or origin[2] != 0.0:
        raise UserInputError(f"{path_yaml}: origin must be [x, y, 0.0] (rotated maps are not supported)")
    if pixels.ndim == 3:  # colour image: map_server averages the colour channels
        pixels = pixels[..., :3].mean(axis=2)
    p = pixels / 255.0 if negate else (255.0 - pixels) / 255.0
    occupied = (p > occupied_thresh)[::-1].copy()
    grid = GridSpec(origin[0], origin[1], resolution, occupied.shape[1], occupied.shape[0])
    return grid, occupied
