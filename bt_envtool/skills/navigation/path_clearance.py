"""How far the base can go along its path before its footprint would touch something: the
look-ahead check that gives the path follower
(:class:`~bt_envtool.skills.navigation.path_following.PathFollower`) its ``clear_ahead``
and ``clear_distance``.

The footprint (:class:`~bt_envtool.skills.map.footprint.Footprint`: the base's rectangle,
and a carried load) is placed along the path at the path's heading: every half cell of
arc length, the yaw interpolated between poses, and every few degrees through a turn in
place. A part overlaps a cell when they share area (a separating-axis test of the convex
part against the cell's square). The body may not overlap what the robot may not drive
into now: map, seen obstacles, unscanned space and space outside the map; a load (held
above the floor, hiding the floor under it from the camera) only map, seen obstacles and
the outside, and not the ``load_exempt`` cells (the support it came from). Given where the
robot stands, the unscanned cells under its body count as free, and so do those within
the disc the body sweeps there: all of them for samples that turn where it stands, those
beside or behind the body (not past its front face) for the others (the camera cannot see
the floor right beside the base); the hard cells its footprint already overlaps (a docked
edge) block only samples that overlap them deeper (backing out of a dock moves away).

:func:`free_distance_ahead` is what the driving behaviours call: the free distance [m] and
the first offending cell (where to point the head). :func:`lookahead_footprint_clear` is
its yes/no form. :func:`distance_to_traversable` says how far along the path the wheels'
support first reaches a traversable override (a placed board): the follower crawls onto it.

Units: metres, radians. Frame: world.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from bt_envtool.geometry import BoolGrid, FloatArray, Pose2D
from bt_envtool.skills.map.costmap import LayeredCostmap
from bt_envtool.skills.map.footprint import Footprint, bare_base, grow_convex

BARE_BASE = bare_base()
_TURN_STEP = math.radians(5.0)  # samples through a turn in place


def path_samples(
    path: Sequence[Pose2D],
    progress_index: int,
    distance_ahead: float,
    step: float,
    robot_xy: tuple[float, float] | None,
) -> tuple[FloatArray, FloatArray]:
    """Poses (S, 3: x, y, yaw) every ``step`` [m] along the path from ``path[progress_index]``
    (or the projection of ``robot_xy`` onto that segment) for ``distance_ahead`` [m], yaw
    interpolated (turns in place sampled every 5 degrees), and their distances [m] along."""
    i = min(max(progress_index, 0), len(path) - 1)
    xy = np.array([(p.x, p.y) for p in path[i:]], dtype=float)
    yaw = np.unwrap(np.array([p.yaw for p in path[i:]], dtype=float))
    if robot_xy is not None and len(xy) > 1:
        ab = xy[1] - xy[0]
        length2 = float(ab @ ab)
        if length2 > 0.0:
            t = min(max(float((np.asarray(robot_xy) - xy[0]) @ ab) / length2, 0.0), 1.0)
            xy[0] = xy[0] + t * ab
            yaw[0] = yaw[0] + t * (yaw[1] - yaw[0])
    out: list[tuple[float, float, float]] = []
    stations: list[float] = []
    s = 0.0
    for j in range(len(xy) - 1):
        length = float(np.hypot(*(xy[j + 1] - xy[j])))
        if length > 0.0:
            n = max(math.ceil(length / step), 1)
            ts = np.arange(n) / n
        else:
            n = max(math.ceil(abs(yaw[j + 1] - yaw[j]) / _TURN_STEP), 1)
            ts = np.arange(n) / n
        for t in ts.tolist():
            if s + t * length > distance_ahead + 1e-9:
                break
            p = xy[j] + t * (xy[j + 1] - xy[j])
            out.append((float(p[0]), float(p[1]), float(yaw[j] + t * (yaw[j + 1] - yaw[j]))))
            stations.append(s + t * length)
        s += length
        if s > distance_ahead + 1e-9:
            break
    if s <= distance_ahead + 1e-9:
        out.append((float(xy[-1, 0]), float(xy[-1, 1]), float(yaw[-1])))
        stations.append(s)
    return np.array(out), np.array(stations)


def _part_overlap_depth(part: FloatArray, poses: FloatArray, cells: FloatArray, half: float) -> FloatArray:
    """(S, L): how deep [m] (separating-axis overlap) the convex base-frame ``part`` at each
    pose overlaps each cell square (centres ``cells``, half side ``half``); <= 0: apart."""
    c, s = np.cos(poses[:, 2]), np.sin(poses[:, 2])
    wx = poses[:, 0, None] + c[:, None] * part[None, :, 0] - s[:, None] * part[None, :, 1]  # (S, M)
    wy = poses[:, 1, None] + s[:, None] * part[None, :, 0] + c[:, None] * part[None, :, 1]
    qx, qy = cells[None, :, 0], cells[None, :, 1]
    depth = np.minimum(wx.max(1)[:, None] - (qx - half), (qx + half) - wx.min(1)[:, None])
    depth = np.minimum(depth, np.minimum(wy.max(1)[:, None] - (qy - half), (qy + half) - wy.min(1)[:, None]))
    edges = np.roll(part, -1, axis=0) - part
    normals = np.stack([edges[:, 1], -edges[:, 0]], axis=1) / np.hypot(edges[:, 0], edges[:, 1])[:, None]
    for nx_l, ny_l in normals:
        nx = c * nx_l - s * ny_l
        ny = s * nx_l + c * ny_l
        proj = wx * nx[:, None] + wy * ny[:, None]  # (S, M)
        cq = qx * nx[:, None] + qy * ny[:, None]
        r = half * (np.abs(nx) + np.abs(ny))[:, None]
        depth = np.minimum(depth, np.minimum(proj.max(1)[:, None] - (cq - r), (cq + r) - proj.min(1)[:, None]))
    return np.asarray(depth)


def _cells_near(
    costmap: LayeredCostmap, poses: FloatArray, reach: float
) -> tuple[FloatArray, BoolGrid, BoolGrid, BoolGrid, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Cell centres within ``reach`` [m] of the poses' bounding box, with per cell: lethal
    (unscanned included), hard (map or obstacle), outside the map; and (rows, cols, inside)."""
    grid = costmap.grid
    res = grid.resolution
    lo, hi = poses[:, :2].min(axis=0) - reach, poses[:, :2].max(axis=0) + reach
    c0, c1 = math.floor((lo[0] - grid.origin_x) / res), math.floor((hi[0] - grid.origin_x) / res)
    r0, r1 = math.floor((lo[1] - grid.origin_y) / res), math.floor((hi[1] - grid.origin_y) / res)
    col_grid, row_grid = np.meshgrid(np.arange(c0, c1 + 1), np.arange(r0, r1 + 1))
    rows, cols = row_grid.ravel(), col_grid.ravel()
    inside = (rows >= 0) & (rows < grid.height) & (cols >= 0) & (cols < grid.width)
    rc, cc = np.clip(rows, 0, grid.height - 1), np.clip(cols, 0, grid.width - 1)
    hard = np.where(inside, (costmap.static | costmap.obstacles)[rc, cc], True)
    lethal = np.where(inside, costmap.lethal(True)[rc, cc], True)
    centres = np.column_stack([grid.origin_x + (cols + 0.5) * res, grid.origin_y + (rows + 0.5) * res])
    return centres, lethal, hard, ~inside, (rc, cc, inside)


def free_distance_ahead(
    costmap: LayeredCostmap,
    path: Sequence[Pose2D],
    progress_index: int,
    distance_ahead: float,
    footprint: Footprint = BARE_BASE,
    robot_pose: Pose2D | None = None,
    approach_tolerance: float = 0.02,
    load_exempt: BoolGrid | None = None,
) -> tuple[float, tuple[float, float] | None]:
    """How far [m] (up to ``distance_ahead``) the footprint can move along the path before
    it would overlap a cell it may not (module docstring), and that cell's centre (the one
    nearest the first failing sample's centre), or None.

    Sampling starts at ``path[progress_index]``, or at ``robot_pose``'s projection onto the
    segment ``progress_index`` when given; cells under the footprint at ``robot_pose`` are
    treated as the module docstring says (``approach_tolerance`` [m]: how much deeper a
    sample may overlap an already overlapped hard cell).
    """
    if not path:
        raise ValueError("free_distance_ahead needs a non-empty path")
    if not (math.isfinite(distance_ahead) and distance_ahead >= 0.0):
        raise ValueError(f"distance_ahead must be a finite value >= 0, got {distance_ahead}")
    res = costmap.grid.resolution
    robot_xy = None if robot_pose is None else (robot_pose.x, robot_pose.y)
    samples, stations = path_samples(path, progress_index, distance_ahead, 0.5 * res, robot_xy)
    parts = footprint.parts()
    body_reach = float(np.max(np.hypot(parts[0][:, 0], parts[0][:, 1])))
    centres, lethal, hard, outside, (rc, cc, inside) = _cells_near(costmap, samples, footprint.circumradius + res)
    bad_for = [lethal]
    if len(parts) > 1:
        exempt = np.zeros_like(hard) if load_exempt is None else np.where(inside, load_exempt[rc, cc], False)
        bad_for.append((hard & ~exempt) | outside)
    hit = np.zeros((len(samples), len(centres)), dtype=bool)
    for part, bad in zip(parts, bad_for, strict=False):
        sel = np.flatnonzero(bad)
        if sel.size == 0:
            continue
        depth = _part_overlap_depth(part, samples, centres[sel], 0.5 * res)
        blocked = depth > 1e-9
        if robot_pose is not None:
            here = _part_overlap_depth(
                part, np.array([[robot_pose.x, robot_pose.y, robot_pose.yaw]]), centres[sel], 0.5 * res
            )[0]
            deeper = depth > here[None] + approach_tolerance
            hard_here = hard[sel]
            # Unscanned floor within the disc the body sweeps about where it stands counts
            # as free (the camera cannot see the floor right beside the base; the disc
            # planner's body was that disc): all of it for samples turning where it
            # stands, and beside or behind the body (not past its front face, where the
            # camera looks) for the others.
            rel = centres[sel] - (robot_pose.x, robot_pose.y)
            gap = np.maximum(np.abs(rel) - 0.5 * res, 0.0)
            near = np.hypot(gap[:, 0], gap[:, 1]) < body_reach
            ahead_x = rel[:, 0] * math.cos(robot_pose.yaw) + rel[:, 1] * math.sin(robot_pose.yaw)
            beside = near & (ahead_x - 0.5 * res < float(parts[0][:, 0].max()))
            turning_here = np.hypot(samples[:, 0] - robot_pose.x, samples[:, 1] - robot_pose.y) < approach_tolerance
            seen_free = np.where(turning_here[:, None], near[None], beside[None])
            under = np.where(hard_here[None], here[None] > 1e-9, (here[None] > 1e-9) | seen_free)
            blocked &= ~under | (hard_here[None] & deeper)
        hit[:, sel] |= blocked
    failing = np.flatnonzero(hit.any(axis=1))
    if failing.size == 0:
        return float(distance_ahead), None  # clear, or the path ends first (the base stops there)
    k = int(failing[0])
    cand = np.flatnonzero(hit[k])
    d2 = (centres[cand, 0] - samples[k, 0]) ** 2 + (centres[cand, 1] - samples[k, 1]) ** 2
    j = int(cand[int(np.argmin(d2))])
    free = float(stations[k - 1]) if k > 0 else 0.0
    return free, (float(centres[j, 0]), float(centres[j, 1]))


def lookahead_footprint_clear(
    costmap: LayeredCostmap,
    path: Sequence[Pose2D],
    progress_index: int,
    distance_ahead: float,
    footprint: Footprint = BARE_BASE,
    robot_pose: Pose2D | None = None,
) -> tuple[bool, tuple[float, float] | None]:
    """Whether the footprint stays in known, non-lethal space along the next
    ``distance_ahead`` [m] of the path (see :func:`free_distance_ahead`), and the first
    offending cell's centre [m] when not (where to point the head)."""
    _, first = free_distance_ahead(costmap, path, progress_index, distance_ahead, footprint, robot_pose)
    return first is None, first


def distance_to_traversable(
    costmap: LayeredCostmap,
    path: Sequence[Pose2D],
    progress_index: int,
    distance_ahead: float,
    footprint: Footprint = BARE_BASE,
    robot_pose: Pose2D | None = None,
    lead: float = 0.0,
) -> float | None:
    """How far [m] along the path (sampled as :func:`free_distance_ahead` samples it, up to
    ``distance_ahead``) the wheels' support rectangle, grown by ``lead`` [m], first overlaps
    a traversable override cell (an object placed across an obstruction): 0 when it does
    where the robot stands; None when it does nowhere within ``distance_ahead``."""
    if not path:
        raise ValueError("distance_to_traversable needs a non-empty path")
    if not (math.isfinite(distance_ahead) and distance_ahead >= 0.0):
        raise ValueError(f"distance_ahead must be a finite value >= 0, got {distance_ahead}")
    if not costmap.traversable.any():
        return None
    res = costmap.grid.resolution
    robot_xy = None if robot_pose is None else (robot_pose.x, robot_pose.y)
    samples, stations = path_samples(path, progress_index, distance_ahead, 0.5 * res, robot_xy)
    support = grow_convex(footprint.support_polygon(), lead)
    if robot_pose is not None:
        samples = np.vstack([[robot_pose.x, robot_pose.y, robot_pose.yaw], samples])
        stations = np.concatenate([[0.0], stations])
    reach = float(np.max(np.hypot(support[:, 0], support[:, 1]))) + res
    centres, _, _, _, (rc, cc, inside) = _cells_near(costmap, samples, reach)
    sel = np.flatnonzero(np.where(inside, costmap.traversable[rc, cc], False))
    if sel.size == 0:
        return None
    touching = np.flatnonzero((_part_overlap_depth(support, samples, centres[sel], 0.5 * res) > 1e-9).any(axis=1))
    return None if touching.size == 0 else float(stations[int(touching[0])])
