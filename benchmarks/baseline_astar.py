"""The paper's approach as a baseline: one heapq A* over cells with a per-entry penalty.

Same objective, moves and configuration-space layers as
:func:`bt_envtool.skills.navigation.relaxed_planner.plan_relaxed` (it calls the same
:func:`~bt_envtool.skills.navigation.configuration_space.build_config_space`), so only the search differs:

* state = cell of the base centre, 8-connected, length 1 or sqrt(2) cells; a diagonal
  move needs both orthogonal neighbours unblocked;
* a move from a configuration not in obstruction k into one in obstruction k costs the
  penalty on top of its length;
* heuristic: octile distance to the goal, which knows nothing of the penalty, so when
  every path must cross an obstruction the search floods all the free space it can reach
  before it pays the penalty (the paper's 14.6 s "blocked" case).

Goal tolerance is not supported (the goal is the goal's cell).
"""

from __future__ import annotations

import heapq
import math
import time
from dataclasses import dataclass

from bt_envtool.geometry import Pose2D
from bt_envtool.skills.map.costmap import LayeredCostmap
from bt_envtool.skills.navigation.configuration_space import build_config_space
from bt_envtool.skills.navigation.relaxed_planner import PlannerConfig

SQRT2 = math.sqrt(2.0)
_MOVES = (
    (0, 1, 1.0),
    (0, -1, 1.0),
    (1, 0, 1.0),
    (-1, 0, 1.0),
    (1, 1, SQRT2),
    (1, -1, SQRT2),
    (-1, 1, SQRT2),
    (-1, -1, SQRT2),
)


@dataclass(frozen=True)
class BaselineResult:
    """Cost [m] (length + penalty x entries), cells (row, col) from start to goal, and stats."""

    cost: float
    cells: tuple[tuple[int, int], ...]
    expansions: int
    elapsed_s: float


def plan_baseline(
    costmap: LayeredCostmap, start: Pose2D, goal_xy: tuple[float, float], config: PlannerConfig
) -> BaselineResult | None:
    """Plain penalised A*; None when the goal cannot be reached. No time budget."""
    t0 = time.perf_counter()
    cspace = build_config_space(costmap, config)
    grid = costmap.grid
    blocked = cspace.blocked.tolist()
    ids = cspace.obstruction.tolist()
    height, width = grid.height, grid.width
    res = grid.resolution
    penalty = config.penalty / res  # [cells]
    sr, sc = grid.world_to_cell(start.x, start.y)
    gr, gc = grid.world_to_cell(*goal_xy)
    if not (grid.in_bounds(sr, sc) and grid.in_bounds(gr, gc)) or blocked[sr][sc] or blocked[gr][gc]:
        return None

    def octile(r: int, c: int) -> float:
        dy, dx = abs(r - gr), abs(c - gc)
        return max(dx, dy) + (SQRT2 - 1.0) * min(dx, dy)

    g = {(sr, sc): 0.0}
    parent: dict[tuple[int, int], tuple[int, int] | None] = {(sr, sc): None}
    closed: set[tuple[int, int]] = set()
    heap = [(octile(sr, sc), 0.0, sr, sc)]
    while heap:
        _, gcur, r, c = heapq.heappop(heap)
        if (r, c) in closed:
            continue
        closed.add((r, c))
        if (r, c) == (gr, gc):
            cells = []
            node: tuple[int, int] | None = (r, c)
            while node is not None:
                cells.append(node)
                node = parent[node]
            return BaselineResult(gcur * res, tuple(reversed(cells)), len(closed), time.perf_counter() - t0)
        for dr, dc, length in _MOVES:
            nr, nc = r + dr, c + dc
            if not (0 <= nr < height and 0 <= nc < width) or blocked[nr][nc] or (nr, nc) in closed:
                continue
            if dr and dc and (blocked[nr][c] or blocked[r][nc]):
                continue
            ng = gcur + length
            if ids[nr][nc] and ids[nr][nc] != ids[r][c]:
                ng += penalty
            if ng < g.get((nr, nc), math.inf):
                g[(nr, nc)] = ng
                parent[(nr, nc)] = (r, c)
                heapq.heappush(heap, (ng + octile(nr, nc), ng, nr, nc))
    return None
