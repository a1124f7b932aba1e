"""A brute-force reference for the footprint planner: plain Dijkstra over every (cell,
heading) state of the same lattice, written from the definitions (no heuristic, no move
tables), to check that the planner's A* returns the optimum."""

from __future__ import annotations

import heapq
import math

import numpy as np

from bt_envtool.geometry import Pose2D, wrap_angle
from bt_envtool.skills.map.costmap import LayeredCostmap
from bt_envtool.skills.navigation.footprint_planner import move_costs, space_for
from bt_envtool.skills.navigation.lattice_search import TRANSLATIONS, translation_cost
from bt_envtool.skills.navigation.planner_types import PlannerConfig


def reference_cost(
    costmap: LayeredCostmap,
    start: Pose2D,
    goal_xy: tuple[float, float],
    config: PlannerConfig,
    sound_only: bool,
    goal_yaw: float | None = None,
) -> float:
    """The least objective [m] (terminal cost included) over the lattice; inf when none.
    With ``goal_yaw`` the goal states are the headings bracketing it (from the nearer one,
    the last turn in the sweep between them)."""
    assert config.footprint is not None
    space = space_for(costmap, config)
    grid = costmap.grid
    res = grid.resolution
    costs = move_costs(config, config.footprint, res)
    kk, h, w = space.blocked.shape
    step = 2.0 * math.pi / kk

    def ok(k: int, r: int, c: int) -> bool:
        if not (0 <= r < h and 0 <= c < w) or space.blocked[k, r, c]:
            return False
        return not (sound_only and space.obstruction[k, r, c])

    sr, sc = grid.world_to_cell(start.x, start.y)
    k0, exact = space.bracket(start.yaw)
    dist: dict[tuple[int, int, int], float] = {}
    heap = []
    for k in (k0,) if exact else (k0, (k0 + 1) % kk):
        if ok(k, sr, sc):
            g0 = costs.turn * abs(wrap_angle(space.heading(k) - start.yaw)) / step
            heap.append((g0, (k, sr, sc)))
    gx, gy = grid.cell_centers()
    d_goal = np.hypot(gx - goal_xy[0], gy - goal_xy[1])
    goal_cell = grid.world_to_cell(*goal_xy)
    d_goal[goal_cell] = 0.0
    penalty = config.penalty / res
    best = math.inf
    heapq.heapify(heap)
    while heap:
        g, (k, r, c) = heapq.heappop(heap)
        if (k, r, c) in dist:
            continue
        dist[(k, r, c)] = g
        if d_goal[r, c] <= config.goal_tolerance or (r, c) == goal_cell:
            end = _goal_turn(space, k, r, c, goal_yaw, step, costs.turn)
            best = min(best, g + end + config.goal_distance_weight * d_goal[r, c] / res)
        here = space.obstruction[k, r, c]
        nxt = []
        for m, (dr, dc, _) in enumerate(TRANSLATIONS):
            r2, c2 = r + dr, c + dc
            if not ok(k, r2, c2):
                continue
            if dr and dc and (space.blocked[k, r2, c] or space.blocked[k, r, c2]):
                continue
            nxt.append(((k, r2, c2), translation_cost(m, k, kk, costs.sideways)))
        if not space.sweep[k, r, c] and ok((k + 1) % kk, r, c):
            nxt.append((((k + 1) % kk, r, c), costs.turn))
        if not space.sweep[(k - 1) % kk, r, c] and ok((k - 1) % kk, r, c):
            nxt.append((((k - 1) % kk, r, c), costs.turn))
        extra = costs.tight if space.tight[k, r, c] else 0.0  # charged on leaving a tight state
        for state, cost in nxt:
            if state in dist:
                continue
            there = space.obstruction[state]
            entry = penalty if there and there != here else 0.0
            heapq.heappush(heap, (g + cost + extra + entry, state))
    return best * res


def _goal_turn(space, k: int, r: int, c: int, goal_yaw: float | None, step: float, turn: float) -> float:  # type: ignore[no-untyped-def]
    """Cost [cells] of the last turn from heading ``k`` to ``goal_yaw`` (inf: not a goal heading)."""
    if goal_yaw is None:
        return 0.0
    lo, exact = space.bracket(goal_yaw)
    if exact:
        return 0.0 if k == lo else math.inf
    if k not in (lo, (lo + 1) % space.headings) or space.sweep[lo, r, c]:
        return math.inf
    return turn * abs(wrap_angle(goal_yaw - space.heading(k))) / step
