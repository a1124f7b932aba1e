"""From the footprint search's lattice states to the poses the base follows: exact start
and goal, planned headings, and turns in place spread along the path where the swept
footprint stays free (so the base turns while it drives, and stops to turn only where the
space is tight).

A turn in place is a run of poses at one position whose yaws step by ``2 pi / K``. It is
*blended* into the path around it: over a window of ``turn_blend`` [m per rad] x the
turn's angle, centred on the turn and clipped to the neighbouring turns and the path's
ends, the yaw follows a smoothstep in arc length (its rate starts and ends at 0, so the
follower can track it at speed). A blended pose at a yaw between two
lattice headings must be free in the sweep between them
(:meth:`~bt_envtool.skills.navigation.footprint_space.FootprintSpace.pose_blocked`, a
conservative test) and keep its wheel support out of every obstruction; otherwise the
window is halved, down to two cells, and the turn stays in place.

Units: metres, radians.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from bt_envtool.geometry import BoolGrid, Pose2D, wrap_angle
from bt_envtool.skills.map.costmap import LayeredCostmap
from bt_envtool.skills.map.footprint import Footprint, pose_is_free
from bt_envtool.skills.navigation.footprint_space import FootprintSpace
from bt_envtool.skills.navigation.path_shortcuts import shortcut
from bt_envtool.skills.navigation.planner_types import PlannerConfig, Violation, violations_along
from bt_envtool.skills.navigation.travel_headings import face_travel


@dataclass(frozen=True)
class LatticePath:
    """Poses with their obstruction stretches (see :class:`~bt_envtool.skills.navigation.planner_types.RelaxedPath`)."""

    poses: tuple[Pose2D, ...]
    length_m: float
    obstruction_ids: tuple[int, ...]
    violations: tuple[Violation, ...]


def path_from_states(
    space: FootprintSpace,
    footprint: Footprint,
    costmap: LayeredCostmap,
    states: list[int],
    start: Pose2D,
    goal_xy: tuple[float, float],
    goal_yaw: float | None,
    config: PlannerConfig,
    load_exempt: BoolGrid | None = None,
) -> LatticePath:
    """The poses through ``states`` (flat ``k * N + cell``): the exact start first, the
    exact goal last when the goal's cell was reached and the footprint fits there, a last
    turn to ``goal_yaw`` when given, turns blended (module docstring)."""
    xs, ys, yaws, cells = _lattice_poses(space, states, start.yaw)
    lead = next((i for i, c in enumerate(cells) if c != cells[0]), len(cells))
    for i in range(lead):
        xs[i], ys[i] = start.x, start.y
    grid = space.grid
    goal_row, goal_col = grid.world_to_cell(goal_xy[0], goal_xy[1])
    exact_goal = Pose2D(goal_xy[0], goal_xy[1], yaws[-1])
    if (
        cells[-1] == goal_row * grid.width + goal_col
        and (xs[-1], ys[-1]) != goal_xy
        and pose_is_free(costmap, footprint, exact_goal, config.unscanned_is_lethal, load_exempt)
    ):
        trail = len(cells) - next((i for i, c in enumerate(reversed(cells)) if c != cells[-1]), len(cells))
        if trail >= lead:
            for i in range(trail, len(cells)):
                xs[i], ys[i] = goal_xy
        else:  # start and goal share the cell
            xs.append(goal_xy[0])
            ys.append(goal_xy[1])
            yaws.append(yaws[-1])
    if abs(wrap_angle(yaws[0] - start.yaw)) > 1e-9:
        xs.insert(0, start.x)
        ys.insert(0, start.y)
        yaws.insert(0, start.yaw)  # the lattice yaws are unwrapped from it already
    if goal_yaw is not None and abs(wrap_angle(goal_yaw - yaws[-1])) > 1e-9:
        xs.append(xs[-1])
        ys.append(ys[-1])
        yaws.append(yaws[-1] + wrap_angle(goal_yaw - yaws[-1]))
    poses = [Pose2D(x, y, yw) for x, y, yw in zip(xs, ys, yaws, strict=True)]
    if config.turn_blend > 0.0:
        poses = blend_turns(space, poses, config.turn_blend)
    if config.shortcut:
        poses = shortcut(space, poses)
    if config.face_travel:
        poses = face_travel(space, poses, free_end=goal_yaw is None)
    ids = [space.pose_obstruction(p) for p in poses]
    xy = [(p.x, p.y) for p in poses]
    violations = violations_along(ids, xy)
    return LatticePath(
        poses=tuple(Pose2D(p.x, p.y, p.yaw if -math.pi <= p.yaw < math.pi else wrap_angle(p.yaw)) for p in poses),
        length_m=sum(math.dist(a, b) for a, b in itertools.pairwise(xy)),
        obstruction_ids=tuple(dict.fromkeys(v.obstruction_id for v in violations)),
        violations=violations,
    )


def _lattice_poses(
    space: FootprintSpace, states: list[int], yaw0: float
) -> tuple[list[float], list[float], list[float], list[int]]:
    """Cell-centre x, y [m], yaw unwrapped from ``yaw0`` [rad], and flat cell of each state."""
    grid = space.grid
    n = grid.width * grid.height
    xs: list[float] = []
    ys: list[float] = []
    yaws: list[float] = []
    cells: list[int] = []
    yaw = yaw0
    for s in states:
        k, cell = divmod(s, n)
        x, y = grid.cell_to_world(cell // grid.width, cell % grid.width)
        yaw += wrap_angle(space.heading(k) - yaw)  # consecutive states differ by one step at most
        xs.append(x)
        ys.append(y)
        yaws.append(yaw)
        cells.append(cell)
    return xs, ys, yaws, cells


def _turn_runs(poses: list[Pose2D]) -> list[tuple[int, int]]:
    """(first, last) indices of every run of two or more poses at one position."""
    runs = []
    i = 0
    while i < len(poses):
        j = i
        while j + 1 < len(poses) and (poses[j + 1].x, poses[j + 1].y) == (poses[i].x, poses[i].y):
            j += 1
        if j > i:
            runs.append((i, j))
        i = j + 1
    return runs


def blend_turns(space: FootprintSpace, poses: list[Pose2D], turn_blend: float) -> list[Pose2D]:
    """``poses`` (unwrapped yaws) with each turn in place spread where it fits (module
    docstring); the result has unwrapped yaws too."""
    out = list(poses)
    min_window = 2.0 * space.grid.resolution
    settled = 0  # poses before this index no longer change
    while True:
        runs = [r for r in _turn_runs(out) if r[0] >= settled]
        if not runs:
            return out
        first, last = runs[0]
        end = runs[1][0] if len(runs) > 1 else len(out) - 1
        window = turn_blend * abs(out[last].yaw - out[first].yaw)
        blended = None
        while blended is None and window >= min_window:
            blended = _blend(space, out, first, last, settled, end, window)
            window /= 2.0
        if blended is None:
            settled = last + 1  # the turn stays in place
        else:
            out, settled = blended


def _blend(
    space: FootprintSpace, poses: list[Pose2D], first: int, last: int, lo: int, hi: int, window: float
) -> tuple[list[Pose2D], int] | None:
    """The turn of run ``first..last`` spread over ``window`` [m] between poses ``lo`` and
    ``hi``, or None when a blended pose does not fit; also the index after the window."""
    before, after = poses[first].yaw, poses[last].yaw
    merged = [*poses[:first], poses[first], *poses[last + 1 :]]
    hi -= last - first
    xy = np.array([(p.x, p.y) for p in merged])
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))])
    s_turn = s[first]
    a, b = max(s_turn - window / 2.0, s[lo]), min(s_turn + window / 2.0, s[hi])
    if b - a < 1e-9:
        return None
    new = list(merged)
    changed = []
    for i in range(lo, hi + 1):
        if a - 1e-9 <= s[i] <= b + 1e-9:
            t = min(max((s[i] - a) / (b - a), 0.0), 1.0)
            t = t * t * (3.0 - 2.0 * t)  # smoothstep: the yaw rate starts and ends at 0
            new[i] = Pose2D(merged[i].x, merged[i].y, before + t * (after - before))
            changed.append(i)
    for i in changed:
        p = new[i]
        if space.pose_blocked(p) or space.pose_obstruction(p) or space.pose_obstruction(merged[i]):
            return None
    return new, max(changed) + 1
