"""Constraint-relaxed grid planning for the holonomic base (paper IV-B): the API.

Two planners share it (:class:`PlannerConfig`, :class:`RelaxedPath`, :class:`Violation`
live in :mod:`~bt_envtool.skills.navigation.planner_types`). With ``config.footprint``
set, :func:`plan_relaxed` is the footprint planner
(:mod:`~bt_envtool.skills.navigation.footprint_planner`: the base's real polygon, and a
carried load, over (cell, heading); the behaviours use it). Without, it is the disc
planner described here (the benchmarks' reference and baseline).

The disc planner finds the least-cost path of the base centre over the configuration
space (:mod:`bt_envtool.skills.navigation.configuration_space`: one configuration per
costmap cell, 8-connected; hard where the body disc overlaps a lethal cell, *in
obstruction k* where the support overlaps active obstruction ``k``). Its objective is

    cost = path length [m] + penalty [m] x (number of obstruction entries)

where an *entry* is a move from a configuration not in obstruction ``k`` into one in
obstruction ``k``; moving within one obstruction costs only length. The result
(:class:`RelaxedPath`) also says which obstructions the path crosses and where
(:class:`Violation`), so that later steps know what to resolve.

Search (:mod:`bt_envtool.skills.navigation.relaxed_search`), sound first:

1. If the start's obstruction-free component (``scipy.ndimage.label``) holds a goal
   configuration, a sound path exists and the answer is the plain shortest path through
   obstruction-free configurations (A*, octile heuristic). The penalty then plays no part:
   a sound path is returned even where a crossing would be cheaper, which can only happen
   with a penalty smaller than the detour.
2. Otherwise the penalised search runs, A* with the heuristic
   ``octile + penalty x least_entries`` (the least number of obstruction entries any path
   from a configuration to the goal needs), which is admissible and consistent, so the
   result stays exact. A start that cannot reach the goal even across obstructions is
   reported at once as :class:`NoPathFound`.

Speed (``benchmarks/planner.py``): a 200x200 building plans in about 6 ms open and 8 ms
blocked (layers included), against 1.7 s and 14.6 s in the paper; the search is pure
Python ``heapq`` at about 3 us per expansion, the layers about 1.5 ms. The footprint
planner takes about 35-40 ms of CPU on the same maps.
"""

from __future__ import annotations

import itertools
import logging
import math
import time

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

from bt_envtool.errors import GoalOccupied, NoPathFound, StartOccupied
from bt_envtool.geometry import BoolGrid, Pose2D
from bt_envtool.skills.map.costmap import LayeredCostmap
from bt_envtool.skills.map.grid import GridSpec
from bt_envtool.skills.navigation.configuration_space import ConfigSpace, build_config_space
from bt_envtool.skills.navigation.footprint_planner import plan_footprint
from bt_envtool.skills.navigation.planner_types import PlannerConfig, RelaxedPath, Violation, violations_along
from bt_envtool.skills.navigation.relaxed_search import (
    astar,
    check_deadline,
    least_entries,
    octile_to,
    path_cost_cells,
)

logger = logging.getLogger(__name__)

__all__ = ["PlannerConfig", "RelaxedPath", "Violation", "plan_relaxed"]


def plan_relaxed(
    costmap: LayeredCostmap,
    start: Pose2D,
    goal_xy: tuple[float, float],
    config: PlannerConfig,
    goal_yaw: float | None = None,
    load_exempt: BoolGrid | None = None,
) -> RelaxedPath:
    """The least-cost base path from ``start`` to ``goal_xy`` [m], obstructions soft.

    With ``config.footprint`` set this is the footprint planner
    (:func:`~bt_envtool.skills.navigation.footprint_planner.plan_footprint`: ``goal_yaw``
    [rad] is the heading to end at, None any; ``load_exempt`` the cells a carried load may
    pass above); otherwise the disc planner of the module docstring (both ignored).

    Raises:
        StartOccupied: the start is outside the map or its configuration is blocked.
        GoalOccupied: likewise for the goal (no unblocked goal configuration).
        NoPathFound: the goal is unreachable even across obstructions.
        PlanningTimeout: ``config.time_budget_s`` (or the footprint planner's
            ``max_expansions``) ran out.
    """
    if config.footprint is not None:
        return plan_footprint(costmap, start, goal_xy, config, goal_yaw, load_exempt)
    t0 = time.perf_counter()
    deadline = t0 + config.time_budget_s
    grid = costmap.grid
    start_cell = grid.world_to_cell(start.x, start.y)
    goal_cell = grid.world_to_cell(goal_xy[0], goal_xy[1])
    _check_in_map(grid, start, goal_xy, start_cell, goal_cell)
    cspace = build_config_space(costmap, config)
    check_deadline(deadline, config.time_budget_s, "building the configuration space")
    goals = _unblocked_goals(cspace, start, goal_xy, start_cell, goal_cell, config.goal_tolerance)
    octile = octile_to(grid, goal_cell, config.goal_tolerance / grid.resolution)
    cells = _sound_search(cspace, octile, start_cell, goals, deadline, config)
    if cells is None:
        cells = _penalised_search(cspace, octile, start, goal_xy, start_cell, goals, deadline, config)
    path = _make_path(grid, cspace.obstruction, cells, start, goal_xy, goal_cell, config.penalty, t0)
    logger.debug(
        "planned %d poses, cost %.3f, crossing %s in %.1f ms",
        len(path.poses),
        path.cost,
        path.obstruction_ids,
        1e3 * path.elapsed_s,
    )
    return path


def _check_in_map(
    grid: GridSpec,
    start: Pose2D,
    goal_xy: tuple[float, float],
    start_cell: tuple[int, int],
    goal_cell: tuple[int, int],
) -> None:
    """Raise StartOccupied / GoalOccupied (reason ``outside_map``) for an end off the grid."""
    if not grid.in_bounds(*start_cell):
        raise StartOccupied(
            f"start ({start.x:.3f}, {start.y:.3f}) is outside the map", x=start.x, y=start.y, reason="outside_map"
        )
    if not grid.in_bounds(*goal_cell):
        raise GoalOccupied(
            f"goal ({goal_xy[0]:.3f}, {goal_xy[1]:.3f}) is outside the map",
            x=goal_xy[0],
            y=goal_xy[1],
            reason="outside_map",
        )


def _unblocked_goals(
    cspace: ConfigSpace,
    start: Pose2D,
    goal_xy: tuple[float, float],
    start_cell: tuple[int, int],
    goal_cell: tuple[int, int],
    tolerance: float,
) -> NDArray[np.bool_]:
    """The unblocked goal configurations; StartOccupied / GoalOccupied (reason ``blocked``)
    when the start's configuration is blocked or no goal configuration is free."""
    if cspace.blocked[start_cell]:
        raise StartOccupied(
            f"start ({start.x:.3f}, {start.y:.3f}): the base would overlap an obstacle or unscanned space",
            x=start.x,
            y=start.y,
            reason="blocked",
        )
    goals = _goal_configs(cspace.grid, goal_xy, goal_cell, tolerance) & ~cspace.blocked
    if not goals.any():
        raise GoalOccupied(
            f"goal ({goal_xy[0]:.3f}, {goal_xy[1]:.3f}): the base would overlap an obstacle or unscanned space",
            x=goal_xy[0],
            y=goal_xy[1],
            reason="blocked",
        )
    return goals


def _goal_configs(
    grid: GridSpec, goal_xy: tuple[float, float], goal_cell: tuple[int, int], tolerance: float
) -> NDArray[np.bool_]:
    """Goal configurations: the goal's cell and every cell centre within ``tolerance`` [m]."""
    goals = np.zeros(grid.shape, dtype=bool)
    if tolerance > 0.0:
        gx, gy = grid.cell_centers()
        goals = np.hypot(gx - goal_xy[0], gy - goal_xy[1]) <= tolerance
    goals[goal_cell] = True
    return goals


def _sound_search(
    cspace: ConfigSpace,
    octile: NDArray[np.float64],
    start_cell: tuple[int, int],
    goals: NDArray[np.bool_],
    deadline: float,
    config: PlannerConfig,
) -> list[int] | None:
    """The shortest path through obstruction-free configurations when the start's
    obstruction-free component holds a goal (step 1 of the module docstring), else None."""
    unblocked = ~cspace.blocked
    clear = unblocked & (cspace.obstruction == 0)
    components, _ = ndimage.label(clear, structure=np.ones((3, 3), dtype=bool))
    start_component = components[start_cell]
    if not (start_component and (components[goals] == start_component).any()):
        return None
    allowed = components == start_component
    cells = astar(
        cspace.grid,
        allowed,
        unblocked,
        None,
        octile,
        start_cell,
        goals & allowed,
        0.0,
        deadline,
        config.time_budget_s,
    )
    if cells is None:  # only when the label's diagonals join what the corner rule keeps apart
        logger.debug("sound search found no path despite a shared component; relaxing")
    return cells


def _penalised_search(
    cspace: ConfigSpace,
    octile: NDArray[np.float64],
    start: Pose2D,
    goal_xy: tuple[float, float],
    start_cell: tuple[int, int],
    goals: NDArray[np.bool_],
    deadline: float,
    config: PlannerConfig,
) -> list[int]:
    """The least-cost path across obstructions (step 2 of the module docstring).

    Raises:
        NoPathFound: the goal is unreachable even across obstructions.
    """
    unblocked = ~cspace.blocked
    entries = least_entries(cspace, unblocked, goals, deadline, config.time_budget_s)
    if not math.isfinite(entries[start_cell]):
        raise NoPathFound(
            f"no path from ({start.x:.3f}, {start.y:.3f}) to ({goal_xy[0]:.3f}, {goal_xy[1]:.3f}),"
            " even across obstructions",
            start=(start.x, start.y),
            goal=tuple(goal_xy),
        )
    allowed = np.isfinite(entries)
    penalty_cells = config.penalty / cspace.grid.resolution
    h = octile + penalty_cells * np.where(allowed, entries, 0.0)
    cells = astar(
        cspace.grid,
        allowed,
        unblocked,
        cspace.obstruction,
        h,
        start_cell,
        goals & allowed,
        penalty_cells,
        deadline,
        config.time_budget_s,
    )
    if cells is None:
        raise NoPathFound(
            f"no path from ({start.x:.3f}, {start.y:.3f}) to ({goal_xy[0]:.3f}, {goal_xy[1]:.3f})",
            start=(start.x, start.y),
            goal=tuple(goal_xy),
        )
    return cells


def _make_path(
    grid: GridSpec,
    obstruction: NDArray[np.int32],
    cells: list[int],
    start: Pose2D,
    goal_xy: tuple[float, float],
    goal_cell: tuple[int, int],
    penalty: float,
    t0: float,
) -> RelaxedPath:
    """The :class:`RelaxedPath` through ``cells`` (flat indices): exact start and goal,
    yaws along the path, the stretches inside obstructions, length and cost."""
    w = grid.width
    res = grid.resolution
    xy = [grid.cell_to_world(c // w, c % w) for c in cells]
    ids = obstruction.ravel()[cells].tolist()
    xy[0] = (float(start.x), float(start.y))
    if cells[-1] == goal_cell[0] * w + goal_cell[1]:
        exact_goal = (float(goal_xy[0]), float(goal_xy[1]))
        if len(cells) > 1:
            xy[-1] = exact_goal
        elif exact_goal != xy[0]:  # start and goal share a cell
            xy.append(exact_goal)
            ids.append(ids[0])
    poses = []
    yaw = start.yaw
    for i, (x, y) in enumerate(xy):
        if i + 1 < len(xy):
            yaw = math.atan2(xy[i + 1][1] - y, xy[i + 1][0] - x)
        poses.append(Pose2D(x, y, yaw))
    violations = violations_along(ids, xy)
    crossed = tuple(dict.fromkeys(v.obstruction_id for v in violations))
    length = sum(math.dist(a, b) for a, b in itertools.pairwise(xy))
    cost = res * path_cost_cells(cells, w, obstruction, penalty / res)
    return RelaxedPath(
        poses=tuple(poses),
        cost=cost,
        length_m=length,
        obstruction_ids=crossed,
        violations=violations,
        elapsed_s=time.perf_counter() - t0,
    )
