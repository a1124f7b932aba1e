"""Exploration waypoints that cover the reachable floor (paper IV-C).

When the robot has to find an object to resolve an obstruction, it visits waypoints from
which its head camera can see the floor it has not scanned yet. The heuristics are the
paper's: on-the-spot rotations (the head pans all round), wall following, and frontiers
(the edge of scanned space). Obstructions are never resolved just to search more
(paper, footnote 2): space behind an obstruction is neither searched nor driven through.

Where the robot can drive now, the searchable floor and its coverage are
:mod:`bt_envtool.skills.navigation.floor_coverage`'s; every waypoint is a configuration
of :func:`~bt_envtool.skills.navigation.floor_coverage.reachable_now`. Candidates (the
robot's own spot, wall-following poses, poses facing frontiers) are chosen by greedy set
cover of the unseen searchable floor they would show, and visited in the order of
:mod:`bt_envtool.skills.navigation.visit_order`.

Sensor model for waypoint selection: from the base position the camera sees the floor
between ``sensor_min_range`` and ``sensor_range`` [m] in every direction (the head pans
+-2.8 rad and the field of view adds +-0.5 rad, so all round), along straight lines not
blocked by map or obstacle cells; unscanned space does not occlude (optimistic). It runs
on a coarse copy of the grid (``gain_resolution`` [m]) to stay fast.

Units: metres, radians, square metres for areas. Frame: world.
"""

from __future__ import annotations

import functools
import logging
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

from bt_envtool.geometry import BoolGrid, Pose2D
from bt_envtool.robot_model import PR2_BASE
from bt_envtool.skills.map.costmap import LayeredCostmap
from bt_envtool.skills.map.grid import GridSpec, block_reduce
from bt_envtool.skills.navigation.floor_coverage import (
    FOUR_CONNECTED,
    reachable_floor,
    reachable_now,
    searchable_floor,
    seen_floor,
)
from bt_envtool.skills.navigation.visit_order import nearest_cell, order_route, path_distances, route_length

logger = logging.getLogger(__name__)

WaypointKind = Literal["rotate", "wall", "frontier"]
EIGHT_CONNECTED = np.ones((3, 3), dtype=bool)


@dataclass(frozen=True)
class ExplorationConfig:
    """Parameters of :func:`plan_exploration`.

    Attributes:
        body_radius: radius [m] of the disc the body sweeps.
        support_radius: radius [m] of the disc holding the wheel contacts.
        sensor_range: farthest floor distance [m] the head camera scans.
        sensor_min_range: nearest floor distance [m] it scans (the body hides the rest).
        min_waypoint_spacing: no two waypoints closer than this [m].
        wall_offset: distance [m] of wall-following poses from the nearest map or obstacle
            cell; at least ``body_radius``.
        wall_spacing: spacing [m] of wall-following candidates along the walls.
        rotate_spacing: spacing [m] of on-the-spot-rotation candidates in open space.
        frontier_spacing: spacing [m] of frontier candidates along a frontier.
        min_frontier_length: frontiers shorter than this [m] (cells x resolution) are noise.
        max_waypoints: at most this many waypoints are returned.
        min_gain_m2: a waypoint must show at least this much unscanned searchable floor [m^2].
        coverage_goal: at this coverage of the searchable floor exploration is complete.
        revisit_radius: candidates this close [m] to a visited position are dropped.
        gain_resolution: cell size [m] of the coarse grid of the visibility estimate.
    """

    body_radius: float = PR2_BASE.body_radius
    support_radius: float = PR2_BASE.support_radius
    sensor_range: float = 3.5
    sensor_min_range: float = 0.5
    min_waypoint_spacing: float = 1.0
    wall_offset: float = PR2_BASE.body_radius + 0.15
    wall_spacing: float = 1.5
    rotate_spacing: float = 1.5
    frontier_spacing: float = 1.0
    min_frontier_length: float = 0.3
    max_waypoints: int = 12
    min_gain_m2: float = 0.5
    coverage_goal: float = 0.95
    revisit_radius: float = 0.5
    gain_resolution: float = 0.1

    def __post_init__(self) -> None:
        positive = (
            "body_radius",
            "sensor_range",
            "min_waypoint_spacing",
            "wall_offset",
            "wall_spacing",
            "rotate_spacing",
            "frontier_spacing",
            "gain_resolution",
        )
        non_negative = ("support_radius", "sensor_min_range", "min_frontier_length", "min_gain_m2", "revisit_radius")
        for name in positive + non_negative:
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ValueError(f"ExplorationConfig.{name} must be a finite number, got {value!r}")
            if value < 0.0 or (name in positive and value == 0.0):
                raise ValueError(
                    f"ExplorationConfig.{name} must be {'> 0' if name in positive else '>= 0'}, got {value!r}"
                )
        if self.sensor_min_range >= self.sensor_range:
            raise ValueError(
                f"ExplorationConfig.sensor_min_range ({self.sensor_min_range}) must be below "
                f"sensor_range ({self.sensor_range})"
            )
        if self.wall_offset < self.body_radius:
            raise ValueError(
                f"ExplorationConfig.wall_offset ({self.wall_offset}) must be >= body_radius "
                f"({self.body_radius}): the body would touch the wall"
            )
        if not isinstance(self.max_waypoints, int) or isinstance(self.max_waypoints, bool) or self.max_waypoints < 1:
            raise ValueError(f"ExplorationConfig.max_waypoints must be an integer >= 1, got {self.max_waypoints!r}")
        if not 0.0 < self.coverage_goal <= 1.0:
            raise ValueError(f"ExplorationConfig.coverage_goal must lie in (0, 1], got {self.coverage_goal!r}")


@dataclass(frozen=True)
class ExplorationWaypoint:
    """Where to go and look.

    Attributes:
        pose: base pose [m, rad]: a reachable configuration, yaw facing what it should see.
        kind: ``rotate`` (look all round on the spot), ``wall`` (a wall-following pose
            facing into the room) or ``frontier`` (at the edge of scanned space, facing it).
        gain_m2: estimated unscanned searchable floor [m^2] this waypoint adds to the ones
            before it in selection order.
    """

    pose: Pose2D
    kind: WaypointKind
    gain_m2: float


# --- candidates -----------------------------------------------------------------------------------------
@dataclass
class _Candidates:
    rows: list[int]
    cols: list[int]
    kinds: list[WaypointKind]
    yaws: list[float | None]  # None: face the newly visible floor

    def add(self, row: int, col: int, kind: WaypointKind, yaw: float | None) -> None:
        self.rows.append(int(row))
        self.cols.append(int(col))
        self.kinds.append(kind)
        self.yaws.append(yaw)


def _one_per_block(
    rows: NDArray[np.intp], cols: NDArray[np.intp], block: int, score: NDArray[np.float64] | None = None
) -> NDArray[np.intp]:
    """Indices of one cell per ``block`` x ``block`` tile: the highest ``score``, else the
    one nearest the tile centre."""
    if rows.size == 0:
        return np.zeros(0, dtype=np.intp)
    tile = (rows // block) * (int(cols.max()) // block + 1) + cols // block
    if score is None:
        centre = (block - 1) / 2.0
        score = -((rows % block - centre) ** 2 + (cols % block - centre) ** 2).astype(float)
    order = np.lexsort((-score, tile))
    first = np.ones(order.size, dtype=bool)
    first[1:] = tile[order][1:] != tile[order][:-1]
    return np.asarray(order[first], dtype=np.intp)


def _wall_and_rotate_candidates(
    costmap: LayeredCostmap, now: BoolGrid, config: ExplorationConfig, out: _Candidates
) -> None:
    res = costmap.grid.resolution
    wall_dist = ndimage.distance_transform_edt(~(costmap.static | costmap.obstacles)) * res
    band = now & (np.abs(wall_dist - config.wall_offset) <= 0.75 * res)
    rows, cols = np.nonzero(band)
    grad_r, grad_c = np.gradient(wall_dist)
    for k in _one_per_block(rows, cols, max(1, round(config.wall_spacing / res))):
        r, c = rows[k], cols[k]
        out.add(r, c, "wall", math.atan2(grad_r[r, c], grad_c[r, c]))  # away from the wall
    rows, cols = np.nonzero(now & (wall_dist >= config.wall_offset))
    for k in _one_per_block(rows, cols, max(1, round(config.rotate_spacing / res)), wall_dist[rows, cols]):
        out.add(rows[k], cols[k], "rotate", None)


def _frontier_candidates(
    costmap: LayeredCostmap, now: BoolGrid, unseen: BoolGrid, config: ExplorationConfig, out: _Candidates
) -> None:
    """Frontier cells are known floor cells next to unseen searchable floor; each piece
    of a frontier (``frontier_spacing`` long) gets the reachable configuration nearest it.
    Its yaw here points at the frontier cell; the final yaw faces the unseen floor it sees."""
    grid = costmap.grid
    known_floor = costmap.known() & ~costmap.static & ~costmap.obstacles
    frontier = known_floor & ndimage.binary_dilation(unseen, structure=FOUR_CONNECTED)
    labels, n = ndimage.label(frontier, structure=EIGHT_CONNECTED)
    if n == 0 or not now.any():
        return
    sizes = ndimage.sum_labels(frontier, labels, index=np.arange(1, n + 1))
    long_enough = np.concatenate([[False], sizes * grid.resolution >= config.min_frontier_length])
    rows, cols = np.nonzero(long_enough[labels])
    _, (near_r, near_c) = ndimage.distance_transform_edt(~now, return_indices=True)
    for k in _one_per_block(rows, cols, max(1, round(config.frontier_spacing / grid.resolution))):
        fr, fc = rows[k], cols[k]
        r, c = near_r[fr, fc], near_c[fr, fc]
        if math.hypot(fr - r, fc - c) * grid.resolution > config.sensor_range:
            continue
        yaw = math.atan2(fr - r, fc - c) if (fr, fc) != (r, c) else None
        out.add(r, c, "frontier", yaw)


# --- visibility -----------------------------------------------------------------------------------------
@functools.lru_cache(maxsize=8)
def _ray_offsets(range_cells: float) -> tuple[NDArray[np.intp], NDArray[np.intp], NDArray[np.float64]]:
    """Cell offsets (rays x samples) of rays cast all round from a cell centre, sampled
    every half cell out to ``range_cells``, and the samples' distances [cells]."""
    n_rays = max(16, math.ceil(2.0 * math.pi * range_cells))
    dist = (np.arange(math.ceil(2.0 * range_cells)) + 0.5) * 0.5
    angles = np.linspace(0.0, 2.0 * math.pi, n_rays, endpoint=False)
    dc: NDArray[np.intp] = np.floor(0.5 + np.cos(angles)[:, None] * dist[None, :]).astype(np.intp)
    dr: NDArray[np.intp] = np.floor(0.5 + np.sin(angles)[:, None] * dist[None, :]).astype(np.intp)
    return dr, dc, np.asarray(dist, dtype=np.float64)


def _visible_sets(
    costmap: LayeredCostmap, xy: NDArray[np.float64], config: ExplorationConfig
) -> tuple[NDArray[np.bool_], int]:
    """For each candidate position (K x 2) [m], which coarse cells it sees (K x N bool),
    and the coarsening factor. Rays start at the centre of the coarse cell holding the
    candidate (an error below half a coarse cell)."""
    grid = costmap.grid
    f = max(1, round(config.gain_resolution / grid.resolution))
    cell = grid.resolution * f
    occluder = block_reduce((costmap.static | costmap.obstacles).astype(float), f, "max") > 0
    hc, wc = occluder.shape
    dr, dc, dist = _ray_offsets(config.sensor_range / cell)
    row0 = np.floor((xy[:, 1] - grid.origin_y) / cell).astype(np.intp)
    col0 = np.floor((xy[:, 0] - grid.origin_x) / cell).astype(np.intp)
    rows = row0[:, None, None] + dr[None]
    cols = col0[:, None, None] + dc[None]
    inside = (rows >= 0) & (rows < hc) & (cols >= 0) & (cols < wc)
    flat = np.where(inside, rows * wc + cols, 0)
    blocked = ~inside | occluder.ravel()[flat]
    visible = ~np.logical_or.accumulate(blocked, axis=2) & (dist >= config.sensor_min_range / cell)[None, None, :]
    k_idx = np.broadcast_to(np.arange(len(xy))[:, None, None], visible.shape)
    seen = np.zeros((len(xy), hc * wc), dtype=bool)
    seen[k_idx[visible], flat[visible]] = True
    return seen, f


# --- planning -------------------------------------------------------------------------------------------
def _select(
    seen: NDArray[np.bool_], weight: NDArray[np.float64], xy: NDArray[np.float64], config: ExplorationConfig
) -> list[tuple[int, float]]:
    """Greedy set cover: (candidate, marginal gain [m^2]) in selection order."""
    remaining = weight.astype(np.float64).copy()
    seen_f = seen.astype(np.float64)
    allowed = np.ones(len(xy), dtype=bool)
    chosen: list[tuple[int, float]] = []
    while len(chosen) < config.max_waypoints and allowed.any():
        gains = np.where(allowed, seen_f @ remaining, -1.0)
        k = int(np.argmax(gains))
        if gains[k] < config.min_gain_m2:
            break
        chosen.append((k, float(gains[k])))
        remaining[seen[k]] = 0.0
        allowed &= np.hypot(*(xy - xy[k]).T) >= config.min_waypoint_spacing
    return chosen


def _facing_unseen(
    seen_k: NDArray[np.bool_], weight: NDArray[np.float64], f: int, grid: GridSpec, x: float, y: float, fallback: float
) -> float:
    """Yaw [rad] from (x, y) towards the unseen floor it sees: the area-weighted mean of the
    unit directions to those cells (``fallback`` when it sees none)."""
    wc = -(-grid.width // f)
    idx = np.nonzero(seen_k & (weight > 0))[0]
    if idx.size == 0:
        return fallback
    cell = grid.resolution * f
    cx = grid.origin_x + (idx % wc + 0.5) * cell
    cy = grid.origin_y + (idx // wc + 0.5) * cell
    w = weight[idx]
    ang = np.arctan2(cy - y, cx - x)
    sx, sy = float(np.dot(w, np.cos(ang))), float(np.dot(w, np.sin(ang)))
    return math.atan2(sy, sx) if math.hypot(sx, sy) > 1e-9 else fallback


def _collect_candidates(
    costmap: LayeredCostmap,
    now: BoolGrid,
    unseen: BoolGrid,
    robot_xy: tuple[float, float],
    visited: Sequence[tuple[float, float]],
    config: ExplorationConfig,
) -> tuple[_Candidates, NDArray[np.float64]]:
    """Every candidate (the robot's own look-around first, when its cell is reachable)
    and their positions (K x 2) [m], less those near visited positions."""
    grid = costmap.grid
    cand = _Candidates([], [], [], [])
    row, col = grid.world_to_cell(*robot_xy)
    own_rotate = bool(grid.in_bounds(row, col) and now[row, col])
    if own_rotate:
        cand.add(row, col, "rotate", None)
    _wall_and_rotate_candidates(costmap, now, config, cand)
    _frontier_candidates(costmap, now, unseen, config, cand)
    xy = np.array([grid.cell_to_world(r, c) for r, c in zip(cand.rows, cand.cols, strict=True)], dtype=float)
    keep = np.ones(len(xy), dtype=bool)
    if own_rotate:
        # Looking around where it stands beats driving a short way to look around there.
        xy[0] = robot_xy
        keep[1:] = np.hypot(xy[1:, 0] - robot_xy[0], xy[1:, 1] - robot_xy[1]) >= 0.5 * config.min_waypoint_spacing
    for v in visited:
        keep &= np.hypot(xy[:, 0] - v[0], xy[:, 1] - v[1]) >= config.revisit_radius
    idx = np.nonzero(keep)[0].tolist()
    kept = _Candidates(
        [cand.rows[i] for i in idx],
        [cand.cols[i] for i in idx],
        [cand.kinds[i] for i in idx],
        [cand.yaws[i] for i in idx],
    )
    return kept, xy[keep].reshape(-1, 2)


def plan_exploration(
    costmap: LayeredCostmap,
    robot_pose: Pose2D,
    config: ExplorationConfig | None = None,
    visited: Sequence[tuple[float, float]] = (),
) -> list[ExplorationWaypoint]:
    """Exploration waypoints that cover the searchable floor, in a short travel order from
    the robot; [] when exploration is complete (coverage reached or nothing worth a look).

    Every waypoint is a configuration of :func:`reachable_now` (reached through scanned
    space, never through an obstruction). ``visited``: positions [m] the robot already
    looked from; the floor under them counts as seen and candidates near them are dropped.
    """
    config = config or ExplorationConfig()
    t0 = time.perf_counter()
    grid = costmap.grid
    robot_xy = (robot_pose.x, robot_pose.y)
    search = searchable_floor(
        costmap, reachable_floor(costmap, robot_xy, config.body_radius, config.support_radius), config.body_radius
    )
    unseen = search & ~seen_floor(costmap, robot_xy, visited, config.body_radius)
    total = int(search.sum())
    cov = 1.0 if total == 0 else 1.0 - int(unseen.sum()) / total
    if cov >= config.coverage_goal:
        logger.debug("exploration complete: coverage %.3f >= %.3f", cov, config.coverage_goal)
        return []
    now = reachable_now(costmap, robot_xy, config.body_radius, config.support_radius)
    if not now.any():
        logger.warning("exploration: the robot at (%.2f, %.2f) has no reachable configuration", *robot_xy)
        return []
    cand, xy = _collect_candidates(costmap, now, unseen, robot_xy, visited, config)
    if len(xy) == 0:
        return []
    seen, f = _visible_sets(costmap, xy, config)
    weight = block_reduce(unseen.astype(float), f, "sum").ravel() * grid.resolution**2
    chosen = _select(seen, weight, xy, config)
    if not chosen:
        logger.debug(
            "exploration: no candidate shows %.2f m^2 of unseen floor (coverage %.3f)", config.min_gain_m2, cov
        )
        return []
    cells = [nearest_cell(now, *grid.world_to_cell(*robot_xy))] + [(cand.rows[k], cand.cols[k]) for k, _ in chosen]
    dist = path_distances(now, grid, cells)
    dist = np.where(np.isfinite(dist), dist, 1e6)
    order = order_route(dist)
    waypoints = []
    for node in order[1:]:
        k, gain = chosen[node - 1]
        x, y = float(xy[k, 0]), float(xy[k, 1])
        yaw = cand.yaws[k]
        if cand.kinds[k] != "wall" or yaw is None:  # face the unseen floor it will see
            yaw = _facing_unseen(seen[k], weight, f, grid, x, y, robot_pose.yaw if yaw is None else yaw)
        waypoints.append(ExplorationWaypoint(Pose2D(x, y, yaw), cand.kinds[k], gain))
    logger.debug(
        "exploration: %d waypoints from %d candidates, coverage %.3f, route %.1f m, %.1f ms",
        len(waypoints),
        len(xy),
        cov,
        route_length(order, dist),
        1e3 * (time.perf_counter() - t0),
    )
    return waypoints
