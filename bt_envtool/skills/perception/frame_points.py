"""One frame's points prepared once for every perception skill that reads them.

Scanned space, candidate clustering and obstruction detection each used to find, on their
own, every point's map cell and whether it lies inside a self-filter box (the robot's
body, its arms, what it carries): the same per-point work three times a frame, and the
box test alone cost as much as the rest. :func:`prepare_frame_points` does it once:

* ``z`` and ``depth``: contiguous flat copies (a column of the (H, W, 3) point image is a
  strided view, slow to scan);
* ``cell`` and ``in_grid``: each pixel's flat map cell (row * width + col, the arithmetic
  of :func:`~bt_envtool.skills.perception.scanned_space.cell_indices`, so the same cell);
* ``robot``: which pixels' points lie inside a self-filter box. The exact test
  (:func:`~bt_envtool.skills.perception.boxes.inside_any_box`) runs only on the points in
  cells a box can reach (its circumscribed circle, one cell of slack) or outside the
  grid; no other point can be inside a box.

Each skill takes the result as an optional ``points`` argument and gives the same answer
with it as without it (tests/skills/perception/test_frame_points.py). Units: metres.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from bt_envtool.robot import CameraFrame
from bt_envtool.skills.map.grid import GridSpec
from bt_envtool.skills.perception.boxes import OrientedBox, inside_any_box
from bt_envtool.skills.perception.observations import frame_problem

__all__ = ["FramePoints", "box_reach_cells", "flat_cells", "prepare_frame_points"]


@dataclass(frozen=True, eq=False)
class FramePoints:
    """Per-pixel arrays of one frame, flat in row-major pixel order (H * W,).

    Attributes:
        frame: the frame they belong to (a skill handed another frame ignores them).
        grid: the map grid of ``cell``.
        exclude: the self-filter boxes of ``robot``.
        problem: :func:`~bt_envtool.skills.perception.observations.frame_problem`'s answer.
        z: world height [m] of each pixel's point (NaN without a return).
        depth: depth along the optical axis [m] (0 without a return).
        cell: flat map cell index (0 where ``in_grid`` is False).
        in_grid: the point falls inside the grid.
        robot: the point lies inside a self-filter box.
    """

    frame: CameraFrame
    grid: GridSpec
    exclude: tuple[OrientedBox, ...]
    problem: str | None
    z: NDArray[np.float32]
    depth: NDArray[np.float32]
    cell: NDArray[np.intp]
    in_grid: NDArray[np.bool_]
    robot: NDArray[np.bool_]

    def matches(self, frame: CameraFrame, grid: GridSpec | None, exclude: Sequence[OrientedBox]) -> bool:
        """Whether these arrays were prepared for this frame, grid (None: any) and boxes."""
        return self.frame is frame and (grid is None or grid == self.grid) and self.exclude == tuple(exclude)


def flat_cells(
    grid: GridSpec, x: NDArray[np.floating], y: NDArray[np.floating]
) -> tuple[NDArray[np.intp], NDArray[np.bool_]]:
    """Flat cell index (row * width + col; 0 where out of bounds or NaN) and in-bounds mask
    of points given by their x and y [m], computed in the points' own precision."""
    cols = np.floor((x - grid.origin_x) / grid.resolution)
    rows = np.floor((y - grid.origin_y) / grid.resolution)
    if grid.width * grid.height >= 2**24:  # flat indices past float32's exact integers
        with np.errstate(invalid="ignore"):  # NaN casts to some integer; ``ok`` rejects it
            cols, rows = cols.astype(np.intp), rows.astype(np.intp)
    # Whole-valued floats compare with the bounds as their integers do (NaN: never inside).
    with np.errstate(invalid="ignore"):
        ok = (rows >= 0) & (rows < grid.height) & (cols >= 0) & (cols < grid.width)
    rows *= grid.width
    rows += cols
    rows[~ok] = 0
    return rows.astype(np.intp), ok


def box_reach_cells(grid: GridSpec, boxes: Sequence[OrientedBox], slack_cells: int = 0) -> NDArray[np.bool_]:
    """Flat mask of the cells within reach of any box's footprint (its circumscribed
    circle), grown by ``slack_cells`` on every side."""
    mask = np.zeros(grid.shape, dtype=bool)
    for box in boxes:
        reach = 0.5 * math.hypot(box.size[0], box.size[1])
        r0, c0 = grid.world_to_cell(box.center[0] - reach, box.center[1] - reach)
        r1, c1 = grid.world_to_cell(box.center[0] + reach, box.center[1] + reach)
        r0, c0, r1, c1 = r0 - slack_cells, c0 - slack_cells, r1 + slack_cells, c1 + slack_cells
        mask[max(r0, 0) : max(r1 + 1, 0), max(c0, 0) : max(c1 + 1, 0)] = True
    return mask.reshape(-1)


def prepare_frame_points(frame: CameraFrame, grid: GridSpec, exclude: Sequence[OrientedBox] = ()) -> FramePoints:
    """The per-pixel arrays of ``frame`` for ``grid`` and the self-filter boxes ``exclude``
    (see the module docstring). An unusable frame gets empty arrays and its problem."""
    boxes = tuple(exclude)
    problem = frame_problem(frame)
    if problem is not None:
        empty = np.zeros(0, dtype=np.float32)
        none = np.zeros(0, dtype=bool)
        return FramePoints(frame, grid, boxes, problem, empty, empty, np.zeros(0, np.intp), none, none)
    pts = np.asarray(frame.points_world)
    z = np.ascontiguousarray(pts[..., 2]).reshape(-1)
    depth = np.ascontiguousarray(frame.depth).reshape(-1)
    cell, in_grid = flat_cells(grid, pts[..., 0].reshape(-1), pts[..., 1].reshape(-1))
    robot = _inside_boxes(pts.reshape(-1, 3), z, cell, in_grid, grid, boxes)
    for array in (z, depth, cell, in_grid, robot):  # shared with the compute thread: never written
        array.setflags(write=False)
    return FramePoints(frame, grid, boxes, problem, z, depth, cell, in_grid, robot)


# A cell counts as wholly inside a box's footprint only with this much room [m]: far above
# float32 rounding at building scale (~1 um at 10 m), so each of its points passes the
# exact xy test too.
_INNER_MARGIN = 1e-3


def _cell_codes(grid: GridSpec, box: OrientedBox) -> tuple[NDArray[np.intp], NDArray[np.uint8]]:
    """The flat cells within the box's reach and a code for each: 0 where the cell lies
    wholly outside the box's footprint, 2 wholly inside it (``_INNER_MARGIN`` from its
    sides either way), 1 where it may straddle a side."""
    idx = np.flatnonzero(box_reach_cells(grid, (box,), slack_cells=1))
    rows, cols = np.divmod(idx, grid.width)
    c, s = math.cos(box.yaw), math.sin(box.yaw)
    hx, hy = 0.5 * box.size[0], 0.5 * box.size[1]

    def local(dr: float, dc: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        dx = grid.origin_x + (cols + dc) * grid.resolution - box.center[0]
        dy = grid.origin_y + (rows + dr) * grid.resolution - box.center[1]
        return np.abs(c * dx + s * dy), np.abs(-s * dx + c * dy)

    inner = np.ones(len(idx), dtype=bool)
    for dr in (0, 1):
        for dc in (0, 1):
            u, v = local(dr, dc)
            inner &= (u <= hx - _INNER_MARGIN) & (v <= hy - _INNER_MARGIN)
    u, v = local(0.5, 0.5)  # the cell's centre: outside when farther than its half-diagonal
    gap = np.hypot(np.maximum(u - hx, 0.0), np.maximum(v - hy, 0.0))
    near = gap <= grid.resolution * math.sqrt(0.5) + _INNER_MARGIN
    return idx, np.where(inner, 2, np.where(near, 1, 0)).astype(np.uint8)


@dataclass(frozen=True, eq=False)
class _CellTable:
    """Per flat cell: ``kind`` 0 (no box near), 1 (only boxes it lies wholly inside, at
    most two: their height tests decide), 2 (test in full); for kind 1 the boxes' count,
    centre heights and half heights [m] (float32, as :meth:`OrientedBox.contains` compares
    them)."""

    kind: NDArray[np.uint8]
    inner_count: NDArray[np.int8]
    center_z: NDArray[np.float32]  # (2, cells)
    half_z: NDArray[np.float32]  # (2, cells)


def _cell_table(grid: GridSpec, boxes: tuple[OrientedBox, ...]) -> _CellTable:
    n = grid.width * grid.height
    inner_count = np.zeros(n, dtype=np.int8)
    straddled = np.zeros(n, dtype=bool)
    center_z = np.zeros((2, n), dtype=np.float32)
    half_z = np.zeros((2, n), dtype=np.float32)
    for box in boxes:
        idx, code = _cell_codes(grid, box)
        straddled[idx[code == 1]] = True
        inner = idx[code == 2]
        slot = inner_count[inner]
        for k in (0, 1):
            cells = inner[slot == k]
            center_z[k, cells] = box.center[2]
            half_z[k, cells] = 0.5 * box.size[2]
        inner_count[inner] += 1
    kind = (inner_count > 0).astype(np.uint8)
    kind[straddled | (inner_count > 2)] = 2
    return _CellTable(kind, inner_count, center_z, half_z)


def _inside_boxes(
    pts: NDArray[np.float32],
    z: NDArray[np.float32],
    cell: NDArray[np.intp],
    in_grid: NDArray[np.bool_],
    grid: GridSpec,
    boxes: tuple[OrientedBox, ...],
) -> NDArray[np.bool_]:
    """Which of the (N, 3) points lie inside a box: what :func:`inside_any_box` says, with
    the exact test run only where it can decide. A point in a cell no box reaches is
    outside; in a cell wholly inside the footprints of the boxes that reach it only the
    height tests of :meth:`OrientedBox.contains` are left (the same float32 arithmetic);
    elsewhere (near a box's sides, or off the grid) the full test runs."""
    robot = np.zeros(len(z), dtype=bool)
    if not boxes:
        return robot
    table = _cell_table(grid, boxes)
    kind = table.kind[cell]
    off = np.flatnonzero(~in_grid)
    kind[off] = np.where(np.isfinite(z[off]), 2, 0)  # off the grid: the full test; no return: never inside
    inner = np.flatnonzero(kind == 1)
    inner_cell, inner_z = cell[inner], z[inner]
    hit = np.abs(inner_z - table.center_z[0, inner_cell]) <= table.half_z[0, inner_cell]
    two = np.flatnonzero(table.inner_count[inner_cell] == 2)
    if len(two):
        second = np.abs(inner_z[two] - table.center_z[1, inner_cell[two]]) <= table.half_z[1, inner_cell[two]]
        hit[two] |= second
    robot[inner] = hit
    full = np.flatnonzero(kind == 2)
    if len(full):
        robot[full] = inside_any_box(pts[full], boxes)
    return robot
