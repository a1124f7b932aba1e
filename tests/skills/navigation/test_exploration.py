"""Exploration waypoints: reachable now, never past the obstruction, frontiers face the
unknown, a short visiting order, and a scan-and-replan loop that covers the room and
then says there is nothing left to see.

World: a 6 m x 4 m room whose right wall has a 1.4 m gap into a 1.8 m wide corridor
(x 6.1..9.9 m); a hole spans the corridor at x 7.6..8.1 m. The "camera" in these tests is
a plain visibility model: floor cells within 3.5 m with a clear line of sight on the map.
"""

from __future__ import annotations

import itertools
import math
import random
from collections import deque

import numpy as np
import pytest

from bt_envtool.geometry import Pose2D
from bt_envtool.robot_model import PR2_BASE
from bt_envtool.skills.map.costmap import LayeredCostmap
from bt_envtool.skills.map.grid import GridSpec
from bt_envtool.skills.navigation.exploration import ExplorationConfig, ExplorationWaypoint, plan_exploration
from bt_envtool.skills.navigation.floor_coverage import coverage, reachable_floor, reachable_now

RES = 0.05
HOLE_X = (7.6, 8.1)
ROOM = (0.1, 6.0, 0.1, 3.9)  # x0, x1, y0, y1 of the room's floor [m]
CORRIDOR_BEFORE_HOLE = (6.0, HOLE_X[0], 1.1, 2.9)
START = Pose2D(1.5, 2.0, 0.0)


def _world() -> LayeredCostmap:
    grid = GridSpec.covering(10.0, 4.0, RES)
    gx, gy = grid.cell_centers()
    static = np.zeros(grid.shape, dtype=bool)

    def wall(x0: float, x1: float, y0: float, y1: float) -> None:
        static[(gx >= x0) & (gx < x1) & (gy >= y0) & (gy < y1)] = True

    wall(0.0, 0.1, 0.0, 4.0)
    wall(0.0, 6.1, 0.0, 0.1)
    wall(0.0, 6.1, 3.9, 4.0)
    wall(6.0, 6.1, 0.0, 1.3)  # right wall, gap y 1.3..2.7
    wall(6.0, 6.1, 2.7, 4.0)
    wall(6.1, 10.0, 0.0, 1.1)  # corridor walls
    wall(6.1, 10.0, 2.9, 4.0)
    wall(9.9, 10.0, 0.0, 4.0)
    costmap = LayeredCostmap(grid, static)
    costmap.obstructions[(gx >= HOLE_X[0]) & (gx < HOLE_X[1]) & (gy >= 1.1) & (gy < 2.9)] = 1
    return costmap


def _scan_from(costmap: LayeredCostmap, x: float, y: float, sensor_range: float = 3.5) -> None:
    """Mark every floor cell within range and line of sight (map cells block) scanned."""
    grid = costmap.grid
    gx, gy = grid.cell_centers()
    floor = ~costmap.static & (costmap.obstructions == 0)
    rows, cols = np.nonzero(floor & (np.hypot(gx - x, gy - y) <= sensor_range))
    t = np.linspace(0.0, 1.0, int(sensor_range / 0.02))[None, :]
    px = x + (gx[rows, cols][:, None] - x) * t
    py = y + (gy[rows, cols][:, None] - y) * t
    r, c, _ = grid.points_to_cells(np.stack([px.ravel(), py.ravel()], axis=1))
    blocked = costmap.static[r, c].reshape(px.shape)[:, :-1].any(axis=1)
    costmap.scanned[rows[~blocked], cols[~blocked]] = True


def _in_box(gx: np.ndarray, gy: np.ndarray, box: tuple[float, float, float, float]) -> np.ndarray:
    return (gx >= box[0]) & (gx < box[1]) & (gy >= box[2]) & (gy < box[3])


def _room_floor(costmap: LayeredCostmap) -> np.ndarray:
    """The floor a board could be fetched from: the room and the corridor before the hole."""
    gx, gy = costmap.grid.cell_centers()
    return (_in_box(gx, gy, ROOM) | _in_box(gx, gy, CORRIDOR_BEFORE_HOLE)) & ~costmap.static


def _cell(costmap: LayeredCostmap, pose: Pose2D) -> tuple[int, int]:
    return costmap.grid.world_to_cell(pose.x, pose.y)


def _assert_drivable(costmap: LayeredCostmap, robot: Pose2D, waypoints: list[ExplorationWaypoint]) -> None:
    now = reachable_now(costmap, (robot.x, robot.y))
    for w in waypoints:
        assert now[_cell(costmap, w.pose)], f"{w} is not reachable now"
        # Never past the hole: the wheels (support disc) stay before it.
        assert w.pose.x < HOLE_X[0] - PR2_BASE.support_radius + 1e-9, f"{w} lies at or beyond the obstruction"


def _geodesic(mask: np.ndarray, start: tuple[int, int]) -> np.ndarray:
    """8-connected BFS distance [cells, octile-free: each step 1] through ``mask``."""
    dist = np.full(mask.shape, np.inf)
    dist[start] = 0.0
    queue = deque([start])
    while queue:
        r, c = queue.popleft()
        for dr, dc in itertools.product((-1, 0, 1), repeat=2):
            nr, nc = r + dr, c + dc
            if 0 <= nr < mask.shape[0] and 0 <= nc < mask.shape[1] and mask[nr, nc] and dist[nr, nc] == np.inf:
                dist[nr, nc] = dist[r, c] + 1.0
                queue.append((nr, nc))
    return dist


# --- reachability and coverage -------------------------------------------------------------------------
def test_reachable_floor_stops_at_the_obstruction() -> None:
    costmap = _world()
    gx, _ = costmap.grid.cell_centers()
    reach = reachable_floor(costmap, (START.x, START.y))
    assert reach[_cell(costmap, Pose2D(7.0, 2.0))], "the corridor before the hole is reachable"
    assert reach[_cell(costmap, Pose2D(4.0, 1.0))]
    assert not reach[gx >= HOLE_X[0] - PR2_BASE.support_radius + 1e-9].any(), "nothing at or past the hole"
    assert not reach[_cell(costmap, Pose2D(9.0, 2.0))]


def test_reachable_now_only_through_scanned_floor_and_not_across_the_hole() -> None:
    costmap = _world()
    _scan_from(costmap, 7.0, 2.0)  # sees across the hole into the far corridor
    gx, gy = costmap.grid.cell_centers()
    assert costmap.scanned[_cell(costmap, Pose2D(9.0, 2.0))], "test set-up: the far side is seen"
    now = reachable_now(costmap, (7.0, 2.0))
    assert now[_cell(costmap, Pose2D(7.0, 2.0))]
    assert not now[gx >= HOLE_X[0]].any(), "scanned floor past the hole is not reachable"
    # Every reachable configuration has its whole body disc on scanned floor.
    rows, cols = np.nonzero(now)
    for r, c in list(zip(rows, cols, strict=True))[::37]:
        x, y = costmap.grid.cell_to_world(int(r), int(c))
        near = np.hypot(np.maximum(np.abs(gx - x) - RES / 2, 0), np.maximum(np.abs(gy - y) - RES / 2, 0))
        disc = near < PR2_BASE.body_radius
        assert costmap.known()[disc].all() and not costmap.static[disc].any()


def test_reachable_now_lets_the_robot_stand_on_unscanned_floor_under_itself() -> None:
    costmap = _world()  # nothing scanned: only the robot's own configuration
    now = reachable_now(costmap, (START.x, START.y))
    assert now[_cell(costmap, START)]
    rows, cols = np.nonzero(now)
    r0, c0 = _cell(costmap, START)
    assert np.abs(rows - r0).max() <= 1 and np.abs(cols - c0).max() <= 1, "only the robot's own configuration"


def test_coverage_counts_the_room_not_what_lies_past_the_hole() -> None:
    costmap = _world()
    assert coverage(costmap, (START.x, START.y)) < 0.05
    gx, _ = costmap.grid.cell_centers()
    costmap.scanned[gx > HOLE_X[1]] = ~costmap.static[gx > HOLE_X[1]]
    assert coverage(costmap, (START.x, START.y)) < 0.05, "floor past the hole does not count"
    costmap.scanned |= _room_floor(costmap)
    assert coverage(costmap, (START.x, START.y)) == pytest.approx(1.0)


# --- waypoints -----------------------------------------------------------------------------------------
def test_with_nothing_scanned_the_first_waypoint_is_a_look_around_on_the_spot() -> None:
    costmap = _world()
    waypoints = plan_exploration(costmap, START)
    assert len(waypoints) == 1  # nothing else is reachable yet
    w = waypoints[0]
    assert w.kind == "rotate" and (w.pose.x, w.pose.y) == (START.x, START.y)
    assert w.gain_m2 > 10.0


def test_waypoints_are_reachable_now_and_never_past_the_obstruction() -> None:
    costmap = _world()
    robot = Pose2D(5.0, 2.0, 0.0)
    _scan_from(costmap, robot.x, robot.y)
    _scan_from(costmap, 7.0, 2.0)  # the far side of the hole is seen, but not reachable
    waypoints = plan_exploration(costmap, robot)
    assert waypoints, "the room's left part is still unseen"
    _assert_drivable(costmap, robot, waypoints)
    for a, b in itertools.combinations(waypoints, 2):
        assert a.pose.distance_to(b.pose) >= ExplorationConfig().min_waypoint_spacing - 1e-9


def test_the_relaxed_planner_finds_a_sound_path_to_every_waypoint() -> None:
    planner = pytest.importorskip("bt_envtool.skills.navigation.relaxed_planner")
    costmap = _world()
    robot = Pose2D(5.0, 2.0, 0.0)
    _scan_from(costmap, robot.x, robot.y)
    waypoints = plan_exploration(costmap, robot)
    assert waypoints
    for w in waypoints:
        plan = planner.plan_relaxed(costmap, robot, (w.pose.x, w.pose.y), planner.PlannerConfig())
        assert plan.is_sound, f"the path to {w} would cross an obstruction"


def _strip_seen() -> LayeredCostmap:
    """The world with a strip along the room's middle seen (as if on the way in), and a
    short-sighted camera, so that the rest takes several waypoints of every kind."""
    costmap = _world()
    for x in (2.0, 3.0, 4.0, 5.0, 6.5):
        _scan_from(costmap, x, 2.0, sensor_range=1.2)
    return costmap


SHORT_SIGHTED = ExplorationConfig(sensor_range=1.5)


def test_frontier_waypoints_face_unscanned_floor() -> None:
    costmap = _strip_seen()
    waypoints = plan_exploration(costmap, Pose2D(2.0, 2.0, 0.0), SHORT_SIGHTED)
    frontiers = [w for w in waypoints if w.kind == "frontier"]
    assert len(frontiers) >= 2
    gx, gy = costmap.grid.cell_centers()
    unseen = _room_floor(costmap) & ~costmap.scanned
    for w in frontiers:
        dx, dy = gx - w.pose.x, gy - w.pose.y
        near = unseen & (np.hypot(dx, dy) < 2.0)
        ahead = dx * math.cos(w.pose.yaw) + dy * math.sin(w.pose.yaw)
        assert (near & (ahead > 0)).sum() > 2 * (near & (ahead < 0)).sum(), f"{w} does not face the unseen floor"


def test_visiting_order_is_short() -> None:
    costmap = _strip_seen()
    robot = Pose2D(2.0, 2.0, 0.0)
    waypoints = plan_exploration(costmap, robot, SHORT_SIGHTED)
    assert {w.kind for w in waypoints} == {"rotate", "wall", "frontier"}
    assert len(waypoints) >= 4
    now = reachable_now(costmap, (robot.x, robot.y))
    nodes = [_cell(costmap, robot)] + [_cell(costmap, w.pose) for w in waypoints]
    dist = np.array([[_geodesic(now, a)[b] for b in nodes] for a in nodes])
    assert np.isfinite(dist).all()

    def length(order: tuple[int, ...]) -> float:
        route = (0, *order)
        return float(sum(dist[a, b] for a, b in itertools.pairwise(route)))

    given = length(tuple(range(1, len(nodes))))
    rng = random.Random(0)
    others = []
    for _ in range(300):
        perm = list(range(1, len(nodes)))
        rng.shuffle(perm)
        others.append(length(tuple(perm)))
    assert given <= min(others) * 1.15
    assert given < float(np.median(others)) * 0.8


def test_scan_and_replan_covers_the_room_then_returns_nothing() -> None:
    costmap = _world()
    robot = START
    visited: list[tuple[float, float]] = []
    for _ in range(20):
        waypoints = plan_exploration(costmap, robot, visited=visited)
        if not waypoints:
            break
        _assert_drivable(costmap, robot, waypoints)
        visited.append((robot.x, robot.y))
        robot = waypoints[0].pose
        _scan_from(costmap, robot.x, robot.y)
    else:
        pytest.fail("exploration did not finish within 20 waypoints")
    room = _room_floor(costmap)
    assert costmap.scanned[room].mean() >= 0.9
    assert coverage(costmap, (robot.x, robot.y), visited=visited) >= 0.9
    assert len(visited) <= 8, f"{len(visited)} stops for a 6 m x 4 m room and a short corridor"
    assert plan_exploration(costmap, robot, visited=visited) == []


def test_visited_positions_are_not_proposed_again() -> None:
    costmap = _world()
    _scan_from(costmap, START.x, START.y, sensor_range=2.0)
    first = plan_exploration(costmap, START)
    assert first
    again = plan_exploration(costmap, START, visited=[(w.pose.x, w.pose.y) for w in first])
    for w in again:
        assert min(w.pose.distance_to(v.pose) for v in first) >= ExplorationConfig().revisit_radius


@pytest.mark.parametrize(
    "bad",
    [
        {"body_radius": 0.0},
        {"sensor_range": -1.0},
        {"sensor_range": math.nan},
        {"sensor_min_range": 4.0},
        {"wall_offset": 0.3},
        {"max_waypoints": 0},
        {"max_waypoints": 2.5},
        {"coverage_goal": 0.0},
        {"coverage_goal": 1.5},
        {"min_gain_m2": -0.1},
        {"gain_resolution": 0.0},
    ],
)
def test_config_rejects_bad_values(bad: dict[str, float]) -> None:
    with pytest.raises(ValueError, match=next(iter(bad))):
        ExplorationConfig(**bad)  # type: ignore[arg-type]
