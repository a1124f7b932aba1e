"""Pivot turns for the loaded robot: one heading step about the middle of its extent.

Holding a board ahead, the robot is ~1.7 m long; turning in place about the base centre
sweeps a disc of its whole reach (~1.4 m radius), which no 2.3 m corridor holds. The
holonomic PR2 base can turn about any point: turning about the middle of the loaded
robot's length (base back to board tip) sweeps a disc of about half that length. A pivot
move goes from ``(cell, k)`` to ``(cell + offset, k +- 1)``: the base centre moves by
``m (u(theta_k) - u(theta_k +- step))`` (``m`` [m]: the middle ahead of the base centre,
``u`` the unit heading), rounded to whole cells. The base executes it as the follower
drives any path segment, the position and the heading interpolated together, so that is
the motion checked: the footprint sampled ``_SAMPLES`` times along it (a long load's far
end moves under 3 cm between samples), each sample's exact cell overlap, OR-ed into one
kernel per (heading, direction), and the lethal layers dilated by it (as
:mod:`~bt_envtool.skills.navigation.footprint_space` does for the other moves).

The generated buildings' fairness checks let the loaded robot pivot about its middle
(:mod:`bt_envtool.generation.carry`); without the move, a side room drawn fair
(generated gen_s1_0012) had no carry route out.

Units: metres, radians; layers on the costmap's grid, indexed ``[direction, k, row, col]``
(direction 0: to ``k + 1``, 1: to ``k - 1``).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.typing import NDArray

from bt_envtool.geometry import BoolGrid, Pose2D
from bt_envtool.skills.map.costmap import LayeredCostmap
from bt_envtool.skills.map.footprint import Footprint, footprint_cells
from bt_envtool.skills.map.grid import GridSpec

_SAMPLES = 16  # poses sampled along a pivot move, ends included


@dataclass(frozen=True)
class PivotLayers:
    """The pivot moves of a footprint space.

    Attributes:
        moves: per direction and heading, the base centre's cell offset (d_row, d_col):
            ``moves[d][k]``.
        blocked: (2, K, H, W) bool, the pivot from heading k in direction d is blocked (its
            swept footprint overlaps a lethal cell, or an obstruction under the support).
    """

    moves: tuple[tuple[tuple[int, int], ...], tuple[tuple[int, int], ...]]
    blocked: NDArray[np.bool_]


def pivot_point(footprint: Footprint) -> float:
    """The middle of the footprint's extent along the base's x [m] (base frame)."""
    xs = np.concatenate([p[:, 0] for p in footprint.parts()])
    return 0.5 * (float(xs.max()) + float(xs.min()))


@lru_cache(maxsize=32)
def pivot_moves(
    footprint: Footprint, headings: int, resolution: float
) -> tuple[tuple[tuple[int, int], ...], tuple[tuple[int, int], ...]]:
    """``moves`` of :class:`PivotLayers`: the base centre's offset in cells for a heading
    step about :func:`pivot_point`, per direction and heading."""
    m = pivot_point(footprint)
    step = 2.0 * math.pi / headings
    out: list[tuple[tuple[int, int], ...]] = []
    for d in (1, -1):
        row = []
        for k in range(headings):
            a, b = k * step, (k + d) * step
            dx, dy = m * (math.cos(a) - math.cos(b)), m * (math.sin(a) - math.sin(b))
            row.append((round(dy / resolution), round(dx / resolution)))
        out.append(tuple(row))
    return out[0], out[1]


@lru_cache(maxsize=32)
def pivot_kernels(footprint: Footprint, headings: int, resolution: float) -> tuple[tuple[NDArray[np.uint8], ...], ...]:
    """Per part (body, then load), per ``2 k + direction``: the centred kernel (rows = y)
    of every cell the part overlaps along the pivot move from a cell centre."""
    moves = pivot_moves(footprint, headings, resolution)
    step = 2.0 * math.pi / headings
    parts = footprint.parts()
    reach = max(float(np.max(np.hypot(p[:, 0], p[:, 1]))) for p in parts)
    shift = max(abs(v) for dm in moves for mv in dm for v in mv)
    r = math.ceil(reach / resolution) + shift + 2
    local = GridSpec(-(r + 0.5) * resolution, -(r + 0.5) * resolution, resolution, 2 * r + 1, 2 * r + 1)
    out = []
    for part in parts:
        kernels = []
        for k in range(headings):
            for di, d in enumerate((1, -1)):
                dr, dc = moves[di][k]
                kernel = np.zeros((2 * r + 1, 2 * r + 1), dtype=np.uint8)
                for t in np.linspace(0.0, 1.0, _SAMPLES):
                    pose = Pose2D(t * dc * resolution, t * dr * resolution, (k + t * d) * step)
                    rows, cols = footprint_cells(local, part, pose)
                    kernel[rows, cols] = 1
                kernels.append(kernel)
        out.append(tuple(kernels))
    return tuple(out)


def pivot_layers(
    costmap: LayeredCostmap,
    footprint: Footprint,
    headings: int,
    lethal: BoolGrid,
    load_lethal: BoolGrid,
    obstructions_hard: bool,
    dilate: Callable[[BoolGrid, NDArray[np.uint8], bool], BoolGrid],
) -> PivotLayers:
    """The :class:`PivotLayers` of ``footprint`` on ``costmap``: the body against
    ``lethal``, the load against ``load_lethal`` and, with ``obstructions_hard``, the body
    against every active obstruction (conservative: the support lies inside the body).
    ``dilate`` is :func:`~bt_envtool.skills.navigation.footprint_space.dilate`."""
    res = costmap.grid.resolution
    moves = pivot_moves(footprint, headings, res)
    kernels = pivot_kernels(footprint, headings, res)
    body_bad = lethal | (costmap.active_obstructions() > 0) if obstructions_hard else lethal
    masks = [body_bad, load_lethal]
    blocked = np.zeros((2, headings, *costmap.grid.shape), dtype=bool)
    for part, part_kernels in enumerate(kernels):
        for k in range(headings):
            for di in range(2):
                blocked[di, k] |= dilate(masks[part], part_kernels[2 * k + di], True)
    return PivotLayers(moves, blocked)
