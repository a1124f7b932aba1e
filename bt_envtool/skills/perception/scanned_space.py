"""Scanned free space and seen obstacles on a :class:`LayeredCostmap` (paper IV, execution
monitoring: the robot may enter only space it has scanned and found free).

Each frame's valid points (inside ``max_range``, outside the self-filter boxes) are
classified by height and binned into grid cells with ``np.bincount``:

* **floor** (``|z| <= floor_tol``): the cell is marked ``scanned`` when this frame puts at
  least ``min_floor_points`` floor points (sampled every ``stride`` pixels) and no other
  point (below the floor, low, or an obstacle, static or not; every pixel, not only the
  sampled ones, so that a box corner seen edge-on in a single pixel column still vetoes
  its cell) into it. Only cells that received floor points are ever marked,
  so space outside the frustum, occluded space and hole openings stay unscanned; the
  "no other point" rule keeps out the cells where a vertical face meets the floor (its
  bottom centimetres are at floor height too: a box side, a pit wall under the rim).
* **obstacle** (``obstacle_min_height < z < obstacle_max_height``): a point the static map
  does not explain (its cell is farther than ``static_margin_cells`` from static-occupied
  cells) counts towards the cell it projects down into; ``min_obstacle_points`` of them
  mark the cell in ``obstacles``.
* **clearing**: a cell marked as obstacle is cleared when this frame shows at least
  ``min_floor_points_to_clear`` floor points and no other point in it, so a moved
  object's old place clears once it is seen empty; or when it shows at least as many
  points and all of them low (above the floor, at most ``obstacle_min_height``): a board
  seen while it fell, lying flat now, is no longer an obstacle (it stays unscanned: only
  the traversable override makes it drivable).
* **below the floor** (``z < -floor_tol``): never scanned; holes are obstruction territory
  (the obstruction layer), not free floor. A ray that reached below the floor passed
  through an opening where it crossed z = 0 (deeper than ``opening_tol + opening_growth *
  d^2`` at depth d, the depth noise's reach): that crossing vetoes its cell too. A noisy
  depth sensor puts floor points a centimetre or two along their rays, into the first
  cells of an opening's near edge; the crossings, which do not depend on the measured
  depth, keep those cells out.
* **low points** (``floor_tol < z <= obstacle_min_height``), e.g. a 3 cm board lying on
  the floor or across a hole: neither free floor nor obstacle; the cell keeps whatever it
  had. A board placed over a hole becomes drivable only through the ``traversable``
  override set by whoever placed it, never through scanning: a scan cannot tell a board
  that bridges a hole from one that merely lies on its edge.

Units: metres.
"""

from __future__ import annotations

import functools
import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

from bt_envtool.robot import CameraFrame
from bt_envtool.skills.map.costmap import LayeredCostmap
from bt_envtool.skills.map.grid import GridSpec
from bt_envtool.skills.perception.boxes import OrientedBox
from bt_envtool.skills.perception.frame_points import FramePoints, flat_cells, prepare_frame_points

logger = logging.getLogger(__name__)

__all__ = ["ScanConfig", "ScanUpdate", "static_explained", "update_scanned_space"]


@dataclass(frozen=True)
class ScanConfig:
    """Thresholds of the scanned-space update. Heights [m]; ``max_range`` [m] along the optical
    axis (the depth image); counts of points per cell; ``stride``: every n-th pixel.

    ``max_range`` is no more than the object clustering's
    (:class:`~bt_envtool.skills.perception.clusters.ClusterConfig`): floor counts as seen
    only where an object standing on it would have been seen too. With 5 m against the
    clusters' 4.5 m, exploration called a storeroom seen (93 %) whose board had never been
    within clustering range, and the run ended ``infeasible_no_object`` (narrow_door).
    """

    floor_tol: float = 0.02
    opening_tol: float = 0.005
    opening_growth: float = 0.00025  # [m per m^2 of depth]
    obstacle_min_height: float = 0.05
    obstacle_max_height: float = 2.0
    max_range: float = 4.5
    static_margin_cells: int = 2
    min_floor_points: int = 2
    min_obstacle_points: int = 2
    min_floor_points_to_clear: int = 5
    stride: int = 2  # for floor and obstacle points; a 640x480 frame takes ~8 ms (SAPIEN frames, 2 cores)

    def __post_init__(self) -> None:
        if not (self.floor_tol > 0.0 and math.isfinite(self.floor_tol)):
            raise ValueError(f"floor_tol must be > 0 [m], got {self.floor_tol}")
        if not (self.opening_tol >= 0.0 and self.opening_growth >= 0.0):
            raise ValueError("opening_tol and opening_growth must be >= 0")
        if not self.obstacle_min_height >= self.floor_tol:
            raise ValueError("obstacle_min_height must be >= floor_tol")
        if not self.obstacle_max_height > self.obstacle_min_height:
            raise ValueError("obstacle_max_height must be > obstacle_min_height")
        if not self.max_range > 0.0:
            raise ValueError(f"max_range must be > 0 [m], got {self.max_range}")
        if self.static_margin_cells < 0:
            raise ValueError("static_margin_cells must be >= 0")
        if min(self.min_floor_points, self.min_obstacle_points, self.min_floor_points_to_clear) < 1:
            raise ValueError("point-count thresholds must be >= 1")
        if self.stride < 1:
            raise ValueError(f"stride must be >= 1, got {self.stride}")


@dataclass(frozen=True)
class ScanUpdate:
    """What one frame changed.

    Attributes:
        newly_scanned: cells marked scanned for the first time.
        obstacles_added: cells newly marked as obstacles.
        obstacles_cleared: obstacle cells cleared (seen empty).
        floor_cells: cells that held enough floor points this frame.
        obstacle_cells: cells that held enough unexplained obstacle points this frame.
        skipped: why the frame was ignored, or None.
    """

    newly_scanned: int = 0
    obstacles_added: int = 0
    obstacles_cleared: int = 0
    floor_cells: int = 0
    obstacle_cells: int = 0
    skipped: str | None = None

    @property
    def changed(self) -> bool:
        return bool(self.newly_scanned or self.obstacles_added or self.obstacles_cleared)


def static_explained(static: NDArray[np.bool_], margin_cells: int) -> NDArray[np.bool_]:
    """Cells within ``margin_cells`` (8-connected) of a static-occupied cell, those included."""
    if margin_cells <= 0 or not static.any():
        return static.copy()
    return np.asarray(ndimage.binary_dilation(static, structure=np.ones((3, 3), bool), iterations=margin_cells))


@functools.lru_cache(maxsize=8)
def _explained_cached(shape: tuple[int, int], packed: bytes, margin_cells: int) -> NDArray[np.bool_]:
    out = static_explained(np.frombuffer(packed, dtype=bool).reshape(shape), margin_cells).reshape(-1)
    out.setflags(write=False)
    return out


def static_explained_flat(static: NDArray[np.bool_], margin_cells: int) -> NDArray[np.bool_]:
    """:func:`static_explained`, flat and read-only, remembered for the last few static maps
    (keyed by their contents: the static map rarely changes, and the dilation ran every
    frame)."""
    grid = np.ascontiguousarray(static, dtype=bool)
    return _explained_cached((int(grid.shape[0]), int(grid.shape[1])), grid.tobytes(), margin_cells)


def cell_indices(grid: GridSpec, xy: NDArray[np.floating]) -> tuple[NDArray[np.intp], NDArray[np.bool_]]:
    """Flat cell index (row * width + col; 0 where out of bounds) and in-bounds mask of (N, 2) points [m]."""
    return flat_cells(grid, xy[:, 0], xy[:, 1])


def _stride_mask(height: int, width: int, stride: int) -> NDArray[np.bool_]:
    """Flat mask of the pixels on every ``stride``-th row and column."""
    on = np.zeros((height, width), dtype=bool)
    on[::stride, ::stride] = True
    return on.reshape(-1)


def _low_only(
    costmap: LayeredCostmap, low_cells: NDArray[np.intp], obstacle_count: NDArray[np.intp], cfg: ScanConfig
) -> NDArray[np.bool_]:
    """Obstacle cells this frame shows holding only low points (a flat object lying
    there), given the cells of this frame's counted low points."""
    grid = costmap.grid
    low_cells = low_cells[costmap.obstacles.reshape(-1)[low_cells]]
    if not len(low_cells):
        return np.zeros(grid.shape, dtype=bool)
    low_count = np.bincount(low_cells, minlength=grid.width * grid.height)
    return costmap.obstacles & (low_count.reshape(grid.shape) >= cfg.min_floor_points_to_clear) & (obstacle_count == 0)


def _opening_cells(frame: CameraFrame, points: FramePoints, grid: GridSpec, cfg: ScanConfig) -> NDArray[np.intp]:
    """In-grid cells where the rays of the points that lie below the floor (beyond the
    noise's reach) crossed z = 0: inside an opening (see the module docstring)."""
    # The tolerance is at least ``opening_tol``: only the few points below that are candidates.
    with np.errstate(invalid="ignore"):
        below = np.flatnonzero(points.z < -cfg.opening_tol)
        depth, z = points.depth[below], points.z[below]
        tol = cfg.opening_tol + cfg.opening_growth * depth * depth
        below = below[(depth > 0) & (depth <= cfg.max_range) & (z < -tol)]
    camera = frame.camera_position
    p = np.asarray(frame.points_world).reshape(-1, 3)[below].astype(np.float64)
    t = camera[2] / (camera[2] - p[:, 2])
    xy = np.asarray(camera[:2] + t[:, None] * (p[:, :2] - camera[:2]))
    cell, in_grid = cell_indices(grid, xy)
    return cell[in_grid]


def update_scanned_space(
    costmap: LayeredCostmap,
    frame: CameraFrame,
    config: ScanConfig | None = None,
    exclude: Sequence[OrientedBox] = (),
    points: FramePoints | None = None,
) -> ScanUpdate:
    """Fold one frame into ``costmap.scanned`` and ``costmap.obstacles`` (in place).

    Args:
        costmap: the layers to update; ``static`` is read, never written.
        frame: the RGB-D frame (only depth and world points are used).
        config: thresholds (defaults: :class:`ScanConfig`).
        exclude: self-filter boxes; points inside them are ignored.
        points: the frame's points prepared for this grid and these boxes
            (:func:`~bt_envtool.skills.perception.frame_points.prepare_frame_points`);
            prepared here when None or prepared for another frame.

    Returns:
        A :class:`ScanUpdate` with counts; an unusable frame changes nothing and is logged.
    """
    cfg = config or ScanConfig()
    grid = costmap.grid
    if points is None or not points.matches(frame, grid, exclude):
        points = prepare_frame_points(frame, grid, exclude)
    if points.problem is not None:
        logger.warning("scanned-space update skipped: %s", points.problem)
        return ScanUpdate(skipped=points.problem)
    height, width = frame.depth.shape
    z, depth, cell = points.z, points.depth, points.cell
    n_cells = grid.width * grid.height
    with np.errstate(invalid="ignore"):  # NaN points fail every comparison
        in_range = (depth > 0) & (depth <= cfg.max_range)
        floor = np.abs(z) <= cfg.floor_tol
        # Anything else up to the height band (below the floor, low, or an obstacle), at
        # full resolution: a box corner or a thin leg seen edge-on may cover one pixel
        # column, and a stride would step over it and call its cell free.
        other = in_range & ~floor & (z < cfg.obstacle_max_height)
        above = z > cfg.obstacle_min_height
        low = z > cfg.floor_tol
    # What counts in a cell: in the grid and not the robot's own body (the self filter).
    counted = points.in_grid & ~points.robot
    # Floor points only on the stride: free floor is plentiful, and cheap to under-sample.
    on_stride = _stride_mask(height, width, cfg.stride)
    floor_count = np.bincount(cell[in_range & floor & on_stride & counted], minlength=n_cells)
    # The other points veto the cells that hold floor.
    other &= counted
    other_count = np.bincount(cell[other & (floor_count[cell] > 0)], minlength=n_cells)
    other_count += np.bincount(_opening_cells(frame, points, grid, cfg), minlength=n_cells)
    other_count = other_count.reshape(grid.shape)
    floor_count = floor_count.reshape(grid.shape)
    obstacle_cells = cell[other & above & on_stride]
    explained = static_explained_flat(costmap.static, cfg.static_margin_cells)
    obstacle_count = np.bincount(obstacle_cells[~explained[obstacle_cells]], minlength=n_cells).reshape(grid.shape)

    # Pure floor only: the bottom of every vertical face (a box side, a pit wall just under
    # the rim) is at floor height too, so a cell holding any other point is not free floor.
    pure = other_count == 0
    seen_floor = (floor_count >= cfg.min_floor_points) & pure
    seen_obstacle = obstacle_count >= cfg.min_obstacle_points
    clear = costmap.obstacles & (floor_count >= cfg.min_floor_points_to_clear) & pure
    clear |= _low_only(costmap, cell[other & ~above & low], obstacle_count, cfg)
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
