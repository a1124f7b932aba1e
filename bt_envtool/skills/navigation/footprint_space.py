"""The configuration space of a polygon footprint over (cell, heading): per-heading layers
built by rotated-kernel dilation (issue 12: plan the base as its real rectangle).

A configuration is the base centre at a cell centre at one of ``K`` headings
``theta_k = 2 pi k / K``. Layers, each of shape (K, height, width)
(:func:`build_footprint_space`):

* ``blocked[k]`` (hard): the footprint at ``theta_k`` overlaps a lethal cell (the body any
  lethal cell, a carried load the map's and seen obstacles' cells outside ``load_exempt``:
  it passes above unscanned floor); outside the map is lethal.
  It is the dilation of the lethal mask by the footprint's exact cell-overlap kernel at
  that heading (:func:`~bt_envtool.skills.map.footprint.overlap_kernel`).
* ``sweep[k]`` (hard, rotations): turning in place between ``theta_k`` and
  ``theta_{k+1}`` would overlap a lethal cell: the dilation by the OR of the footprint's
  kernels at ``_SWEEP_STEPS + 1`` angles over that step (the sampled sweep misses at most
  ``r (1 - cos(pi / (K * _SWEEP_STEPS)))`` of the true one, under 2 mm for a 1.4 m radius).
* ``tight[k]`` (a cost, never a constraint): the footprint grown by ``clearance`` [m]
  overlaps a lethal cell; every move out of such a configuration costs extra, so that paths keep
  clear of walls where there is room (Nav2's inflation, as a cost per configuration).
* ``obstruction[k]`` (soft): the id of the obstruction the wheel-support rectangle at
  ``theta_k`` overlaps (0 for none). When it overlaps several, the nearest one to the
  base centre (by cell-centre distance: one candidate id per cell, whatever the heading),
  so that the heuristic of :mod:`~bt_envtool.skills.navigation.lattice_heuristic` can
  bound entries per cell. A placed board (traversable override) is crossed by the wheel
  rectangle at the heading along it: the support is always the rectangle at the
  configuration's own heading, the heading the follower holds.

Symmetry: a footprint that a quarter (half) turn maps onto itself has layers that repeat
every ``K / 4`` (``K / 2``) headings; only the distinct ones are computed, and kernels are
cached per footprint, heading count and cell size.

Units: metres, radians; layers on the costmap's grid, indexed ``[k, row, col]``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import cv2
import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

from bt_envtool.geometry import BoolGrid, Pose2D
from bt_envtool.skills.map.costmap import LayeredCostmap
from bt_envtool.skills.map.footprint import Footprint, overlap_kernel, rotate
from bt_envtool.skills.map.grid import GridSpec
from bt_envtool.skills.navigation.pivot_turns import PivotLayers, pivot_layers

_SWEEP_STEPS = 4  # sub-steps sampled per heading step for the swept kernels
_FFT_ABOVE = 600  # kernels with more cells than this are applied by correlation (FFT), not dilation


@dataclass(frozen=True)
class FootprintSpace:
    """Per-heading configuration-space layers (see the module docstring).

    Attributes:
        grid: the costmap's grid.
        headings: K, the number of headings over a full turn.
        blocked: (K, H, W) bool, the footprint at that heading overlaps a lethal cell.
        sweep: (K, H, W) bool, turning from heading k to k+1 (mod K) is blocked.
        tight: (K, H, W) bool, within the clearance margin of a lethal cell.
        obstruction: (K, H, W) int32, the obstruction the wheel support overlaps (0: none).
        nearest_id: (H, W) int32, the one obstruction a configuration at that cell can be in.
        pivots: the loaded robot's pivot turns (:mod:`~bt_envtool.skills.navigation.pivot_turns`),
            or None (no such moves).
    """

    grid: GridSpec
    headings: int
    blocked: NDArray[np.bool_]
    sweep: NDArray[np.bool_]
    tight: NDArray[np.bool_]
    obstruction: NDArray[np.int32]
    nearest_id: NDArray[np.int32]
    pivots: PivotLayers | None = None

    def heading(self, k: int) -> float:
        """Yaw [rad] of heading index ``k``, in [-pi, pi)."""
        return heading_yaw(k, self.headings)

    def heading_index(self, yaw: float) -> int:
        """The heading index nearest ``yaw`` [rad]."""
        return round(yaw / (2.0 * math.pi / self.headings)) % self.headings

    def pose_blocked(self, pose: Pose2D) -> bool:
        """Whether a pose at its cell's centre is blocked: at a lattice heading its layer;
        between two the sweep between them (conservative); outside the map, True."""
        row, col = self.grid.world_to_cell(pose.x, pose.y)
        if not self.grid.in_bounds(row, col):
            return True
        k, exact = self.bracket(pose.yaw)
        return bool(self.blocked[k, row, col] if exact else self.sweep[k, row, col])

    def pose_obstruction(self, pose: Pose2D) -> int:
        """The obstruction id of a pose (its cell, the nearer bracketing heading's support;
        between two headings the id of either that is not 0)."""
        row, col = self.grid.world_to_cell(pose.x, pose.y)
        if not self.grid.in_bounds(row, col):
            return 0
        k, exact = self.bracket(pose.yaw)
        ids = self.obstruction[k, row, col], self.obstruction[(k + 1) % self.headings, row, col]
        return int(ids[0] if exact or ids[0] else ids[1])

    def bracket(self, yaw: float) -> tuple[int, bool]:
        """The heading index at or below ``yaw`` and whether ``yaw`` is that heading (1e-6 rad)."""
        step = 2.0 * math.pi / self.headings
        q = (yaw % (2.0 * math.pi)) / step
        nearest = round(q)
        if abs(q - nearest) * step <= 1e-6:
            return nearest % self.headings, True
        return math.floor(q) % self.headings, False


def heading_yaw(k: int, headings: int) -> float:
    """Yaw [rad] of heading index ``k`` of ``headings``, wrapped into [-pi, pi)."""
    yaw = 2.0 * math.pi * (k % headings) / headings
    return yaw - 2.0 * math.pi if yaw >= math.pi else yaw


def _period(footprint: Footprint, headings: int) -> int:
    """How many headings the layers take to repeat (the footprint's symmetry)."""
    n = footprint.symmetry()
    return headings // n if headings % n == 0 else headings


@lru_cache(maxsize=64)
def footprint_kernels(
    footprint: Footprint, headings: int, resolution: float, clearance: float
) -> tuple[tuple[NDArray[np.uint8], ...], ...]:
    """Kernels for every distinct heading, cached: per part (body, then load), the overlap
    kernels, the swept kernels, and (body and load together) the clearance kernels."""
    period = _period(footprint, headings)
    step = 2.0 * math.pi / headings
    out: list[tuple[NDArray[np.uint8], ...]] = []
    for part in footprint.parts():
        out.append(tuple(overlap_kernel(part, k * step, resolution) for k in range(period)))
        sweeps = []
        for k in range(period):
            ks = [overlap_kernel(part, (k + j / _SWEEP_STEPS) * step, resolution) for j in range(_SWEEP_STEPS + 1)]
            sweeps.append(_union_kernels(ks))
        out.append(tuple(sweeps))
    grown = footprint.with_margin(footprint.margin + clearance).parts()
    tight = []
    for k in range(period):
        tight.append(_union_kernels([overlap_kernel(p, k * step, resolution) for p in grown]))
    out.append(tuple(tight))
    return tuple(out)


def _union_kernels(kernels: list[NDArray[np.uint8]]) -> NDArray[np.uint8]:
    """The OR of centred kernels of different sizes (centred in the largest)."""
    size = max(k.shape[0] for k in kernels)
    out = np.zeros((size, size), dtype=np.uint8)
    for k in kernels:
        o = (size - k.shape[0]) // 2
        out[o : o + k.shape[0], o : o + k.shape[1]] |= k
    return out


def dilate(mask: BoolGrid, kernel: NDArray[np.uint8], outside: bool) -> BoolGrid:
    """Configurations (cell centres) whose kernel offsets reach a True cell of ``mask``;
    ``outside`` is the value beyond the map. Large kernels go by FFT correlation."""
    if int(kernel.sum()) <= _FFT_ABOVE:
        out = cv2.dilate(mask.astype(np.uint8), kernel, borderType=cv2.BORDER_CONSTANT, borderValue=1 if outside else 0)
        return out.astype(bool)
    r = kernel.shape[0] // 2
    padded = np.pad(mask.astype(np.float32), r, constant_values=1.0 if outside else 0.0)
    corr = cv2.filter2D(padded, -1, kernel.astype(np.float32), borderType=cv2.BORDER_CONSTANT)
    return np.asarray(corr[r:-r, r:-r] > 0.5)


def _layers(mask: BoolGrid, kernels: tuple[NDArray[np.uint8], ...], headings: int, outside: bool) -> NDArray[np.bool_]:
    """(K, H, W): the dilation by each distinct kernel, repeated over the headings."""
    distinct = np.stack([dilate(mask, k, outside) for k in kernels])
    return distinct[np.arange(headings) % len(kernels)]


def build_footprint_space(
    costmap: LayeredCostmap,
    footprint: Footprint,
    headings: int = 16,
    unscanned_is_lethal: bool = True,
    load_exempt: BoolGrid | None = None,
    clearance: float = 0.0,
    obstructions_hard: bool = False,
    pivots: bool = False,
) -> FootprintSpace:
    """The layers of the module docstring for ``footprint`` on ``costmap``.

    ``clearance`` [m] (0: no ``tight`` layer) grows the footprint for the cost layer.
    ``obstructions_hard`` makes every configuration whose support overlaps an active
    obstruction blocked (carrying: the load must never be driven across one). ``pivots``
    adds the pivot turns of a footprint with a load
    (:mod:`~bt_envtool.skills.navigation.pivot_turns`).
    """
    if headings < 4 or headings % 4:
        raise ValueError(f"headings must be a positive multiple of 4, got {headings}")
    grid = costmap.grid
    lethal = costmap.lethal(unscanned_is_lethal)
    kernels = footprint_kernels(footprint, headings, grid.resolution, clearance)
    blocked = _layers(lethal, kernels[0], headings, True)
    sweep = _layers(lethal, kernels[1], headings, True)
    pivot = None
    if footprint.load is not None:
        # The load passes above the floor: the map and seen obstacles stop it, unscanned
        # floor does not (the wheels need seen floor; the path guard checks the same).
        hard = costmap.lethal(False)
        load_lethal = hard if load_exempt is None else hard & ~load_exempt
        blocked |= _layers(load_lethal, kernels[2], headings, True)
        sweep |= _layers(load_lethal, kernels[3], headings, True)
        if pivots:
            pivot = pivot_layers(costmap, footprint, headings, lethal, load_lethal, obstructions_hard, dilate)
    tight = _layers(lethal, kernels[-1], headings, True) if clearance > 0.0 else np.zeros_like(blocked)
    obstruction, nearest = _obstruction_layers(costmap, footprint, headings)
    if obstructions_hard:
        blocked |= obstruction > 0
        sweep |= (obstruction > 0) | (np.roll(obstruction, -1, axis=0) > 0)
        obstruction = np.zeros_like(obstruction)
    return FootprintSpace(grid, headings, blocked, sweep, tight & ~blocked, obstruction, nearest, pivot)


@lru_cache(maxsize=64)
def _support_kernels(
    half_extents: tuple[float, float], headings: int, resolution: float
) -> tuple[NDArray[np.uint8], ...]:
    """The wheel-support rectangle's overlap kernels over half a turn (its symmetry)."""
    hl, hw = half_extents
    rect = np.array([[-hl, -hw], [hl, -hw], [hl, hw], [-hl, hw]])
    step = 2.0 * math.pi / headings
    return tuple(overlap_kernel(rect, k * step, resolution) for k in range(headings // 2))


def _obstruction_layers(
    costmap: LayeredCostmap, footprint: Footprint, headings: int
) -> tuple[NDArray[np.int32], NDArray[np.int32]]:
    """``obstruction`` (K, H, W) and ``nearest_id`` (H, W) of the module docstring, computed
    on the bounding box of what the support can reach from the active obstructions."""
    grid = costmap.grid
    active = costmap.active_obstructions()
    obstruction = np.zeros((headings, *grid.shape), dtype=np.int32)
    nearest = np.zeros(grid.shape, dtype=np.int32)
    rows, cols = np.nonzero(active)
    if not rows.size:
        return obstruction, nearest
    hl, hw = footprint.support_half_extents
    pad = math.ceil(math.hypot(hl, hw) / grid.resolution) + 2
    r0, r1 = max(rows.min() - pad, 0), min(rows.max() + pad + 1, grid.height)
    c0, c1 = max(cols.min() - pad, 0), min(cols.max() + pad + 1, grid.width)
    crop = active[r0:r1, c0:c1]
    _, (ir, ic) = ndimage.distance_transform_edt(crop == 0, return_indices=True)
    ids = crop[ir, ic]
    kernels = _support_kernels(footprint.support_half_extents, headings, grid.resolution)
    inside = _layers(crop > 0, kernels, headings, False)
    obstruction[:, r0:r1, c0:c1] = np.where(inside, ids[None], 0)
    nearest[r0:r1, c0:c1] = np.where(inside.any(axis=0), ids, 0)
    return obstruction, nearest


def support_world(footprint: Footprint, pose: Pose2D) -> NDArray[np.float64]:
    """The wheel-support rectangle (4, 2) [m] at ``pose`` (world frame)."""
    return rotate(footprint.support_polygon(), pose.yaw) + np.array([pose.x, pose.y])
