"""The constraint-relaxed planner for a polygon footprint over (cell, heading) (issue 12).

Method: per-heading configuration-space layers by rotated-kernel dilation
(:mod:`~bt_envtool.skills.navigation.footprint_space`: ``K`` headings, the footprint's
symmetry reused), turns in place between adjacent headings where the swept footprint is
free, and A* over (cell, heading) (:mod:`~bt_envtool.skills.navigation.lattice_search`)
with 8 translations at the current heading and +-1 heading turns. Its objective [m]:

    length x (1 + sideways cost) + turns x rotation_weight x circumradius
    + clearance_weight x resolution per move out of a tight configuration
    + penalty x obstruction entries + goal_distance_weight x distance of the end to the goal

Obstructions stay soft constraints on the wheel support (the rectangle of the 8 wheel
contacts at the configuration's heading), so that the path says which obstruction must be
resolved; ``obstructions_hard`` forbids them (carrying).

Goal: every configuration within ``goal_tolerance`` of the goal point, at any heading, or
at ``goal_yaw`` when given (the lattice headings bracketing it, the last turn to the exact
yaw checked in the sweep between them). Start: the robot's exact pose, joined to the
lattice heading(s) bracketing its yaw.

Search, sound first as in the disc planner: when the start and a goal share a component of
the 2-D relaxation's obstruction-free cells, A* over obstruction-free configurations with
the relaxed geodesic distance as heuristic; when that finds nothing (or the relaxation
already says there is no sound path), the penalised A* with heuristic geodesic + penalty x
least entries (:mod:`~bt_envtool.skills.navigation.lattice_heuristic`), exact.
"""

from __future__ import annotations

import logging
import math
import time

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

from bt_envtool.errors import GoalOccupied, NoPathFound, StartOccupied
from bt_envtool.geometry import BoolGrid, Pose2D, wrap_angle
from bt_envtool.skills.map.costmap import LayeredCostmap
from bt_envtool.skills.map.footprint import Footprint
from bt_envtool.skills.map.grid import GridSpec
from bt_envtool.skills.navigation.footprint_space import FootprintSpace, build_footprint_space
from bt_envtool.skills.navigation.heading_smoothing import path_from_states
from bt_envtool.skills.navigation.lattice_heuristic import entry_bounds, geodesic_to_goal
from bt_envtool.skills.navigation.lattice_search import MoveCosts, SearchResult, lattice_astar, move_masks, shifted
from bt_envtool.skills.navigation.planner_types import PlannerConfig, RelaxedPath

logger = logging.getLogger(__name__)
_EIGHT = np.ones((3, 3), dtype=bool)


def space_for(costmap: LayeredCostmap, config: PlannerConfig, load_exempt: BoolGrid | None = None) -> FootprintSpace:
    """The footprint space ``config`` plans in (``config.footprint`` must be set)."""
    if config.footprint is None:
        raise ValueError("space_for needs a PlannerConfig with a footprint")
    return build_footprint_space(
        costmap,
        config.footprint,
        config.headings,
        config.unscanned_is_lethal,
        load_exempt,
        config.clearance if config.clearance_weight > 0.0 else 0.0,
        config.obstructions_hard,
        pivots=config.obstructions_hard and footprint_carries(config),
    )


def footprint_carries(config: PlannerConfig) -> bool:
    """Whether ``config`` plans a robot carrying a load (its footprint has one): such a
    search also has pivot turns (:mod:`~bt_envtool.skills.navigation.pivot_turns`) when
    obstructions are hard (the carry; the relaxed planner's obstruction bounds assume the
    grid moves)."""
    return config.footprint is not None and config.footprint.load is not None


def move_costs(config: PlannerConfig, footprint: Footprint, resolution: float) -> MoveCosts:
    """The search's move costs [cells] for ``config``."""
    turn = config.rotation_weight * footprint.circumradius * (2.0 * math.pi / config.headings) / resolution
    return MoveCosts(turn=turn, sideways=config.sideways_weight, tight=config.clearance_weight)


def plan_footprint(
    costmap: LayeredCostmap,
    start: Pose2D,
    goal_xy: tuple[float, float],
    config: PlannerConfig,
    goal_yaw: float | None = None,
    load_exempt: BoolGrid | None = None,
    space: FootprintSpace | None = None,
) -> RelaxedPath:
    """The least-cost path of ``config.footprint`` from ``start`` to the goal region (see
    the module docstring); ``space`` is a prebuilt :func:`space_for` of this costmap.

    Raises:
        StartOccupied: the start is outside the map or no configuration there is free.
        GoalOccupied: no configuration within the tolerance of the goal is free.
        NoPathFound: no goal configuration is reachable, even across obstructions (or,
            with ``obstructions_hard``, without crossing one).
        PlanningTimeout: ``max_expansions`` or ``time_budget_s`` ran out.
    """
    t0 = time.perf_counter()
    footprint = config.footprint
    if footprint is None:
        raise ValueError("plan_footprint needs a PlannerConfig with a footprint")
    grid = costmap.grid
    _check_in_map(costmap, start, goal_xy)
    space = space if space is not None else space_for(costmap, config, load_exempt)
    costs = move_costs(config, footprint, grid.resolution)
    starts = _start_states(space, start, costs)
    terminal = _goal_states(space, goal_xy, goal_yaw, config, costs)
    result = _sound_search(space, starts, terminal, costs, config, t0)
    if result is None:
        if config.obstructions_hard:
            raise NoPathFound(
                f"no path from ({start.x:.3f}, {start.y:.3f}) to ({goal_xy[0]:.3f}, {goal_xy[1]:.3f}) "
                "on which the footprint fits (and turns) without crossing an obstruction",
                start=(start.x, start.y),
                goal=tuple(goal_xy),
            )
        result = _penalised_search(space, starts, terminal, costs, config, t0, start, goal_xy)
    lattice = path_from_states(space, footprint, costmap, result.states, start, goal_xy, goal_yaw, config, load_exempt)
    path = RelaxedPath(
        poses=lattice.poses,
        cost=result.cost * grid.resolution,
        length_m=lattice.length_m,
        obstruction_ids=lattice.obstruction_ids,
        violations=lattice.violations,
        elapsed_s=time.perf_counter() - t0,
        expansions=result.expansions,
    )
    logger.debug(
        "footprint plan: %d poses, cost %.3f, crossing %s, %d expansions in %.1f ms",
        len(path.poses),
        path.cost,
        path.obstruction_ids,
        result.expansions,
        1e3 * path.elapsed_s,
    )
    return path


def _check_in_map(costmap: LayeredCostmap, start: Pose2D, goal_xy: tuple[float, float]) -> None:
    grid = costmap.grid
    if not grid.in_bounds(*grid.world_to_cell(start.x, start.y)):
        raise StartOccupied(
            f"start ({start.x:.3f}, {start.y:.3f}) is outside the map", x=start.x, y=start.y, reason="outside_map"
        )
    if not grid.in_bounds(*grid.world_to_cell(goal_xy[0], goal_xy[1])):
        raise GoalOccupied(
            f"goal ({goal_xy[0]:.3f}, {goal_xy[1]:.3f}) is outside the map",
            x=goal_xy[0],
            y=goal_xy[1],
            reason="outside_map",
        )


def start_lattice_poses(grid: GridSpec, start: Pose2D, headings: int) -> tuple[Pose2D, ...]:
    """``start`` and the lattice states the planner starts from: the start's cell centre at
    the headings bracketing its yaw (:func:`_start_states`). Clearing the cells a footprint
    covers at all of them frees the start the robot stands on (a copy of the map the caller
    owns: the cells under the robot are floor)."""
    row, col = grid.world_to_cell(start.x, start.y)
    cx, cy = grid.origin_x + (col + 0.5) * grid.resolution, grid.origin_y + (row + 0.5) * grid.resolution
    step = 2.0 * math.pi / max(headings, 1)
    k = math.floor(start.yaw / step)
    return (start, *(Pose2D(cx, cy, kk * step) for kk in (k, k + 1)))


def _start_states(space: FootprintSpace, start: Pose2D, costs: MoveCosts) -> dict[int, float]:
    """The free lattice states at the start's cell at the heading(s) bracketing its yaw,
    with the cost [cells] of turning there from the exact yaw."""
    grid = space.grid
    row, col = grid.world_to_cell(start.x, start.y)
    cell = row * grid.width + col
    n = grid.width * grid.height
    k, exact = space.bracket(start.yaw)
    step = 2.0 * math.pi / space.headings
    out = {}
    for kk in (k,) if exact else (k, (k + 1) % space.headings):
        if not space.blocked[kk, row, col]:
            turn = abs(wrap_angle(space.heading(kk) - start.yaw)) / step
            out[kk * n + cell] = costs.turn * turn
    if not out:
        raise StartOccupied(
            f"start ({start.x:.3f}, {start.y:.3f}): the footprint would overlap an obstacle or unscanned space",
            x=start.x,
            y=start.y,
            reason="blocked",
        )
    return out


def _goal_states(
    space: FootprintSpace,
    goal_xy: tuple[float, float],
    goal_yaw: float | None,
    config: PlannerConfig,
    costs: MoveCosts,
) -> dict[int, float]:
    """Free goal states -> terminal cost [cells] (distance to the goal point, and the last
    turn to ``goal_yaw``)."""
    grid = space.grid
    res = grid.resolution
    gx, gy = grid.cell_centers()
    dist = np.hypot(gx - goal_xy[0], gy - goal_xy[1])
    cells = dist <= config.goal_tolerance
    goal_cell = grid.world_to_cell(goal_xy[0], goal_xy[1])
    cells[goal_cell] = True
    dist[goal_cell] = 0.0  # the path ends at the exact goal from its cell
    rows, cols = np.nonzero(cells)
    n = grid.width * grid.height
    step = 2.0 * math.pi / space.headings
    options: list[tuple[int, float, int | None]]
    if goal_yaw is None:
        options = [(k, 0.0, None) for k in range(space.headings)]
    else:
        k, exact = space.bracket(goal_yaw)
        options = [(k, 0.0, None)] if exact else []
        if not exact:
            for kk in (k, (k + 1) % space.headings):
                options.append((kk, abs(wrap_angle(goal_yaw - space.heading(kk))) / step, k))
    out: dict[int, float] = {}
    for kk, turns, sweep_k in options:
        free = ~space.blocked[kk, rows, cols]
        if sweep_k is not None:
            free &= ~space.sweep[sweep_k, rows, cols]
        base = config.goal_distance_weight * dist[rows, cols] / res + costs.turn * turns
        for r, c, t in zip(rows[free].tolist(), cols[free].tolist(), base[free].tolist(), strict=True):
            out[kk * n + r * grid.width + c] = t
    if not out:
        raise GoalOccupied(
            f"goal ({goal_xy[0]:.3f}, {goal_xy[1]:.3f}): every configuration within "
            f"{config.goal_tolerance:.2f} m would overlap an obstacle or unscanned space",
            x=goal_xy[0],
            y=goal_xy[1],
            reason="blocked",
        )
    return out


def _terminal_grid(space: FootprintSpace, terminal: dict[int, float]) -> NDArray[np.float64]:
    """The least terminal cost per cell (inf where none)."""
    n = space.grid.width * space.grid.height
    out = np.full(n, np.inf)
    states = np.fromiter(terminal.keys(), dtype=np.int64)
    values = np.fromiter(terminal.values(), dtype=float)
    np.minimum.at(out, states % n, values)
    return out.reshape(space.grid.shape)


def _turn_bound(space: FootprintSpace, terminal: dict[int, float], costs: MoveCosts) -> NDArray[np.float64]:
    """Per heading, the cost [cells] of the fewest heading steps to a goal heading: a turn
    that no path avoids (0 when the goal takes any heading)."""
    n = space.grid.width * space.grid.height
    kk = space.headings
    goal_headings = np.unique(np.fromiter(terminal.keys(), dtype=np.int64) // n)
    k = np.arange(kk)[:, None]
    steps = np.abs(k - goal_headings[None, :])
    steps = np.minimum(steps, kk - steps).min(axis=1)
    return costs.turn * steps.astype(float)


def _tight_everywhere(space: FootprintSpace, allowed: NDArray[np.bool_], costs: MoveCosts) -> NDArray[np.float64]:
    """Per cell, the least extra cost [cells] of leaving it at any ``allowed`` heading."""
    return np.where((space.tight | ~allowed).all(axis=0), costs.tight, 0.0)


def _search(
    space: FootprintSpace,
    allowed: NDArray[np.bool_],
    h: NDArray[np.float64],
    starts: dict[int, float],
    terminal: dict[int, float],
    costs: MoveCosts,
    config: PlannerConfig,
    t0: float,
    penalised: bool,
) -> SearchResult | None:
    """One lattice A* over the ``allowed`` states with heuristic ``h`` (K, H, W) [cells]."""
    allowed = allowed & np.isfinite(h)
    masks = move_masks(allowed, ~space.blocked, ~space.sweep, space.pivots)
    extra = np.where(space.tight, costs.tight, 0.0)
    flat = allowed.ravel()
    ok_starts = {s: g for s, g in starts.items() if flat[s]}
    ok_terminal = {s: t for s, t in terminal.items() if flat[s]}
    if not ok_starts or not ok_terminal:
        return None
    penalty = config.penalty / space.grid.resolution
    return lattice_astar(
        masks,
        h,
        extra,
        space.obstruction if penalised else None,
        ok_starts,
        ok_terminal,
        costs,
        penalty,
        config.max_expansions,
        t0 + config.time_budget_s,
        None if space.pivots is None else space.pivots.moves,
    )


def _sound_search(
    space: FootprintSpace,
    starts: dict[int, float],
    terminal: dict[int, float],
    costs: MoveCosts,
    config: PlannerConfig,
    t0: float,
) -> SearchResult | None:
    """The best obstruction-free path, or None when the relaxation (or the search) finds none."""
    clear = ~space.blocked & (space.obstruction == 0)
    cells_clear = clear.any(axis=0)
    jumps = _pivot_jumps(space, clear)
    if not jumps:  # (pivots join components of the grid moves: no shortcut then)
        components, _ = ndimage.label(cells_clear, structure=_EIGHT)
        n = space.grid.width * space.grid.height
        start_labels = {int(components.ravel()[s % n]) for s in starts}
        goal_labels = {int(components.ravel()[s % n]) for s in terminal}
        if not (start_labels & goal_labels) - {0}:
            return None
    geo = geodesic_to_goal(cells_clear, _terminal_grid(space, terminal), _tight_everywhere(space, clear, costs), jumps)
    h = geo[None] + _turn_bound(space, terminal, costs)[:, None, None]
    result = _search(space, clear, h, starts, terminal, costs, config, t0, penalised=False)
    if result is None:
        logger.debug("no sound footprint path although the relaxation has one; relaxing")
    return result


def _pivot_jumps(space: FootprintSpace, clear: NDArray[np.bool_]) -> list[tuple[int, int, NDArray[np.bool_]]]:
    """The pivot turns as the heuristic's relaxation sees them: per distinct cell offset,
    the cells a pivot with that offset can arrive at (from a cell where it is free, into
    a ``clear`` state)."""
    if space.pivots is None:
        return []
    kk = space.headings
    arrive: dict[tuple[int, int], NDArray[np.bool_]] = {}
    for di, d in enumerate((1, -1)):
        for k in range(kk):
            dr, dc = space.pivots.moves[di][k]
            from_ok = ~space.pivots.blocked[di, k] & clear[k]
            landing = shifted(from_ok, -dr, -dc) & clear[(k + d) % kk]  # arrives at cell + (dr, dc)
            arrive[(dr, dc)] = arrive[(dr, dc)] | landing if (dr, dc) in arrive else landing
    return [(dr, dc, mask) for (dr, dc), mask in arrive.items()]


def _penalised_search(
    space: FootprintSpace,
    starts: dict[int, float],
    terminal: dict[int, float],
    costs: MoveCosts,
    config: PlannerConfig,
    t0: float,
    start: Pose2D,
    goal_xy: tuple[float, float],
) -> SearchResult:
    """The least-cost path across obstructions.

    Raises:
        NoPathFound: no goal configuration is reachable even across obstructions.
    """
    free_states = ~space.blocked
    free: NDArray[np.bool_] = np.asarray(free_states.any(axis=0))
    terminal_grid = _terminal_grid(space, terminal)
    geo = geodesic_to_goal(free, terminal_grid, _tight_everywhere(space, free_states, costs))
    inside = (space.obstruction != 0) & free_states
    possible: NDArray[np.bool_] = np.asarray(inside.any(axis=0))
    core: NDArray[np.bool_] = possible & ~np.asarray((free_states & (space.obstruction == 0)).any(axis=0))
    e0, e1 = entry_bounds(free, possible, core, space.nearest_id, np.isfinite(terminal_grid))
    penalty = config.penalty / space.grid.resolution
    h = geo[None] + penalty * np.where(space.obstruction != 0, e1[None], e0[None])
    h = h + _turn_bound(space, terminal, costs)[:, None, None]
    h = np.where(np.isfinite(h), h, np.inf)
    result = _search(space, free_states, h, starts, terminal, costs, config, t0, penalised=True)
    if result is None:
        raise NoPathFound(
            f"no path from ({start.x:.3f}, {start.y:.3f}) to ({goal_xy[0]:.3f}, {goal_xy[1]:.3f}),"
            " even across obstructions",
            start=(start.x, start.y),
            goal=tuple(goal_xy),
        )
    return result
