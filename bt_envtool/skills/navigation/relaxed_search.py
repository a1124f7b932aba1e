"""The constraint-relaxed search over the configuration space (paper IV-B).

The objective, in cells, is path length + ``penalty_cells`` x (number of obstruction
entries), where an *entry* is a move from a configuration not in obstruction ``k`` into one
in obstruction ``k`` (:func:`path_cost_cells`). :func:`astar` searches it over flat cell
indices with the moves of :mod:`bt_envtool.skills.navigation.configuration_space`.

The cost of the "blocked" case in the paper comes from A* flooding all free space before
it pays the large penalty. Here the heuristic knows the penalty: the configurations are
grouped into regions (connected sets of one obstruction id, or obstruction-free), and a
0-1 BFS on the region adjacency graph gives the least number of entries any path from
each region to the goal needs (:func:`least_entries`). The heuristic
``octile + penalty x least_entries`` is admissible and consistent, so A* stays exact, and
it expands about as much as in the open case. Regions that cannot reach the goal have an
infinite bound and are pruned.

Exactness: priorities are quantised to 1e-7 cell so that equal-cost ties break towards
the goal (float sums of 1 and sqrt(2) in different orders differ by rounding), and an
improvement below 1e-9 cell is treated as rounding, not as a better path. The returned
cost is within 1e-7 cell plus 1e-9 cell per path cell of the optimum (far below 1e-6 m).

Speed: the search is pure Python ``heapq`` at about 3 us per expansion (figures for the
whole call in :mod:`bt_envtool.skills.navigation.relaxed_planner`). The clock is read every
``_CHECK_EVERY`` expansions; past the deadline :class:`PlanningTimeout` is raised.
"""

from __future__ import annotations

import heapq
import itertools
import logging
import math
import time
from collections import deque

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

from bt_envtool.errors import PlanningTimeout
from bt_envtool.skills.map.grid import GridSpec
from bt_envtool.skills.navigation.configuration_space import MOVES, SQRT2, ConfigSpace, move_masks

logger = logging.getLogger(__name__)

_QUANTUM = 1e7  # priority quantisation [1/cell]
_IMPROVE_EPS = 1e-9  # an improvement below this [cells] is rounding noise, not a better path
_CHECK_EVERY = 256  # expansions between clock reads
# Largest octile length of a vector of Euclidean length 1: sqrt(4 - 2 sqrt(2)).
_OCTILE_PER_EUCLID = math.sqrt(4.0 - 2.0 * SQRT2)


def check_deadline(deadline: float, time_budget_s: float, doing: str) -> None:
    """Raise :class:`PlanningTimeout` when the clock (``time.perf_counter``) is past
    ``deadline`` [s]; ``time_budget_s`` [s] and ``doing`` go into the message."""
    if time.perf_counter() > deadline:
        raise PlanningTimeout(
            f"planning exceeded its {time_budget_s:.3f} s budget while {doing}",
            time_budget_s=time_budget_s,
        )


def octile_to(grid: GridSpec, goal_cell: tuple[int, int], tolerance_cells: float = 0.0) -> NDArray[np.float64]:
    """Octile distance [cells] from every cell to ``goal_cell``, less the goal tolerance."""
    gr, gc = goal_cell
    dy = np.abs(np.arange(grid.height, dtype=float) - gr)[:, None]
    dx = np.abs(np.arange(grid.width, dtype=float) - gc)[None, :]
    h = np.maximum(dx, dy) + (SQRT2 - 1.0) * np.minimum(dx, dy)
    if tolerance_cells > 0.0:
        h = np.maximum(h - _OCTILE_PER_EUCLID * tolerance_cells, 0.0)
    return h


def _region_graph(
    cspace: ConfigSpace, unblocked: NDArray[np.bool_], deadline: float, time_budget_s: float
) -> tuple[NDArray[np.int32], list[bool], list[list[int]]]:
    """Regions (connected sets of one obstruction id, or obstruction-free; labels from 1,
    0 on blocked configurations), whether each is an obstruction, and their neighbours."""
    eight = np.ones((3, 3), dtype=bool)
    ids = cspace.obstruction
    regions, n_regions = ndimage.label(unblocked & (ids == 0), structure=eight)
    is_obstruction = [False] * (n_regions + 1)
    for k, box in enumerate(ndimage.find_objects(ids), start=1):
        if box is None:
            continue
        check_deadline(deadline, time_budget_s, "labelling obstruction regions")
        labels, n = ndimage.label(unblocked[box] & (ids[box] == k), structure=eight)
        inside = labels > 0
        regions[box][inside] = labels[inside] + n_regions
        n_regions += n
        is_obstruction.extend([True] * n)
    # Region adjacency (8-neighbourhood: a superset of the moves, so the bound stays valid).
    pairs = []
    for dr, dc in ((0, 1), (1, 0), (1, 1), (1, -1)):
        a, b = _neighbour_views(regions, dr, dc)
        sel = (a > 0) & (b > 0) & (a != b)
        pairs.append(np.stack([a[sel], b[sel]], axis=1))
    edges = np.unique(np.concatenate(pairs), axis=0)
    neighbours: list[list[int]] = [[] for _ in range(n_regions + 1)]
    for a_, b_ in edges.tolist():
        neighbours[a_].append(b_)
        neighbours[b_].append(a_)
    return regions, is_obstruction, neighbours


def least_entries(
    cspace: ConfigSpace,
    unblocked: NDArray[np.bool_],
    goals: NDArray[np.bool_],
    deadline: float,
    time_budget_s: float,
) -> NDArray[np.float64]:
    """For every configuration, the least number of obstruction entries of any path to a
    goal (inf where none exists, and on blocked configurations)."""
    regions, is_obstruction, neighbours = _region_graph(cspace, unblocked, deadline, time_budget_s)
    # Backward 0-1 BFS: stepping from region r into region s costs 1 when s is an obstruction.
    least = [math.inf] * len(neighbours)
    queue: deque[int] = deque()
    for r in np.unique(regions[goals]).tolist():
        least[r] = 0.0
        queue.append(r)
    pops = 0
    while queue:
        s = queue.popleft()
        pops += 1
        if pops % _CHECK_EVERY == 0:
            check_deadline(deadline, time_budget_s, "bounding obstruction entries")
        step = 1.0 if is_obstruction[s] else 0.0
        for r in neighbours[s]:
            if least[s] + step < least[r]:
                least[r] = least[s] + step
                if step:
                    queue.append(r)
                else:
                    queue.appendleft(r)
    least[0] = math.inf
    return np.asarray(least)[regions]


def _neighbour_views(arr: NDArray[np.int32], dr: int, dc: int) -> tuple[NDArray[np.int32], NDArray[np.int32]]:
    """Two equal-shape views: ``arr[r, c]`` and ``arr[r + dr, c + dc]`` over all valid (r, c)."""
    h, w = arr.shape
    rows = slice(max(-dr, 0), h - max(dr, 0))
    cols = slice(max(-dc, 0), w - max(dc, 0))
    rows_b = slice(rows.start + dr, rows.stop + dr)
    cols_b = slice(cols.start + dc, cols.stop + dc)
    return arr[rows, cols], arr[rows_b, cols_b]


def astar(
    grid: GridSpec,
    allowed: NDArray[np.bool_],
    unblocked: NDArray[np.bool_],
    obstruction: NDArray[np.int32] | None,
    heuristic: NDArray[np.float64],
    start_cell: tuple[int, int],
    goals: NDArray[np.bool_],
    penalty_cells: float,
    deadline: float,
    time_budget_s: float,
) -> list[int] | None:
    """A* over flat cell indices; returns the cells from start to a goal, or None.

    Costs are in cells. With ``obstruction`` given, a move into a configuration of a
    different, non-zero obstruction id costs ``penalty_cells`` more. Only ``allowed``
    configurations are entered; ``heuristic`` [cells] must be consistent.

    The loop is one piece for speed: it runs about 3 us per expansion in pure Python,
    and a helper call per expansion or per move would cost a good part of that.
    """
    w = grid.width
    # Memoryviews: indexing them yields Python numbers ~5x faster than indexing arrays.
    masks = move_masks(allowed, unblocked).ravel().data
    h = np.ascontiguousarray(heuristic, dtype=np.float64).ravel().data
    is_goal = goals.astype(np.uint8).ravel().data
    ids = np.ascontiguousarray(obstruction, dtype=np.int32).ravel().data if obstruction is not None else None
    steps = [(dr * w + dc, length) for dr, dc, length in MOVES]
    moves_for = [tuple(steps[k] for k in range(8) if m >> k & 1) for m in range(256)]

    start = start_cell[0] * w + start_cell[1]
    g: dict[int, float] = {start: 0.0}
    parent: dict[int, int] = {start: -1}
    heap: list[tuple[int, float, float, int]] = [(int(h[start] * _QUANTUM), h[start], 0.0, start)]
    push, pop = heapq.heappush, heapq.heappop
    expansions = 0
    while heap:
        _, _, gc, cur = pop(heap)
        if gc > g[cur]:
            continue
        if is_goal[cur]:
            logger.debug("A* reached the goal after %d expansions", expansions)
            return _trace(parent, cur)
        expansions += 1
        if expansions % _CHECK_EVERY == 0 and time.perf_counter() > deadline:
            check_deadline(deadline, time_budget_s, f"searching ({expansions} expansions)")
        cur_id = ids[cur] if ids is not None else 0
        for off, length in moves_for[masks[cur]]:
            nb = cur + off
            ng = gc + length
            if ids is not None:
                nb_id = ids[nb]
                if nb_id and nb_id != cur_id:
                    ng += penalty_cells
            old = g.get(nb)
            if old is None or ng < old - _IMPROVE_EPS:
                g[nb] = ng
                parent[nb] = cur
                hn = h[nb]
                push(heap, (int((ng + hn) * _QUANTUM), hn, ng, nb))
    logger.debug("A* exhausted the space after %d expansions", expansions)
    return None


def _trace(parent: dict[int, int], cell: int) -> list[int]:
    """The cells from the start (parent -1) to ``cell``."""
    out = []
    while cell >= 0:
        out.append(cell)
        cell = parent[cell]
    out.reverse()
    return out


def path_cost_cells(cells: list[int], width: int, obstruction: NDArray[np.int32], penalty_cells: float) -> float:
    """The objective [cells] of a path of flat cell indices (length + penalty x entries)."""
    ids = obstruction.ravel()
    total = 0.0
    for a, b in itertools.pairwise(cells):
        diagonal = (a // width != b // width) and (a % width != b % width)
        total += SQRT2 if diagonal else 1.0
        if ids[b] and ids[b] != ids[a]:
            total += penalty_cells
    return total
