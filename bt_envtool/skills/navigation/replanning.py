"""When and how to replan a base path on a costmap that keeps changing: whether the rest
of a planned path is still good, how far the robot is off it, and the one planning call
the navigation and exploration behaviours share.

A path is checked in the planner's own configuration space for the footprint it was
planned with (the footprint planner's per-heading layers,
:func:`~bt_envtool.skills.navigation.footprint_planner.space_for`, or the disc planner's
:func:`~bt_envtool.skills.navigation.configuration_space.build_config_space`), so a path
is invalid exactly when replanning would not return it: a pose ahead of the robot is
blocked (its footprint at its heading overlaps map or seen-obstacle cells: new lethal
cells) or lies in an obstruction the plan did not mean to cross. Unscanned space is not a
problem here (the global plan is optimistic); the follower stops short of it
(:mod:`bt_envtool.skills.navigation.path_clearance`).

:func:`plan_path` falls back when the start is blocked (the robot may stand closer to
things than the planner's margin: docked, or just after a drop): the footprint without
its margin, then that footprint with the cells it covers where the robot stands treated
as free (the follower still refuses to move deeper into them). When no path exists, it
tells whether the robot's own observations are why: if the static map and the
obstructions alone leave a way, it raises
:class:`~bt_envtool.errors.ObstaclesBlockTheWay` (with the first seen obstacle along that
way), else the planner's own error (the goal is unreachable in the building itself).

Units: metres, seconds.
"""

from __future__ import annotations

import math
import time
from collections.abc import Collection, Sequence
from dataclasses import replace
from typing import Protocol

import numpy as np

from bt_envtool.errors import GoalOccupied, NoPathFound, ObstaclesBlockTheWay, StartOccupied
from bt_envtool.geometry import Pose2D
from bt_envtool.skills.map.costmap import LayeredCostmap
from bt_envtool.skills.map.footprint import Footprint, footprint_mask
from bt_envtool.skills.navigation.configuration_space import build_config_space
from bt_envtool.skills.navigation.footprint_planner import space_for, start_lattice_poses
from bt_envtool.skills.navigation.relaxed_planner import PlannerConfig, RelaxedPath, plan_relaxed


class DurationRecorder(Protocol):
    """Where :func:`plan_path` records its wall time (``bt_envtool.services.TimingRecorder``)."""

    def record(self, name: str, seconds: float) -> None: ...


def nearest_index(path: Sequence[Pose2D], xy: tuple[float, float], start: int = 0) -> int:
    """Index of the path pose nearest ``xy`` [m] at or after ``start``."""
    pts = np.array([(p.x, p.y) for p in path[start:]], dtype=float)
    if len(pts) == 0:
        return max(len(path) - 1, 0)
    return start + int(np.argmin(np.hypot(pts[:, 0] - xy[0], pts[:, 1] - xy[1])))


def distance_to_path(path: Sequence[Pose2D], xy: tuple[float, float]) -> float:
    """Distance [m] from ``xy`` to the path's polyline."""
    pts = np.array([(p.x, p.y) for p in path], dtype=float)
    if len(pts) == 1:
        return float(math.hypot(pts[0, 0] - xy[0], pts[0, 1] - xy[1]))
    a, b = pts[:-1], pts[1:]
    ab = b - a
    denom = np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-12)
    t = np.clip(np.einsum("ij,ij->i", np.asarray(xy) - a, ab) / denom, 0.0, 1.0)
    closest = a + t[:, None] * ab
    return float(np.min(np.hypot(closest[:, 0] - xy[0], closest[:, 1] - xy[1])))


def remaining_path_problem(
    costmap: LayeredCostmap,
    path: Sequence[Pose2D],
    robot_xy: tuple[float, float],
    config: PlannerConfig,
    allowed_obstructions: Collection[int] = (),
    skip_radius: float = 0.1,
) -> str | None:
    """Why the path ahead of the robot is no longer good, or None when it is.

    The poses from the one nearest the robot to the end are looked up in the configuration
    space of ``config`` (its body radius, ``unscanned_is_lethal``); poses within
    ``skip_radius`` [m] of the robot are skipped (the robot stands there). A pose is a
    problem when it is blocked, or when it lies in an obstruction not in
    ``allowed_obstructions``.
    """
    if not path:
        return "empty path"
    if config.footprint is not None:
        return _footprint_path_problem(costmap, path, robot_xy, config, allowed_obstructions, skip_radius)
    cspace = build_config_space(costmap, config)
    grid = costmap.grid
    for pose in path[nearest_index(path, robot_xy) :]:
        if math.hypot(pose.x - robot_xy[0], pose.y - robot_xy[1]) < skip_radius:
            continue
        row, col = grid.world_to_cell(pose.x, pose.y)
        if not grid.in_bounds(row, col):
            return f"({pose.x:.2f}, {pose.y:.2f}) is outside the map"
        if cspace.blocked[row, col]:
            return f"the body would touch an obstacle at ({pose.x:.2f}, {pose.y:.2f})"
        obstruction = int(cspace.obstruction[row, col])
        if obstruction and obstruction not in allowed_obstructions:
            return f"the path runs into obstruction {obstruction} at ({pose.x:.2f}, {pose.y:.2f})"
    return None


def _footprint_path_problem(
    costmap: LayeredCostmap,
    path: Sequence[Pose2D],
    robot_xy: tuple[float, float],
    config: PlannerConfig,
    allowed_obstructions: Collection[int],
    skip_radius: float,
) -> str | None:
    """:func:`remaining_path_problem` in the footprint planner's layers (each pose at its
    heading; between lattice headings the sweep between them)."""
    space = space_for(costmap, config)
    grid = costmap.grid
    for pose in path[nearest_index(path, robot_xy) :]:
        if math.hypot(pose.x - robot_xy[0], pose.y - robot_xy[1]) < skip_radius:
            continue
        if not grid.in_bounds(*grid.world_to_cell(pose.x, pose.y)):
            return f"({pose.x:.2f}, {pose.y:.2f}) is outside the map"
        where = f"({pose.x:.2f}, {pose.y:.2f}, {math.degrees(pose.yaw):.0f} deg)"
        if space.pose_blocked(pose):
            return f"the footprint would touch an obstacle at {where}"
        obstruction = space.pose_obstruction(pose)
        if obstruction and obstruction not in allowed_obstructions:
            return f"the path runs into obstruction {obstruction} at {where}"
    return None


def _clear_under(costmap: LayeredCostmap, footprint: Footprint, pose: Pose2D, headings: int) -> LayeredCostmap:
    """A copy of ``costmap`` where the cells ``footprint`` covers at ``pose`` and at the
    lattice states the planner starts from (its cell centre at the bracketing headings,
    :func:`~bt_envtool.skills.navigation.footprint_planner.start_lattice_poses`) are seen
    free floor (no map, no obstacle): the robot stands there."""
    out = costmap.copy()
    poses = start_lattice_poses(out.grid, pose, headings)
    under = np.zeros(out.grid.shape, dtype=bool)
    for part in footprint.parts():
        under |= footprint_mask(out.grid, part, poses)
    out.static &= ~under
    out.obstacles &= ~under
    out.scanned |= under
    return out


def plan_path(
    costmap: LayeredCostmap,
    start: Pose2D,
    goal_xy: tuple[float, float],
    config: PlannerConfig,
    fallback_body_radius: float | None,
    timings: DurationRecorder | None = None,
    timing_name: str = "relaxed_planning",
    goal_yaw: float | None = None,
) -> tuple[RelaxedPath, PlannerConfig]:
    """:func:`plan_relaxed` on ``costmap`` (a copy the caller no longer touches), ending at
    ``goal_yaw`` [rad] when given (footprint planner). When the start is blocked: the
    footprint planner retries without the footprint's margin, then with the cells under
    the robot free (module docstring); the disc planner retries once with
    ``fallback_body_radius`` (None: no retry). Returns the plan and the configuration that
    made it (check the path with that one). Records the call's wall time as
    ``<timing_name>_open`` (sound result) or ``_blocked`` (crosses an obstruction)."""
    t0 = time.perf_counter()
    try:
        plan, used = _plan_with_fallbacks(costmap, start, goal_xy, config, fallback_body_radius, goal_yaw)
    except (GoalOccupied, NoPathFound) as exc:
        _raise_if_seen_obstacles_block(costmap, start, goal_xy, config, fallback_body_radius, goal_yaw, exc)
        raise
    if timings is not None:
        timings.record(f"{timing_name}_{'open' if plan.is_sound else 'blocked'}", time.perf_counter() - t0)
    return plan, used


def _raise_if_seen_obstacles_block(
    costmap: LayeredCostmap,
    start: Pose2D,
    goal_xy: tuple[float, float],
    config: PlannerConfig,
    fallback_body_radius: float | None,
    goal_yaw: float | None,
    exc: GoalOccupied | NoPathFound,
) -> None:
    """Raise :class:`ObstaclesBlockTheWay` when the costmap without its seen obstacles has a
    path (the static map and the obstructions leave a way); return otherwise."""
    if isinstance(exc, ObstaclesBlockTheWay) or not costmap.obstacles.any():
        return
    bare = costmap.copy()
    bare.obstacles[:] = False
    try:
        plan, used = _plan_with_fallbacks(bare, start, goal_xy, config, fallback_body_radius, goal_yaw)
    except (GoalOccupied, NoPathFound, StartOccupied):
        return
    reach = (used.footprint.circumradius if used.footprint is not None else used.body_radius) + costmap.grid.resolution
    look = _first_obstacle_along(costmap, plan.poses, reach)
    where = "" if look is None else f" (the first at ({look[0]:.2f}, {look[1]:.2f}))"
    raise ObstaclesBlockTheWay(f"{exc}; seen obstacles block the only ways{where}", look_xy=look) from exc


def _first_obstacle_along(costmap: LayeredCostmap, path: Sequence[Pose2D], reach: float) -> tuple[float, float] | None:
    """The seen-obstacle cell [m] within ``reach`` of the earliest pose along ``path``."""
    xs, ys = costmap.grid.cell_centers()
    cells = np.column_stack([xs[costmap.obstacles], ys[costmap.obstacles]])
    if len(cells) == 0 or not path:
        return None
    xy = np.array([(p.x, p.y) for p in path])
    for i in range(len(xy)):
        d = np.hypot(cells[:, 0] - xy[i, 0], cells[:, 1] - xy[i, 1])
        if d.min() <= reach:
            j = int(np.argmin(d))
            return float(cells[j, 0]), float(cells[j, 1])
    return None


def _plan_with_fallbacks(
    costmap: LayeredCostmap,
    start: Pose2D,
    goal_xy: tuple[float, float],
    config: PlannerConfig,
    fallback_body_radius: float | None,
    goal_yaw: float | None,
) -> tuple[RelaxedPath, PlannerConfig]:
    """:func:`plan_relaxed` with the start-blocked fallbacks of :func:`plan_path`."""
    used = config
    try:
        plan = plan_relaxed(costmap, start, goal_xy, config, goal_yaw)
    except StartOccupied:
        if config.footprint is not None:
            used = replace(config, footprint=config.footprint.with_margin(0.0))
            try:
                plan = plan_relaxed(costmap, start, goal_xy, used, goal_yaw)
            except StartOccupied:
                cleared = _clear_under(costmap, used.footprint or config.footprint, start, used.headings)
                plan = plan_relaxed(cleared, start, goal_xy, used, goal_yaw)
        else:
            if fallback_body_radius is None or fallback_body_radius >= config.body_radius:
                raise
            used = replace(config, body_radius=fallback_body_radius)
            plan = plan_relaxed(costmap, start, goal_xy, used)
    return plan, used
