"""The scanned-space update as it was before frame_points (commit 9e78501), kept as the
oracle that the prepared-points fast path must match bit for bit
(test_frame_points.py). Only the point-wise code is here; the thresholds are ScanConfig's.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from bt_envtool.robot import CameraFrame
from bt_envtool.skills.map.costmap import LayeredCostmap
from bt_envtool.skills.map.grid import GridSpec
from bt_envtool.skills.perception.boxes import OrientedBox, inside_any_box
from bt_envtool.skills.perception.observations import frame_problem
from bt_envtool.skills.perception.scanned_space import ScanConfig, ScanUpdate, static_explained


def cell_indices(grid: GridSpec, xy: NDArray[np.floating]) -> tuple[NDArray[np.intp], NDArray[np.bool_]]:
    """Flat cell index (row * width + col; 0 where out of bounds) and in-bounds mask of (N, 2) points [m]."""
    cols = np.floor((xy[:, 0] - grid.origin_x) / grid.resolution).astype(np.intp)
    rows = np.floor((xy[:, 1] - grid.origin_y) / grid.resolution).astype(np.intp)
    ok = (rows >= 0) & (rows < grid.height) & (cols >= 0) & (cols < grid.width)
    return np.where(ok, rows * grid.width + cols, 0), ok


def _box_cells(grid: GridSpec, boxes: Sequence[OrientedBox]) -> NDArray[np.bool_]:
    """Flat mask of the cells within reach of any box's footprint (its circumscribed circle)."""
    mask = np.zeros(grid.shape, dtype=bool)
    for box in boxes:
        reach = 0.5 * math.hypot(box.size[0], box.size[1])
        r0, c0 = grid.world_to_cell(box.center[0] - reach, box.center[1] - reach)
        r1, c1 = grid.world_to_cell(box.center[0] + reach, box.center[1] + reach)
        mask[max(r0, 0) : max(r1 + 1, 0), max(c0, 0) : max(c1 + 1, 0)] = True
    return mask.reshape(-1)


def _cells(
    grid: GridSpec, pts: NDArray[np.floating], idx: NDArray[np.intp], exclude: Sequence[OrientedBox]
) -> NDArray[np.intp]:
    """In-bounds flat cell indices of the points ``pts[idx]`` outside every self-filter box.

    The per-point box test runs only on points in cells a box can reach (a few cells around
    the robot), not on the whole frame.
    """
    sel = pts[idx]
    cells, ok = cell_indices(grid, sel)
    cells = cells[ok]
    if exclude and len(cells):
        maybe = np.flatnonzero(_box_cells(grid, exclude)[cells])
        if len(maybe):
            inside = inside_any_box(sel[ok][maybe], exclude)
            cells = np.delete(cells, maybe[inside])
    return cells


def _low_only(
    costmap: LayeredCostmap,
    grid: GridSpec,
    pts: NDArray[np.float32],
    other_idx: NDArray[np.intp],
    obstacle_count: NDArray[np.intp],
    cfg: ScanConfig,
    exclude: Sequence[OrientedBox],
) -> NDArray[np.bool_]:
    """Obstacle cells this frame shows holding only low points (a flat object lying there)."""
    z = pts[other_idx, 2]
    low_idx = other_idx[(z > cfg.floor_tol) & (z <= cfg.obstacle_min_height)]
    cell, ok = cell_indices(grid, pts[low_idx, :2])
    flat_obstacles = costmap.obstacles.reshape(-1)
    low_idx = low_idx[ok][flat_obstacles[cell[ok]]]
    if not len(low_idx):
        return np.zeros(grid.shape, dtype=bool)
    low_count = np.bincount(_cells(grid, pts, low_idx, exclude), minlength=grid.width * grid.height)
    return costmap.obstacles & (low_count.reshape(grid.shape) >= cfg.min_floor_points_to_clear) & (obstacle_count == 0)


def _opening_crossings(
    frame: CameraFrame, pts: NDArray[np.float32], depth: NDArray[np.float32], cfg: ScanConfig
) -> NDArray[np.float64]:
    """(N, 2) xy [m] where the rays of the points that lie below the floor (beyond the
    noise's reach) crossed z = 0: inside an opening (see the module docstring)."""
    with np.errstate(invalid="ignore"):
        tol = cfg.opening_tol + cfg.opening_growth * depth * depth
        below = np.flatnonzero((depth > 0) & (depth <= cfg.max_range) & (pts[:, 2] < -tol))
    camera = frame.camera_position
    p = pts[below].astype(np.float64)
    t = camera[2] / (camera[2] - p[:, 2])
    return np.asarray(camera[:2] + t[:, None] * (p[:, :2] - camera[:2]))


def reference_update_scanned_space(
    costmap: LayeredCostmap,
    frame: CameraFrame,
    config: ScanConfig | None = None,
    exclude: Sequence[OrientedBox] = (),
) -> ScanUpdate:
    """Fold one frame into ``costmap.scanned`` and ``costmap.obstacles`` (in place).

    Args:
        costmap: the layers to update; ``static`` is read, never written.
        frame: the RGB-D frame (only depth and world points are used).
        config: thresholds (defaults: :class:`ScanConfig`).
        exclude: self-filter boxes; points inside them are ignored.

    Returns:
        A :class:`ScanUpdate` with counts; an unusable frame changes nothing and is logged.
    """
    cfg = config or ScanConfig()
    problem = frame_problem(frame)
    if problem is not None:
        return ScanUpdate(skipped=problem)
    s = cfg.stride
    height, width = frame.depth.shape
    pts = np.asarray(frame.points_world).reshape(-1, 3)
    z = pts[:, 2]
    depth = np.asarray(frame.depth).reshape(-1)
    with np.errstate(invalid="ignore"):  # NaN points fail every comparison
        in_range = (depth > 0) & (depth <= cfg.max_range)
        floor = np.abs(z) <= cfg.floor_tol
        # Anything else up to the height band (below the floor, low, or an obstacle), at
        # full resolution: a box corner or a thin leg seen edge-on may cover one pixel
        # column, and a stride would step over it and call its cell free.
        other_idx = np.flatnonzero(in_range & ~floor & (z < cfg.obstacle_max_height))
    # Floor points only on the stride: free floor is plentiful, and cheap to under-sample.
    on_stride = np.zeros((height, width), dtype=bool)
    on_stride[::s, ::s] = True
    floor_idx = np.flatnonzero(in_range & floor & on_stride.reshape(-1))
    obstacle_idx = other_idx[pts[other_idx, 2] > cfg.obstacle_min_height]
    obstacle_idx = obstacle_idx[on_stride.reshape(-1)[obstacle_idx]]
    grid = costmap.grid
    n_cells = grid.width * grid.height
    floor_count = np.bincount(_cells(grid, pts, floor_idx, exclude), minlength=n_cells)
    # The other points only veto cells that hold floor: find their cells first, and run the
    # (costly, per point) self filter only on those in such cells.
    other_cell, in_grid = cell_indices(grid, pts[other_idx, :2])
    veto_idx = other_idx[in_grid & (floor_count[other_cell] > 0)]
    other_count = np.bincount(_cells(grid, pts, veto_idx, exclude), minlength=n_cells)
    opening_cell, in_grid = cell_indices(grid, _opening_crossings(frame, pts, depth, cfg))
    other_count = (other_count + np.bincount(opening_cell[in_grid], minlength=n_cells)).reshape(grid.shape)
    floor_count = floor_count.reshape(grid.shape)
    obstacle_cells = _cells(grid, pts, obstacle_idx, exclude)
    explained = static_explained(costmap.static, cfg.static_margin_cells).reshape(-1)
    obstacle_count = np.bincount(obstacle_cells[~explained[obstacle_cells]], minlength=n_cells).reshape(grid.shape)

    # Pure floor only: the bottom of every vertical face (a box side, a pit wall just under
    # the rim) is at floor height too, so a cell holding any other point is not free floor.
    pure = other_count == 0
    seen_floor = (floor_count >= cfg.min_floor_points) & pure
    seen_obstacle = obstacle_count >= cfg.min_obstacle_points
    clear = costmap.obstacles & (floor_count >= cfg.min_floor_points_to_clear) & pure
    clear |= _low_only(costmap, grid, pts, other_idx, obstacle_count, cfg, exclude)
    newly_scanned = seen_floor & ~costmap.scanned
    added = seen_obstacle & ~costmap.obstacles
    costmap.scanned |= seen_floor
    costmap.obstacles &= ~clear
    costmap.obstacles |= seen_obstacle
    return ScanUpdate(
        newly_scanned=int(newly_scanned.sum()),
        obstacles_added=int(added.sum()),
        obstacles_cleared=int(clear.sum()),
        floor_cells=int(seen_floor.sum()),
        obstacle_cells=int(seen_obstacle.sum()),
    )
