"""The layered costmap that planning consumes (paper IV: execution monitoring).

Layers, all on one :class:`~bt_envtool.skills.map.grid.GridSpec`:

* ``static``: occupied by the a-priori map (walls, map boxes). Hard.
* ``scanned``: cells the head camera has seen as free floor at floor height. The robot may
  enter only scanned cells (unscanned space is hard unless a planner is told otherwise).
* ``obstacles``: cells where the camera saw something above the floor that the map does
  not explain (pedestals, boxes). Hard.
* ``obstructions``: int32 ids of soft ground obstructions (holes, spills); 0 = none.
* ``traversable``: overrides that make obstruction cells drivable again (a placed board).

:func:`rasterise_obstructions` rewrites the obstruction layer from the reported tracks.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from bt_envtool.geometry import BoolGrid, FloatArray
from bt_envtool.skills.map.grid import GridSpec
from bt_envtool.skills.map.static_map import rasterise_convex


@dataclass
class LayeredCostmap:
    """Mutable layers on one grid. See the module docstring for their meaning."""

    grid: GridSpec
    static: BoolGrid
    scanned: BoolGrid = field(init=False)
    obstacles: BoolGrid = field(init=False)
    obstructions: NDArray[np.int32] = field(init=False)
    traversable: BoolGrid = field(init=False)

    def __post_init__(self) -> None:
        if self.static.shape != self.grid.shape:
            raise ValueError(f"static layer shape {self.static.shape} does not match grid {self.grid.shape}")
        self.scanned = np.zeros(self.grid.shape, dtype=bool)
        self.obstacles = np.zeros(self.grid.shape, dtype=bool)
        self.obstructions = np.zeros(self.grid.shape, dtype=np.int32)
        self.traversable = np.zeros(self.grid.shape, dtype=bool)

    def known(self) -> BoolGrid:
        """Cells whose nature the robot has observed: scanned floor, obstructions, overrides."""
        return self.scanned | self.traversable | (self.obstructions > 0)

    def unscanned_at(self, row: int, col: int) -> bool:
        """Whether one cell is floor not observed yet (not known, not map, not a seen
        obstacle): :meth:`known` for one cell, without building the whole layer."""
        known = self.scanned[row, col] or self.traversable[row, col] or self.obstructions[row, col] > 0
        return not (known or self.static[row, col] or self.obstacles[row, col])

    def lethal(self, unscanned_is_lethal: bool = True) -> BoolGrid:
        """Cells the base body may never overlap: map, seen obstacles and, optionally,
        space it has not observed. Obstruction cells are known (soft), never lethal here."""
        out = self.static | self.obstacles
        if unscanned_is_lethal:
            out = out | ~self.known()
        return out

    def lethal_points(self, exempt: BoolGrid | None = None, unscanned: bool = True) -> FloatArray:
        """World xy (K, 2) [m] of the centres of the lethal cells (unscanned ones included
        unless ``unscanned`` is False) except the ``exempt`` ones: what the base's real
        rectangle must not cover."""
        lethal = self.lethal(unscanned)
        if exempt is not None:
            lethal = lethal & ~exempt
        xs, ys = self.grid.cell_centers()
        return np.column_stack([xs[lethal], ys[lethal]])

    def active_obstructions(self) -> NDArray[np.int32]:
        """Obstruction ids with the traversable override applied (0 where drivable)."""
        return np.where(self.traversable, 0, self.obstructions).astype(np.int32)

    def copy(self) -> LayeredCostmap:
        out = LayeredCostmap(self.grid, self.static.copy())
        out.scanned = self.scanned.copy()
        out.obstacles = self.obstacles.copy()
        out.obstructions = self.obstructions.copy()
        out.traversable = self.traversable.copy()
        return out


class ReportedObstruction(Protocol):
    """What the obstruction layer needs of a reported obstruction (perception's
    ``TrackedObstruction`` has it): its convex polygon (M, 2) [m] and the id planning sees."""

    @property
    def polygon(self) -> FloatArray: ...
    @property
    def report_id(self) -> int | None: ...


def rasterise_obstructions(costmap: LayeredCostmap, reported: Sequence[ReportedObstruction]) -> None:
    """Rewrite ``costmap.obstructions``: every cell sharing area with a reported polygon
    gets its report id (later reports win where polygons overlap)."""
    layer = np.zeros(costmap.grid.shape, dtype=np.int32)
    for track in reported:
        mask = np.zeros(costmap.grid.shape, dtype=bool)
        rasterise_convex(mask, costmap.grid, track.polygon)
        layer[mask] = int(track.report_id or 0)
    costmap.obstructions[:] = layer


def give_up_unseen(
    costmap: LayeredCostmap, xy: tuple[float, float], radius: float, stands_on: BoolGrid | None = None
) -> int:
    """Mark the unscanned, unmapped cells within ``radius`` [m] of ``xy`` as seen obstacles
    (in place) and return how many: floor the robot looked at for its whole patience and
    still could not see (under an object's overhang, at a wall's foot) is treated as
    blocked, so that the next plans go round it instead of waiting before it again
    (generated gen_s1_0006: 31 exploration paths, each given up after 20 s before the same
    two cells). Floor points seen there later clear the cells as any seen obstacle. The
    ``stands_on`` cells (under the robot) are floor and stay as they are: an obstacle
    under the robot would hem it in (generated gen_s1_0022, the cell beside its start)."""
    grid = costmap.grid
    xs, ys = grid.cell_centers()
    near = np.hypot(xs - xy[0], ys - xy[1]) <= radius + 0.5 * grid.resolution
    cells = near & ~costmap.known() & ~costmap.static & ~costmap.obstacles
    if stands_on is not None:
        cells &= ~stands_on
    costmap.obstacles |= cells
    return int(cells.sum())
