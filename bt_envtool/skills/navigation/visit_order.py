"""The order in which to visit exploration waypoints: shortest drivable distances between
them, then an open route from the robot through all of them (greedy nearest neighbour
improved by 2-opt).

Distances are 8-connected path lengths through the configurations the robot can reach
now, on a grid two times coarser than the costmap (any reachable fine cell makes its
coarse cell reachable), so they are estimates to order a route, not paths to drive.

Units: metres.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
from numpy.typing import NDArray
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from bt_envtool.geometry import BoolGrid
from bt_envtool.skills.map.grid import GridSpec, block_reduce


def path_distances(now: BoolGrid, grid: GridSpec, cells: list[tuple[int, int]]) -> NDArray[np.float64]:
    """Shortest 8-connected path lengths [m] between the given cells through ``now``,
    computed on a 2x coarser grid (any fine cell reachable makes a coarse cell reachable);
    inf where disconnected."""
    f = 2
    coarse = block_reduce(now.astype(float), f, "max") > 0
    hc, wc = coarse.shape
    index = -np.ones(coarse.shape, dtype=np.intp)
    index[coarse] = np.arange(int(coarse.sum()))
    src, dst, length = [], [], []
    for dr, dc in ((0, 1), (1, 0), (1, 1), (1, -1)):
        a = index[max(-dr, 0) : hc - max(dr, 0), max(-dc, 0) : wc - max(dc, 0)]
        b = index[max(-dr, 0) + dr : hc - max(dr, 0) + dr, max(-dc, 0) + dc : wc - max(dc, 0) + dc]
        ok = (a >= 0) & (b >= 0)
        src.append(a[ok])
        dst.append(b[ok])
        length.append(np.full(int(ok.sum()), math.hypot(dr, dc)))
    n = int(coarse.sum())
    graph = coo_matrix((np.concatenate(length), (np.concatenate(src), np.concatenate(dst))), shape=(n, n)).tocsr()
    nodes = [int(index[r // f, c // f]) for r, c in cells]
    dist = dijkstra(graph, directed=False, indices=nodes)[:, nodes] * grid.resolution * f
    return np.asarray(dist)


def nearest_cell(mask: BoolGrid, row: int, col: int) -> tuple[int, int]:
    """The True cell of a non-empty ``mask`` nearest (row, col)."""
    rr, cc = np.nonzero(mask)
    k = int(np.argmin((rr - row) ** 2 + (cc - col) ** 2))
    return int(rr[k]), int(cc[k])


def route_length(order: list[int], dist: NDArray[np.float64]) -> float:
    """Length [m] of the route through ``order`` with pairwise distances ``dist`` [m]."""
    return float(sum(dist[a, b] for a, b in itertools.pairwise(order)))


def order_route(dist: NDArray[np.float64]) -> list[int]:
    """An open route from node 0 through all nodes: greedy nearest neighbour, then 2-opt."""
    n = dist.shape[0]
    order, left = [0], set(range(1, n))
    while left:
        nxt = min(left, key=lambda j: (dist[order[-1], j], j))
        order.append(nxt)
        left.remove(nxt)
    improved = True
    while improved:
        improved = False
        for i in range(1, n - 1):
            for j in range(i + 1, n):
                after = dist[order[j], order[j + 1]] if j + 1 < n else 0.0
                new_after = dist[order[i], order[j + 1]] if j + 1 < n else 0.0
                delta = dist[order[i - 1], order[j]] + new_after - dist[order[i - 1], order[i]] - after
                if delta < -1e-9:
                    order[i : j + 1] = order[i : j + 1][::-1]
                    improved = True
    return order
