"""Constraint-relaxed grid planning for the holonomic base (paper IV-B).

The search runs over the discretised configuration space of the base centre: one
configuration per costmap cell, 8-connected. Its objective is

    cost = path length [m] + penalty [m] x (number of obstruction entries)

where an *entry* is a move from a configuration not in obstruction ``k`` into one in
obstruction ``k``; moving within one obstruction costs only length. The plan also says
which obstructions it crosses and where, so that later steps know what to resolve.

Configuration-space layers (:func:`build_config_space`):

* hard: a configuration is blocked when the body disc (radius ``body_radius`` [m]) overlaps
  a lethal costmap cell (``costmap.lethal(unscanned_is_lethal)``). Space outside the map
  is lethal (as in :mod:`bt_envtool.skills.navigation.exploration`).
* soft: a configuration is *in obstruction k* when the support disc (radius
  ``support_radius`` [m], the disc holding the wheel contacts) overlaps a cell of active
  obstruction ``k``. When the disc overlaps several obstructions the configuration is
  attributed to the nearest one (by cell-centre distance).

"Overlaps a cell" is exact for square cells: the disc overlaps cell ``q`` when the
distance from the disc centre to the square ``q`` is below the radius; the layers are the
binary dilation of the lethal / obstruction cells by that rounded-square kernel.

Moves: the 8 neighbours, length 1 or sqrt(2) cells. A diagonal move also needs both
orthogonal neighbours unblocked (no cutting past a lethal corner). Obstruction membership
plays no part in which moves exist, only in what they cost.

Search (:func:`plan_relaxed`), sound first:

1. If the start's obstruction-free component (``scipy.ndimage.label``) holds a goal
   configuration, a sound path exists and the answer is the plain shortest path through
   obstruction-free configurations (A*, octile heuristic). The penalty then plays no part:
   a sound path is returned even where a crossing would be cheaper, which can only happen
   with a penalty smaller than the detour.
2. Otherwise the penalised search runs. The cost of the "blocked" case in the paper comes
   from A* flooding all free space before it pays the large penalty. Here the heuristic
   knows the penalty: the configurations are grouped into regions (connected sets of one
   obstruction id, or obstruction-free), and a 0-1 BFS on the region adjacency graph gives
   the least number of entries any path from each region to the goal needs. The heuristic
   ``octile + penalty x least_entries`` is admissible and consistent, so A* stays exact,
   and it expands about as much as in the open case. Regions that cannot reach the goal
   are pruned; a start region that cannot is reported at once as :class:`NoPathFound`.

Exactness: priorities are quantised to 1e-7 cell so that equal-cost ties break towards
the goal (float sums of 1 and sqrt(2) in different orders differ by rounding), and an
improvement below 1e-9 cell is treated as rounding, not as a better path. The returned
cost is within 1e-7 cell plus 1e-9 cell per path cell of the optimum (far below 1e-6 m).

Speed (``benchmarks/planner.py``): a 200x200 building plans in about 6 ms open and 8 ms
blocked (layers included), against 1.7 s and 14.6 s in the paper; the search is pure
Python ``heapq`` at about 3 us per expansion, the layers about 1.5 ms.
"""

from __future__ import annotations

import heapq
import itertools
import logging
import math
import time
from collections import deque
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

from bt_envtool.errors import GoalOccupied, NoPathFound, PlanningTimeout, StartOccupied
from bt_envtool.geometry import Pose2D
from bt_envtool.robot_model import PR2_BASE
from bt_envtool.skills.map.costmap import LayeredCostmap
from bt_envtool.skills.map.grid import GridSpec
from bt_envtool.skills.map.kernels import dilate_disc, rectangle_kernel

logger = logging.getLogger(__name__)

SQRT2 = math.sqrt(2.0)
# (d_row, d_col, length [cells]); bit k of a move mask allows MOVES[k].
MOVES: tuple[tuple[int, int, float], ...] = (
    (0, 1, 1.0),
    (0, -1, 1.0),
    (1, 0, 1.0),
    (-1, 0, 1.0),
    (1, 1, SQRT2),
    (1, -1, SQRT2),
    (-1, 1, SQRT2),
    (-1, -1, SQRT2),
)
_QUANTUM = 1e7  # priority quantisation [1/cell]
_IMPROVE_EPS = 1e-9  # an improvement below this [cells] is rounding noise, not a better path
_CHECK_EVERY = 256  # expansions between clock reads
# Largest octile length of a vector of Euclidean length 1: sqrt(4 - 2 sqrt(2)).
_OCTILE_PER_EUCLID = math.sqrt(4.0 - 2.0 * SQRT2)


@dataclass(frozen=True)
class PlannerConfig:
    """Parameters of :func:`plan_relaxed`.

    Attributes:
        penalty: cost [m-equivalent] charged for each obstruction entry.
        body_radius: radius [m] of the disc the body sweeps (larger while carrying).
        support_radius: radius [m] of the disc holding the wheel contacts.
        support_half_extents: when given, near a traversable override (a placed board) the
            support is instead the rectangle (half length, half width [m], base frame)
            holding the wheels, and a configuration there is in an obstruction only when
            that rectangle overlaps it at every one of ``support_headings`` headings. On a
            board the path runs along it and the base faces along the path, which is the
            heading that clears; elsewhere the base may turn any way, so the
            rotation-invariant disc stays (a 0.8 m board holds the 0.71 m disc with only
            4.6 cm to spare on each side, less once its edges are rasterised).
        support_headings: headings sampled over a quarter turn (the rectangle's symmetry).
        unscanned_is_lethal: treat unobserved cells as lethal (outside the map always is).
        time_budget_s: wall-clock budget [s] for the whole call, layers included.
        goal_tolerance: any configuration within this distance [m] of the goal is a goal.
    """

    penalty: float = 1e4
    body_radius: float = PR2_BASE.body_radius
    support_radius: float = PR2_BASE.support_radius
    support_half_extents: tuple[float, float] | None = None
    support_headings: int = 6
    unscanned_is_lethal: bool = True
    time_budget_s: float = 2.0
    goal_tolerance: float = 0.0

    def __post_init__(self) -> None:
        for name in ("penalty", "body_radius", "support_radius", "time_budget_s", "goal_tolerance"):
            value = getattr(self, name)
            if not math.isfinite(value) or value < 0.0:
                raise ValueError(f"PlannerConfig.{name} must be a finite value >= 0, got {value!r}")
        if self.support_half_extents is not None and (
            len(self.support_half_extents) != 2
            or not all(math.isfinite(v) and v >= 0 for v in self.support_half_extents)
        ):
            raise ValueError(
                f"PlannerConfig.support_half_extents must be two values >= 0, got {self.support_half_extents!r}"
            )
        if self.support_headings < 1:
            raise ValueError(f"PlannerConfig.support_headings must be >= 1, got {self.support_headings}")


@dataclass(frozen=True)
class Violation:
    """One stretch of the path whose support disc overlaps an obstruction.

    Attributes:
        obstruction_id: the obstruction's id in the costmap.
        entry_index: index into ``RelaxedPlan.poses`` of the first configuration inside.
        exit_index: index of the last configuration inside before the path leaves it.
        entry_xy: world position [m] of ``poses[entry_index]``.
        exit_xy: world position [m] of ``poses[exit_index]``.
    """

    obstruction_id: int
    entry_index: int
    exit_index: int
    entry_xy: tuple[float, float]
    exit_xy: tuple[float, float]


@dataclass(frozen=True)
class RelaxedPlan:
    """The result of :func:`plan_relaxed`.

    Attributes:
        poses: start (exact), cell centres, goal (exact when ``goal_tolerance`` is 0 or the
            goal cell was reached); yaw [rad] = direction of the next segment, the last
            pose keeps the previous yaw.
        cost: the search objective: cell-centre path length [m] + penalty x entries.
        length_m: length [m] of the polyline through ``poses`` (what the base drives).
        obstruction_ids: obstructions crossed, in the order of first crossing.
        violations: every stretch inside an obstruction, in path order.
        elapsed_s: wall-clock time [s] of the call.
    """

    poses: tuple[Pose2D, ...]
    cost: float
    length_m: float
    obstruction_ids: tuple[int, ...]
    violations: tuple[Violation, ...]
    elapsed_s: float

    @property
    def is_sound(self) -> bool:
        """True when the path crosses no obstruction (it is executable as it is)."""
        return not self.violations


@dataclass(frozen=True)
class ConfigSpace:
    """Configuration-space layers on the costmap's grid (see the module docstring).

    Attributes:
        grid: the costmap's grid.
        blocked: True where the body disc overlaps a lethal cell (hard).
        obstruction: id of the obstruction the support disc overlaps (soft), 0 for none.
    """

    grid: GridSpec
    blocked: NDArray[np.bool_]
    obstruction: NDArray[np.int32]


def _support_overlaps(
    mask: NDArray[np.bool_], traversable: NDArray[np.bool_], config: PlannerConfig, resolution: float
) -> NDArray[np.bool_]:
    """Configurations whose support overlaps a True cell (see PlannerConfig)."""
    disc = dilate_disc(mask, config.support_radius, resolution, outside=False)
    if config.support_half_extents is None or not traversable.any():
        return disc
    hl, hw = config.support_half_extents
    rect = np.ones(mask.shape, dtype=bool)
    for k in range(config.support_headings):
        yaw = 0.5 * math.pi * k / config.support_headings
        kernel = rectangle_kernel(hl, hw, yaw, resolution)
        rect &= cv2.dilate(mask.astype(np.uint8), kernel, borderType=cv2.BORDER_CONSTANT, borderValue=0).astype(bool)
    on_board = dilate_disc(traversable, config.support_radius, resolution, outside=False)
    return np.where(on_board, rect, disc)


def build_config_space(
    costmap: LayeredCostmap, config: PlannerConfig, blocked: NDArray[np.bool_] | None = None
) -> ConfigSpace:
    """The hard and soft configuration-space layers for ``config``'s footprint (the hard
    layer given as ``blocked`` when the caller computed it for another footprint)."""
    grid = costmap.grid
    if blocked is None:
        blocked = dilate_disc(
            costmap.lethal(config.unscanned_is_lethal), config.body_radius, grid.resolution, outside=True
        )
    elif blocked.shape != grid.shape:
        raise ValueError(f"blocked layer shape {blocked.shape} does not match the grid {grid.shape}")
    active = costmap.active_obstructions()
    obstruction = np.zeros(grid.shape, dtype=np.int32)
    rows, cols = np.nonzero(active)
    if rows.size:
        # Nearest obstruction id by an exact EDT, on the bounding box of what the disc reaches.
        pad = math.ceil(config.support_radius / grid.resolution) + 2
        r0, r1 = max(rows.min() - pad, 0), min(rows.max() + pad + 1, grid.height)
        c0, c1 = max(cols.min() - pad, 0), min(cols.max() + pad + 1, grid.width)
        crop = active[r0:r1, c0:c1]
        inside = _support_overlaps(crop > 0, costmap.traversable[r0:r1, c0:c1], config, grid.resolution)
        _, (ir, ic) = ndimage.distance_transform_edt(crop == 0, return_indices=True)
        obstruction[r0:r1, c0:c1] = np.where(inside, crop[ir, ic], 0)
    return ConfigSpace(grid=grid, blocked=blocked, obstruction=obstruction)


def move_masks(allowed: NDArray[np.bool_], unblocked: NDArray[np.bool_]) -> NDArray[np.uint8]:
    """Bit k set where ``MOVES[k]`` leads to an ``allowed`` configuration without cutting a
    blocked corner (a diagonal needs both orthogonal neighbours ``unblocked``)."""
    h, w = allowed.shape
    pa = np.pad(allowed, 1)
    pu = np.pad(unblocked, 1)
    masks = np.zeros((h, w), dtype=np.uint8)
    for bit, (dr, dc, _) in enumerate(MOVES):
        ok = pa[1 + dr : 1 + dr + h, 1 + dc : 1 + dc + w]
        if dr and dc:
            ok = ok & pu[1 + dr : 1 + dr + h, 1 : 1 + w] & pu[1 : 1 + h, 1 + dc : 1 + dc + w]
        masks |= ok.astype(np.uint8) << bit
    return masks


def octile_to(grid: GridSpec, goal_cell: tuple[int, int], tolerance_cells: float = 0.0) -> NDArray[np.float64]:
    """Octile distance [cells] from every cell to ``goal_cell``, less the goal tolerance."""
    gr, gc = goal_cell
    dy = np.abs(np.arange(grid.height, dtype=float) - gr)[:, None]
    dx = np.abs(np.arange(grid.width, dtype=float) - gc)[None, :]
    h = np.maximum(dx, dy) + (SQRT2 - 1.0) * np.minimum(dx, dy)
    if tolerance_cells > 0.0:
        h = np.maximum(h - _OCTILE_PER_EUCLID * tolerance_cells, 0.0)
    return h


def plan_relaxed(
    costmap: LayeredCostmap,
    start: Pose2D,
    goal_xy: tuple[float, float],
    config: PlannerConfig,
    blocked: NDArray[np.bool_] | None = None,
) -> RelaxedPlan:
    """The least-cost base path from ``start`` to ``goal_xy`` [m], obstructions soft.

    ``blocked`` replaces the body-disc hard layer with a precomputed one (e.g. the exact
    footprint of the base carrying an object at a fixed heading); the soft layer still
    uses ``config.support_radius``.

    Raises:
        StartOccupied: the start is outside the map or its configuration is blocked.
        GoalOccupied: likewise for the goal (no unblocked goal configuration).
        NoPathFound: the goal is unreachable even across obstructions.
        PlanningTimeout: ``config.time_budget_s`` ran out.
    """
    t0 = time.perf_counter()
    deadline = t0 + config.time_budget_s
    grid = costmap.grid
    res = grid.resolution
    start_cell = grid.world_to_cell(start.x, start.y)
    goal_cell = grid.world_to_cell(goal_xy[0], goal_xy[1])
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

    cspace = build_config_space(costmap, config, blocked)
    _check_deadline(deadline, config, "building the configuration space")
    unblocked = ~cspace.blocked
    if cspace.blocked[start_cell]:
        raise StartOccupied(
            f"start ({start.x:.3f}, {start.y:.3f}): the base would overlap an obstacle or unscanned space",
            x=start.x,
            y=start.y,
            reason="blocked",
        )
    goals = _goal_configs(grid, goal_xy, goal_cell, config.goal_tolerance) & unblocked
    if not goals.any():
        raise GoalOccupied(
            f"goal ({goal_xy[0]:.3f}, {goal_xy[1]:.3f}): the base would overlap an obstacle or unscanned space",
            x=goal_xy[0],
            y=goal_xy[1],
            reason="blocked",
        )
    tol_cells = config.goal_tolerance / res
    octile = octile_to(grid, goal_cell, tol_cells)

    cells: list[int] | None = None
    clear = unblocked & (cspace.obstruction == 0)
    components, _ = ndimage.label(clear, structure=np.ones((3, 3), dtype=bool))
    start_component = components[start_cell]
    if start_component and (components[goals] == start_component).any():
        allowed = components == start_component
        cells = _astar(grid, allowed, unblocked, None, octile, start_cell, goals & allowed, 0.0, deadline, config)
        if cells is None:  # only when the label's diagonals join what the corner rule keeps apart
            logger.debug("sound search found no path despite a shared component; relaxing")
    if cells is None:
        least_entries = _least_entries(cspace, unblocked, goals, deadline, config)
        if not math.isfinite(least_entries[start_cell]):
            raise NoPathFound(
                f"no path from ({start.x:.3f}, {start.y:.3f}) to ({goal_xy[0]:.3f}, {goal_xy[1]:.3f}),"
                " even across obstructions",
                start=(start.x, start.y),
                goal=tuple(goal_xy),
            )
        allowed = np.isfinite(least_entries)
        penalty_cells = config.penalty / res
        h = octile + penalty_cells * np.where(allowed, least_entries, 0.0)
        cells = _astar(
            grid,
            allowed,
            unblocked,
            cspace.obstruction,
            h,
            start_cell,
            goals & allowed,
            penalty_cells,
            deadline,
            config,
        )
        if cells is None:
            raise NoPathFound(
                f"no path from ({start.x:.3f}, {start.y:.3f}) to ({goal_xy[0]:.3f}, {goal_xy[1]:.3f})",
                start=(start.x, start.y),
                goal=tuple(goal_xy),
            )
    plan = _make_plan(grid, cspace.obstruction, cells, start, goal_xy, goal_cell, config.penalty, t0)
    logger.debug(
        "planned %d poses, cost %.3f, crossing %s in %.1f ms",
        len(plan.poses),
        plan.cost,
        plan.obstruction_ids,
        1e3 * plan.elapsed_s,
    )
    return plan


def _check_deadline(deadline: float, config: PlannerConfig, doing: str) -> None:
    if time.perf_counter() > deadline:
        raise PlanningTimeout(
            f"planning exceeded its {config.time_budget_s:.3f} s budget while {doing}",
            time_budget_s=config.time_budget_s,
        )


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


def _least_entries(
    cspace: ConfigSpace, unblocked: NDArray[np.bool_], goals: NDArray[np.bool_], deadline: float, config: PlannerConfig
) -> NDArray[np.float64]:
    """For every configuration, the least number of obstruction entries of any path to a
    goal (inf where none exists, and on blocked configurations)."""
    eight = np.ones((3, 3), dtype=bool)
    ids = cspace.obstruction
    regions, n_regions = ndimage.label(unblocked & (ids == 0), structure=eight)
    is_obstruction = [False] * (n_regions + 1)
    for k, box in enumerate(ndimage.find_objects(ids), start=1):
        if box is None:
            continue
        _check_deadline(deadline, config, "labelling obstruction regions")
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
    # Backward 0-1 BFS: stepping from region r into region s costs 1 when s is an obstruction.
    least = [math.inf] * (n_regions + 1)
    queue: deque[int] = deque()
    for r in np.unique(regions[goals]).tolist():
        least[r] = 0.0
        queue.append(r)
    pops = 0
    while queue:
        s = queue.popleft()
        pops += 1
        if pops % _CHECK_EVERY == 0:
            _check_deadline(deadline, config, "bounding obstruction entries")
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


def _astar(
    grid: GridSpec,
    allowed: NDArray[np.bool_],
    unblocked: NDArray[np.bool_],
    obstruction: NDArray[np.int32] | None,
    heuristic: NDArray[np.float64],
    start_cell: tuple[int, int],
    goals: NDArray[np.bool_],
    penalty_cells: float,
    deadline: float,
    config: PlannerConfig,
) -> list[int] | None:
    """A* over flat cell indices; returns the cells from start to a goal, or None.

    Costs are in cells. With ``obstruction`` given, a move into a configuration of a
    different, non-zero obstruction id costs ``penalty_cells`` more.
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
            _check_deadline(deadline, config, f"searching ({expansions} expansions)")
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


def _make_plan(
    grid: GridSpec,
    obstruction: NDArray[np.int32],
    cells: list[int],
    start: Pose2D,
    goal_xy: tuple[float, float],
    goal_cell: tuple[int, int],
    penalty: float,
    t0: float,
) -> RelaxedPlan:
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
    violations = []
    i = 0
    while i < len(ids):
        if ids[i] == 0:
            i += 1
            continue
        j = i
        while j + 1 < len(ids) and ids[j + 1] == ids[i]:
            j += 1
        violations.append(Violation(int(ids[i]), i, j, xy[i], xy[j]))
        i = j + 1
    crossed = tuple(dict.fromkeys(v.obstruction_id for v in violations))
    length = sum(math.dist(a, b) for a, b in itertools.pairwise(xy))
    cost = res * path_cost_cells(cells, w, obstruction, penalty / res)
    return RelaxedPlan(
        poses=tuple(poses),
        cost=cost,
        length_m=length,
        obstruction_ids=crossed,
        violations=tuple(violations),
        elapsed_s=time.perf_counter() - t0,
    )
