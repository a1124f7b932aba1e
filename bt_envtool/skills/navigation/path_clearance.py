"""How far the base can go along its path before its body would touch something: the
look-ahead footprint check that gives the path follower
(:class:`~bt_envtool.skills.navigation.path_following.PathFollower`) its ``clear_ahead``
and ``clear_distance``.

The body is the disc of ``body_radius`` [m]; a disc overlaps a cell when the distance from
its centre to the cell's square is below the radius. Along the path the disc is sampled
every half cell. Lethal is what the robot may not drive into now: map, seen obstacles,
unscanned space and space outside the map; given where the robot stands, the unscanned
cells under its body count as free and the hard ones block only motion towards them.

:func:`free_distance_ahead` is what the driving behaviours call: the free distance [m] and
the first offending cell (where to point the head). :func:`lookahead_footprint_clear` is
its yes/no form.

Units: metres. Frame: world.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from bt_envtool.geometry import FloatArray, Pose2D
from bt_envtool.robot_model import PR2_BASE
from bt_envtool.skills.map.costmap import LayeredCostmap


def _path_samples(
    path: Sequence[Pose2D],
    progress_index: int,
    distance_ahead: float,
    step: float,
    robot_xy: tuple[float, float] | None,
) -> tuple[FloatArray, FloatArray]:
    """Points every ``step`` [m] along the path from ``path[progress_index]`` (or the
    projection of ``robot_xy`` onto that segment) for ``distance_ahead`` [m], and their
    distances [m] from the first."""
    xy = np.array([(p.x, p.y) for p in path], dtype=float)
    i = min(max(progress_index, 0), len(xy) - 1)
    start = xy[i]
    if robot_xy is not None and i + 1 < len(xy):
        ab = xy[i + 1] - xy[i]
        length2 = float(ab @ ab)
        if length2 > 0.0:
            t = min(max(float((np.asarray(robot_xy) - xy[i]) @ ab) / length2, 0.0), 1.0)
            start = xy[i] + t * ab
    pts = np.vstack([start, xy[i + 1 :]])
    seg = np.hypot(*np.diff(pts, axis=0).T) if len(pts) > 1 else np.zeros(0)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    stations = np.arange(0.0, min(distance_ahead, float(s[-1])) + 1e-9, step)
    if stations[-1] < min(distance_ahead, float(s[-1])) - 1e-9:
        stations = np.append(stations, min(distance_ahead, float(s[-1])))
    samples = np.stack([np.interp(stations, s, pts[:, 0]), np.interp(stations, s, pts[:, 1])], axis=1)
    return samples, stations


def _cell_distance(
    cx: FloatArray, cy: FloatArray, x: FloatArray | float, y: FloatArray | float, res: float
) -> FloatArray:
    """Distance [m] from ``(x, y)`` (broadcast) to each square cell (centres ``cx, cy``,
    side ``res``); 0 inside it."""
    dx = np.maximum(np.abs(cx - x) - 0.5 * res, 0.0)
    dy = np.maximum(np.abs(cy - y) - 0.5 * res, 0.0)
    return np.asarray(np.hypot(dx, dy))


def free_distance_ahead(
    costmap: LayeredCostmap,
    path: Sequence[Pose2D],
    progress_index: int,
    distance_ahead: float,
    body_radius: float = PR2_BASE.body_radius,
    robot_xy: tuple[float, float] | None = None,
    approach_tolerance: float = 0.02,
) -> tuple[float, tuple[float, float] | None]:
    """How far [m] (up to ``distance_ahead``) the body disc can move along the path before
    it would overlap a lethal cell (map, obstacle, unscanned, or outside the map), and the
    first such cell's centre (the one nearest the first failing disc centre), or None.

    Sampling starts at ``path[progress_index]``, or at ``robot_xy``'s projection onto the
    segment ``progress_index`` when given; the cells under the body disc at ``robot_xy``
    count as free when unscanned (the robot stands on them), and when map or obstacle
    they block only samples that come more than ``approach_tolerance`` [m] closer to them
    (backing out of a dock moves away from the edge the disc overlaps).
    """
    if not path:
        raise ValueError("free_distance_ahead needs a non-empty path")
    if not (math.isfinite(distance_ahead) and distance_ahead >= 0.0 and body_radius > 0.0):
        raise ValueError(f"distance_ahead must be >= 0 and body_radius > 0, got {distance_ahead}, {body_radius}")
    grid = costmap.grid
    res = grid.resolution
    samples, stations = _path_samples(path, progress_index, distance_ahead, 0.5 * res, robot_xy)
    lethal = costmap.lethal(unscanned_is_lethal=True)
    reach = math.ceil(body_radius / res) + 1
    offsets = np.arange(-reach, reach + 1)
    base_r = np.floor((samples[:, 1] - grid.origin_y) / res).astype(np.intp)
    base_c = np.floor((samples[:, 0] - grid.origin_x) / res).astype(np.intp)
    rows = base_r[:, None, None] + offsets[None, :, None]
    cols = base_c[:, None, None] + offsets[None, None, :]
    cx, cy = np.broadcast_arrays(grid.origin_x + (cols + 0.5) * res, grid.origin_y + (rows + 0.5) * res)
    d_sample = _cell_distance(cx, cy, samples[:, 0, None, None], samples[:, 1, None, None], res)
    in_disc = d_sample < body_radius
    inside = (rows >= 0) & (rows < grid.height) & (cols >= 0) & (cols < grid.width)
    bad = np.where(inside, lethal[np.clip(rows, 0, grid.height - 1), np.clip(cols, 0, grid.width - 1)], True)
    if robot_xy is not None:
        hard = costmap.static | costmap.obstacles
        d_robot = _cell_distance(cx, cy, robot_xy[0], robot_xy[1], res)
        under_robot = (d_robot < body_radius) & inside
        is_hard = np.where(inside, hard[np.clip(rows, 0, grid.height - 1), np.clip(cols, 0, grid.width - 1)], True)
        # The disc is conservative (the base is a square inside it): a hard cell it already
        # overlaps where the robot stands (a docked edge) blocks only motion toward it.
        approaching = d_sample < d_robot - approach_tolerance
        bad &= ~under_robot | (is_hard & approaching)
    hit = bad & in_disc
    failing = np.nonzero(hit.any(axis=(1, 2)))[0]
    if failing.size == 0:
        return float(distance_ahead), None  # clear, or the path ends first (the base stops there)
    k = int(failing[0])
    d2 = np.where(hit[k], (cx[k] - samples[k, 0]) ** 2 + (cy[k] - samples[k, 1]) ** 2, np.inf)
    j = np.unravel_index(int(np.argmin(d2)), d2.shape)
    first = (float(cx[k][j]), float(cy[k][j]))
    free = float(stations[k - 1]) if k > 0 else 0.0
    return free, first


def lookahead_footprint_clear(
    costmap: LayeredCostmap,
    path: Sequence[Pose2D],
    progress_index: int,
    distance_ahead: float,
    body_radius: float = PR2_BASE.body_radius,
    robot_xy: tuple[float, float] | None = None,
) -> tuple[bool, tuple[float, float] | None]:
    """Whether the body disc stays in known, non-lethal space along the next
    ``distance_ahead`` [m] of the path (see :func:`free_distance_ahead`), and the first
    offending cell's centre [m] when not (where to point the head)."""
    _, first = free_distance_ahead(costmap, path, progress_index, distance_ahead, body_radius, robot_xy)
    return first is None, first
