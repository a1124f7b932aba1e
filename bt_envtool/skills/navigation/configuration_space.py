"""The configuration space of the holonomic base on the costmap's grid (paper IV-B).

One configuration per costmap cell (the base centre at the cell centre), 8-connected.
Layers (:func:`build_config_space`):

* hard: a configuration is blocked when the body disc (radius ``body_radius`` [m]) overlaps
  a lethal costmap cell (``costmap.lethal(unscanned_is_lethal)``). Space outside the map
  is lethal (as in :mod:`bt_envtool.skills.navigation.floor_coverage`).
* soft: a configuration is *in obstruction k* when the support disc (radius
  ``support_radius`` [m], the disc holding the wheel contacts) overlaps a cell of active
  obstruction ``k``. When the disc overlaps several obstructions the configuration is
  attributed to the nearest one (by cell-centre distance). Near a traversable override (a
  placed board) the support may instead be the wheels' rectangle at every one of several
  headings (``support_half_extents``).

"Overlaps a cell" is exact for square cells: the disc overlaps cell ``q`` when the
distance from the disc centre to the square ``q`` is below the radius; the layers are the
binary dilation of the lethal / obstruction cells by that rounded-square kernel
(:mod:`bt_envtool.skills.map.kernels`).

Moves (:data:`MOVES`, :func:`move_masks`): the 8 neighbours, length 1 or sqrt(2) cells. A
diagonal move also needs both orthogonal neighbours unblocked (no cutting past a lethal
corner). Obstruction membership plays no part in which moves exist, only in what they
cost (:mod:`bt_envtool.skills.navigation.relaxed_search`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import cv2
import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

from bt_envtool.skills.map.costmap import LayeredCostmap
from bt_envtool.skills.map.grid import GridSpec
from bt_envtool.skills.map.kernels import dilate_disc, rectangle_kernel

SQRT2 = math.sqrt(2.0)
# (d_row, d_col, length [cells]); bit k of a move mask allows MOVES[k].
MOVES: tuple[tuple[int, int, float], ...] = (
    (0, 1, 1.0),
    (0, -1, 1.0),
    (1, 0, 1.0),
    (-1, 0, 1.0),
    (1, 1, SQRT2),
    (1, -1, SQRT2),
    (-1, 1, SQRT2),
    (-1, -1, SQRT2),
)


class ConfigSpaceParams(Protocol):
    """The footprint the layers are built for (a
    :class:`~bt_envtool.skills.navigation.relaxed_planner.PlannerConfig` is one; its
    docstring says what each attribute means): ``body_radius`` and ``support_radius`` [m],
    ``support_half_extents`` (half length, half width [m]) or None, ``support_headings``
    and ``unscanned_is_lethal``."""

    @property
    def body_radius(self) -> float: ...
    @property
    def support_radius(self) -> float: ...
    @property
    def support_half_extents(self) -> tuple[float, float] | None: ...
    @property
    def support_headings(self) -> int: ...
    @property
    def unscanned_is_lethal(self) -> bool: ...


@dataclass(frozen=True)
class ConfigSpace:
    """Configuration-space layers on the costmap's grid (see the module docstring).

    Attributes:
        grid: the costmap's grid.
        blocked: True where the body disc overlaps a lethal cell (hard).
        obstruction: id of the obstruction the support disc overlaps (soft), 0 for none.
    """

    grid: GridSpec
    blocked: NDArray[np.bool_]
    obstruction: NDArray[np.int32]


def _support_overlaps(
    mask: NDArray[np.bool_], traversable: NDArray[np.bool_], config: ConfigSpaceParams, resolution: float
) -> NDArray[np.bool_]:
    """Configurations whose support overlaps a True cell: the support disc, or near a
    ``traversable`` cell the wheels' rectangle at every sampled heading (``PlannerConfig``)."""
    disc = dilate_disc(mask, config.support_radius, resolution, outside=False)
    if config.support_half_extents is None or not traversable.any():
        return disc
    hl, hw = config.support_half_extents
    rect = np.ones(mask.shape, dtype=bool)
    for k in range(config.support_headings):
        yaw = 0.5 * math.pi * k / config.support_headings
        kernel = rectangle_kernel(hl, hw, yaw, resolution)
        rect &= cv2.dilate(mask.astype(np.uint8), kernel, borderType=cv2.BORDER_CONSTANT, borderValue=0).astype(bool)
    on_board = dilate_disc(traversable, config.support_radius, resolution, outside=False)
    return np.where(on_board, rect, disc)


def build_config_space(
    costmap: LayeredCostmap, config: ConfigSpaceParams, blocked: NDArray[np.bool_] | None = None
) -> ConfigSpace:
    """The hard and soft configuration-space layers for ``config``'s footprint (the hard
    layer given as ``blocked`` when the caller computed it for another footprint)."""
    grid = costmap.grid
    if blocked is None:
        blocked = dilate_disc(
            costmap.lethal(config.unscanned_is_lethal), config.body_radius, grid.resolution, outside=True
        )
    elif blocked.shape != grid.shape:
        raise ValueError(f"blocked layer shape {blocked.shape} does not match the grid {grid.shape}")
    active = costmap.active_obstructions()
    obstruction = np.zeros(grid.shape, dtype=np.int32)
    rows, cols = np.nonzero(active)
    if rows.size:
        # Nearest obstruction id by an exact EDT, on the bounding box of what the disc reaches.
        pad = math.ceil(config.support_radius / grid.resolution) + 2
        r0, r1 = max(rows.min() - pad, 0), min(rows.max() + pad + 1, grid.height)
        c0, c1 = max(cols.min() - pad, 0), min(cols.max() + pad + 1, grid.width)
        crop = active[r0:r1, c0:c1]
        inside = _support_overlaps(crop > 0, costmap.traversable[r0:r1, c0:c1], config, grid.resolution)
        _, (ir, ic) = ndimage.distance_transform_edt(crop == 0, return_indices=True)
        obstruction[r0:r1, c0:c1] = np.where(inside, crop[ir, ic], 0)
    return ConfigSpace(grid=grid, blocked=blocked, obstruction=obstruction)


def move_masks(allowed: NDArray[np.bool_], unblocked: NDArray[np.bool_]) -> NDArray[np.uint8]:
    """Bit k set where ``MOVES[k]`` leads to an ``allowed`` configuration without cutting a
    blocked corner (a diagonal needs both orthogonal neighbours ``unblocked``)."""
    h, w = allowed.shape
    pa = np.pad(allowed, 1)
    pu = np.pad(unblocked, 1)
    masks = np.zeros((h, w), dtype=np.uint8)
    for bit, (dr, dc, _) in enumerate(MOVES):
        ok = pa[1 + dr : 1 + dr + h, 1 + dc : 1 + dc + w]
        if dr and dc:
            ok = ok & pu[1 + dr : 1 + dr + h, 1 : 1 + w] & pu[1 : 1 + h, 1 + dc : 1 + dc + w]
        masks |= ok.astype(np.uint8) << bit
    return masks
