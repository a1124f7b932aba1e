"""Where the base can get and which floor it could search from there (paper IV-C).

Configuration space (one configuration per cell centre, as in
:mod:`bt_envtool.skills.navigation.configuration_space`):

* a configuration is *hard-blocked* when the body disc (``body_radius`` [m]) overlaps a
  lethal cell; a disc overlaps a cell when the distance from its centre to the cell's
  square is below the radius. Space outside the map is lethal.
* it is *in an obstruction* when the support disc (``support_radius`` [m], the wheels)
  overlaps an active obstruction cell.
* it is *reachable* when it is neither and joins the robot's configuration through
  4-connected steps (a subset of the planner's 8-connected moves, so the planner can
  drive every step this module calls reachable).

Two variants: :func:`reachable_floor` is optimistic (unscanned cells might be free: where
the robot *could* get), :func:`reachable_now` is what it may drive today (unscanned cells
are lethal, except the floor under the robot's body, which it stands on).

Coverage (:func:`coverage`): the *searchable floor* is the floor (not map, obstacle or
obstruction) that the body disc sweeps over the optimistic reachable configurations; an
object the robot could fetch stands there. Coverage is the fraction of it that is known
(scanned, or a traversable override) or lies under the robot's body now or at an
already visited position (nothing stands where the robot stood; :func:`seen_floor`).

Units: metres. Frame: world.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence

import numpy as np
from scipy import ndimage

from bt_envtool.geometry import BoolGrid
from bt_envtool.robot_model import PR2_BASE
from bt_envtool.skills.map.costmap import LayeredCostmap
from bt_envtool.skills.map.grid import GridSpec
from bt_envtool.skills.map.kernels import dilate_disc, disc_cells

logger = logging.getLogger(__name__)

FOUR_CONNECTED = ndimage.generate_binary_structure(2, 1)


def _free_configurations(
    costmap: LayeredCostmap, lethal: BoolGrid, body_radius: float, support_radius: float
) -> BoolGrid:
    res = costmap.grid.resolution
    blocked = dilate_disc(lethal, body_radius, res, outside=True)
    active = costmap.active_obstructions() > 0
    if active.any():
        blocked |= dilate_disc(active, support_radius, res, outside=False)
    return ~blocked


def _component_of(free: BoolGrid, grid: GridSpec, xy: tuple[float, float], snap_radius: float) -> BoolGrid:
    """The 4-connected component of ``free`` holding the configuration at ``xy``, or the
    nearest free one within ``snap_radius`` [m]; all False when there is none."""
    row, col = grid.world_to_cell(*xy)
    reach = math.ceil(snap_radius / grid.resolution)
    r0, r1 = max(row - reach, 0), min(row + reach + 1, grid.height)
    c0, c1 = max(col - reach, 0), min(col + reach + 1, grid.width)
    window = free[r0:r1, c0:c1] if r0 < r1 and c0 < c1 else np.zeros((0, 0), dtype=bool)
    if not window.any():
        logger.warning("no free configuration within %.2f m of (%.2f, %.2f)", snap_radius, *xy)
        return np.zeros(grid.shape, dtype=bool)
    rr, cc = np.nonzero(window)
    k = int(np.argmin((rr + r0 - row) ** 2 + (cc + c0 - col) ** 2))
    seed = (int(rr[k] + r0), int(cc[k] + c0))
    labels, _ = ndimage.label(free, structure=FOUR_CONNECTED)
    return np.asarray(labels == labels[seed])


def reachable_floor(
    costmap: LayeredCostmap,
    robot_xy: tuple[float, float],
    body_radius: float = PR2_BASE.body_radius,
    support_radius: float = PR2_BASE.support_radius,
) -> BoolGrid:
    """Configurations the base could reach from ``robot_xy`` [m] if unscanned space were
    free: the body disc off map and obstacle cells, the support disc off active
    obstructions (optimistic; see the module docstring)."""
    free = _free_configurations(costmap, costmap.lethal(unscanned_is_lethal=False), body_radius, support_radius)
    return _component_of(free, costmap.grid, robot_xy, snap_radius=0.5 * body_radius)


def reachable_now(
    costmap: LayeredCostmap,
    robot_xy: tuple[float, float],
    body_radius: float = PR2_BASE.body_radius,
    support_radius: float = PR2_BASE.support_radius,
) -> BoolGrid:
    """Configurations the base can drive to now: like :func:`reachable_floor` but unscanned
    cells are lethal, except those under the body disc at ``robot_xy`` (it stands there;
    the disc is grown by half a cell diagonal so that the robot's own cell is free)."""
    lethal = costmap.lethal(unscanned_is_lethal=True)
    # Grown by half a cell diagonal so that the configuration of the robot's own cell is free.
    under_robot = disc_cells(costmap.grid, robot_xy, body_radius + math.sqrt(0.5) * costmap.grid.resolution)
    lethal &= ~(under_robot & ~costmap.static & ~costmap.obstacles)
    free = _free_configurations(costmap, lethal, body_radius, support_radius)
    return _component_of(free, costmap.grid, robot_xy, snap_radius=2.0 * costmap.grid.resolution)


def searchable_floor(
    costmap: LayeredCostmap, reachable: BoolGrid, body_radius: float = PR2_BASE.body_radius
) -> BoolGrid:
    """Floor cells (not map, obstacle or active obstruction) that the body disc sweeps
    over the ``reachable`` configurations."""
    swept = dilate_disc(reachable, body_radius, costmap.grid.resolution, outside=False)
    floor = ~costmap.static & ~costmap.obstacles & (costmap.active_obstructions() == 0)
    return np.asarray(swept & floor)


def seen_floor(
    costmap: LayeredCostmap, robot_xy: tuple[float, float], visited: Sequence[tuple[float, float]], body_radius: float
) -> BoolGrid:
    """Known cells plus the floor under the body now and at visited positions."""
    seen = costmap.known()
    for xy in (robot_xy, *visited):
        seen = seen | disc_cells(costmap.grid, (float(xy[0]), float(xy[1])), body_radius)
    return np.asarray(seen)


def coverage(
    costmap: LayeredCostmap,
    robot_xy: tuple[float, float],
    body_radius: float = PR2_BASE.body_radius,
    support_radius: float = PR2_BASE.support_radius,
    visited: Sequence[tuple[float, float]] = (),
) -> float:
    """Fraction in [0, 1] of the searchable floor that is seen (module docstring); 1.0 when
    there is no searchable floor at all."""
    search = searchable_floor(costmap, reachable_floor(costmap, robot_xy, body_radius, support_radius), body_radius)
    total = int(search.sum())
    if total == 0:
        return 1.0
    seen = seen_floor(costmap, robot_xy, visited, body_radius)
    return float((search & seen).sum()) / total
