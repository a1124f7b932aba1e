"""Admissible, consistent heuristics for the search over (cell, heading)
(:mod:`~bt_envtool.skills.navigation.lattice_search`), from a 2-D relaxation of the
footprint space (:mod:`~bt_envtool.skills.navigation.footprint_space`).

Relaxation: a cell is free when the footprint is free there at *some* heading; moves are
the 8 neighbours, a diagonal needing both orthogonal neighbours free (the lattice needs them
free at its own heading); turns are free. So every lattice path projects onto a relaxed
path that is no longer, and:

* :func:`geodesic_to_goal` [cells]: the shortest relaxed distance from every cell to the
  goal set, each goal cell starting at its terminal cost (Dijkstra over the cell graph,
  ``scipy.sparse.csgraph``). It bounds the length + terminal part of the objective.
* :func:`entry_bounds`: least obstruction entries. Each cell has one candidate obstruction
  (``nearest_id``): a configuration there is in it or in none. A cell is *possible* when
  some free heading is in it, *core* when every free heading is. Cells group into regions:
  free (not possible), and per obstruction id the connected cores and the connected
  shells (possible, not core). A lattice stretch inside obstruction ``j`` stays in one
  connected set of ``j``-possible cells (a *run*), and a run that visits a core cell holds
  an entry. A 0-1 BFS over (region, paid) (paid: the current run already holds its entry)
  gives, per cell, ``E0`` (nothing paid) and ``E1`` (paid) entries at least; the
  heuristic of a configuration uses ``E1`` when it is inside an obstruction, else ``E0``.
  ``E1 <= E0 <= E1 + 1`` and the per-move cases make it consistent (module tests check
  the resulting costs against a brute-force Dijkstra).

Units: cells (the search works in cells; multiply by the resolution for metres).
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from bt_envtool.skills.navigation.configuration_space import MOVES

_EIGHT = np.ones((3, 3), dtype=bool)
_TINY = 1e-9  # [cells] added to virtual-source edges (csgraph drops explicit zeros)


_NEIGHBOURS = MOVES  # the eight grid moves (d_row, d_col, length [cells])
Jump = tuple[int, int, NDArray[np.bool_]]  # (d_row, d_col, cells arrived at where allowed)


def octile(dr: int, dc: int) -> float:
    """The 8-connected length [cells] of a cell offset."""
    a, b = abs(dr), abs(dc)
    return max(a, b) + (math.sqrt(2.0) - 1.0) * min(a, b)


def _reverse_graph(
    free: NDArray[np.bool_], extra: NDArray[np.float64] | None, jumps: Sequence[Jump] = ()
) -> tuple[NDArray[np.int32], NDArray[np.float64]]:
    """The reversed move graph as 8 + J entries per cell (N, 8 + J): row ``b`` lists every
    ``a`` that can move to ``b`` (both free; a diagonal needs both orthogonal cells free;
    a jump where its mask allows it at ``b``), weighted ``length + extra[a]``; a missing
    move is a self-loop of infinite weight (so the rows need no compaction)."""
    h, w = free.shape
    pad = max([1, *(max(abs(j[0]), abs(j[1])) for j in jumps)])
    pf = np.pad(free, pad)
    index = np.pad(np.arange(h * w, dtype=np.int32).reshape(h, w), pad, constant_values=-1)
    own = index[pad:-pad, pad:-pad]
    nbs, weights = [], []

    def at(a: NDArray[Any], dr: int, dc: int) -> NDArray[Any]:
        return a[pad + dr : pad + dr + h, pad + dc : pad + dc + w]

    for dr, dc, length in _NEIGHBOURS:
        ok = free & at(pf, dr, dc)
        if dr and dc:
            ok = ok & at(pf, dr, 0) & at(pf, 0, dc)
        nbs.append(np.where(ok, at(index, dr, dc), own).ravel())
        weights.append(np.where(ok, length, np.inf).ravel())
    for dr, dc, allowed_to in jumps:  # a -> b = a + (dr, dc) allowed: b's row lists a = b - (dr, dc)
        ok = free & at(pf, -dr, -dc) & allowed_to
        nbs.append(np.where(ok, at(index, -dr, -dc), own).ravel())
        weights.append(np.where(ok, octile(dr, dc), np.inf).ravel())
    weight = np.stack(weights, axis=1)
    indices = np.stack(nbs, axis=1)
    if extra is not None:
        weight += extra.ravel()[indices]
    return indices, weight


def geodesic_to_goal(
    free: NDArray[np.bool_],
    terminal: NDArray[np.float64],
    leave_cost: NDArray[np.float64] | None = None,
    jumps: Sequence[Jump] = (),
) -> NDArray[np.float64]:
    """Shortest 8-connected distance [cells] over ``free`` cells from every cell to the
    goal set, where goal cell ``g`` (``terminal[g]`` finite) starts at ``terminal[g]``:
    ``min_g (dist(c, g) + terminal[g])``; inf where no goal is reachable. ``leave_cost``
    (per cell [cells]) is added to every move out of a cell (a lower bound of the
    lattice's extra cost of leaving it at any heading). ``jumps``: further moves (d_row,
    d_col, mask of the cells they arrive at from a cell where they are allowed), of their
    octile length (the lattice's pivot turns). Dijkstra from a virtual source joined to the goal
    cells, over the reversed moves (a CSR graph built without sorting)."""
    h, w = free.shape
    n = h * w
    goals = np.flatnonzero(np.isfinite(terminal) & free)
    if goals.size == 0:
        return np.full((h, w), np.inf)
    nbs, weights = _reverse_graph(free, leave_cost, jumps)
    per = nbs.shape[1]
    indptr = np.append(np.arange(0, per * n + 1, per, dtype=np.int32), per * n + goals.size).astype(np.int32)
    indices = np.concatenate([nbs.ravel(), goals.astype(np.int32)])
    data = np.concatenate([weights.ravel(), terminal.ravel()[goals] + _TINY])
    graph = csr_matrix((data, indices, indptr), shape=(n + 1, n + 1), copy=False)
    dist = dijkstra(graph, directed=True, indices=n)
    return np.maximum(dist[:n] - _TINY, 0.0).reshape(h, w)


def _regions(
    free: NDArray[np.bool_], possible: NDArray[np.bool_], core: NDArray[np.bool_], nearest: NDArray[np.int32]
) -> tuple[NDArray[np.int32], list[int], list[bool]]:
    """Region labels (from 1; 0 off ``free``), each region's obstruction id (0: free) and
    whether it is a core."""
    labels, count = ndimage.label(free & ~possible, structure=_EIGHT)
    ids, cores = [0] * (count + 1), [False] * (count + 1)
    for j in np.unique(nearest[possible]).tolist():
        for is_core in (False, True):
            mask = possible & (nearest == j) & (core if is_core else ~core)
            sub, k = ndimage.label(mask, structure=_EIGHT)
            if not k:
                continue
            labels[mask] = sub[mask] + count
            count += k
            ids.extend([int(j)] * k)
            cores.extend([is_core] * k)
    return labels, ids, cores


def _adjacency(labels: NDArray[np.int32], count: int) -> list[list[int]]:
    """Neighbouring regions (8-neighbourhood of cells: a superset of the lattice moves)."""
    h, w = labels.shape
    pairs = []
    for dr, dc in ((0, 1), (1, 0), (1, 1), (1, -1)):
        r0, r1 = max(-dr, 0), h - max(dr, 0)
        c0, c1 = max(-dc, 0), w - max(dc, 0)
        a, b = labels[r0:r1, c0:c1], labels[r0 + dr : r1 + dr, c0 + dc : c1 + dc]
        sel = (a > 0) & (b > 0) & (a != b)
        pairs.append(np.stack([a[sel], b[sel]], axis=1))
    neighbours: list[list[int]] = [[] for _ in range(count + 1)]
    for a_, b_ in np.unique(np.concatenate(pairs), axis=0).tolist():
        neighbours[a_].append(b_)
        neighbours[b_].append(a_)
    return neighbours


def _step(ids: list[int], cores: list[bool], r: int, paid: int, r2: int) -> tuple[int, int]:
    """(entries, paid after) of moving from region ``r`` (run paid or not) into ``r2``."""
    same_run = ids[r2] != 0 and ids[r2] == ids[r]
    if ids[r2] == 0:
        return 0, 0
    if cores[r2]:
        return (0 if same_run and paid else 1), 1
    return 0, paid if same_run else 0


def entry_bounds(
    free: NDArray[np.bool_],
    possible: NDArray[np.bool_],
    core: NDArray[np.bool_],
    nearest: NDArray[np.int32],
    goals: NDArray[np.bool_],
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``E0`` and ``E1`` of the module docstring per cell (inf off ``free`` and where the
    goal cannot be reached)."""
    labels, ids, cores = _regions(free, possible, core, nearest)
    count = len(ids) - 1
    neighbours = _adjacency(labels, count)
    best = [[math.inf, math.inf] for _ in range(count + 1)]
    queue: deque[tuple[int, int]] = deque()
    for r in np.unique(labels[goals & free]).tolist():
        if r:
            best[r] = [0.0, 0.0]
            queue.extend([(r, 0), (r, 1)])
    while queue:  # backward 0-1 BFS over (region, paid)
        r2, p2 = queue.popleft()
        value = best[r2][p2]
        for r in neighbours[r2]:
            for p in (0, 1):
                cost, after = _step(ids, cores, r, p, r2)
                if after == p2 and value + cost < best[r][p]:
                    best[r][p] = value + cost
                    (queue.append if cost else queue.appendleft)((r, p))
        # Staying in a region is free: paid can only help.
        if p2 == 0 and value < best[r2][1]:
            best[r2][1] = value
            queue.appendleft((r2, 1))
    table = np.array(best)
    table[0] = math.inf
    return table[labels, 0], table[labels, 1]
