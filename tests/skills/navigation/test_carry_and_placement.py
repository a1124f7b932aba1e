"""Carrying with the load's footprint, and checking where a dropped board lies."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from bt_envtool.errors import NoPathFound, UnreachableDropPose
from bt_envtool.geometry import Pose2D, rectangle_corners
from bt_envtool.robot import CameraFrame, CameraIntrinsics, arms_floor_points
from bt_envtool.skills.map.costmap import LayeredCostmap
from bt_envtool.skills.map.footprint import footprint_cells, loaded_base, pose_is_free
from bt_envtool.skills.map.grid import GridSpec
from bt_envtool.skills.map.static_map import rasterise_convex
from bt_envtool.skills.navigation.carry_planning import (
    chord_length,
    load_polygon,
    loaded_outline,
    plan_carry_route,
    slide_drop_pose,
)
from bt_envtool.skills.navigation.footprint_space import build_footprint_space
from bt_envtool.skills.navigation.relaxed_planner import PlannerConfig
from bt_envtool.skills.perception.placement_check import (
    PlacedObject,
    check_placement,
    mark_traversable,
    observe_placed_object,
    traversable_polygon,
)
from tests.skills.manipulation.planar_arms import LEFT, RIGHT, PlanarArms

RES = 0.05


def _building() -> LayeredCostmap:
    """A 10 x 8 m room (x < 6) with a corridor y 5..7 leading east, all scanned."""
    grid = GridSpec.covering(12.0, 8.0, RES)
    static = np.zeros(grid.shape, dtype=bool)
    walls = [
        ((0, 0), (12, 0)),
        ((12, 0), (12, 8)),
        ((12, 8), (0, 8)),
        ((0, 8), (0, 0)),
        ((6, 0), (6, 5)),
        ((6, 7), (6, 8)),
        ((6, 5), (12, 5)),
        ((6, 7), (12, 7)),
    ]
    for (x0, y0), (x1, y1) in walls:
        yaw = math.atan2(y1 - y0, x1 - x0)
        rasterise_convex(
            static,
            grid,
            rectangle_corners(((x0 + x1) / 2, (y0 + y1) / 2), (math.hypot(x1 - x0, y1 - y0) + 0.1, 0.1), yaw),
        )
    cm = LayeredCostmap(grid, static)
    cm.scanned[:] = True
    return cm


FOOT = loaded_base(load_polygon(1.0, 0.8, 0.88), margin=0.04)
PLANNER = PlannerConfig(time_budget_s=30.0)


def test_the_loaded_robot_cannot_enter_the_corridor_sideways_but_can_heading_along_it():
    cm = _building()
    space = build_footprint_space(cm, FOOT, 16)
    row, col = cm.grid.world_to_cell(8.0, 6.0)
    assert not space.blocked[0, row, col]  # heading east, along the corridor
    assert space.blocked[4, row, col]  # heading north, across it
    assert space.sweep[0, row, col]  # and it cannot turn there


def test_route_turns_where_the_load_fits_then_drives_down_the_corridor_at_the_drop_heading():
    cm = _building()
    start, goal = Pose2D(3.0, 3.0, math.pi / 2), Pose2D(8.0, 6.0, 0.0)
    route = plan_carry_route(cm, start, goal, FOOT, PLANNER)
    assert route.poses[0] == start
    assert route.poses[-1] == goal  # the exact drop pose, at the exact drop heading
    space = build_footprint_space(cm, FOOT, 16)
    assert not any(space.pose_blocked(p) for p in route.poses[1:-1])
    # In the corridor (x > 6) the load points along it (within a heading step): it turned
    # from north to east in the room, where the swept load fits.
    for p in route.poses:
        if p.x > 6.0:
            assert abs(p.yaw) <= math.radians(22.5) + 1e-6, p


def test_carrying_never_crosses_an_obstruction():
    cm = _building()
    xs, ys = cm.grid.cell_centers()
    cm.obstructions[(xs > 9.0) & (xs < 9.5) & (ys > 5) & (ys < 7)] = 1
    with pytest.raises(NoPathFound, match="without crossing an obstruction"):
        plan_carry_route(cm, Pose2D(7.5, 6.0, 0.0), Pose2D(10.0, 6.0, 0.0), FOOT, PLANNER)


def _l_corridor(width: float) -> LayeredCostmap:
    """A corridor ``width`` [m] wide running east from x = 0.5 and turning north at x = 6."""
    grid = GridSpec.covering(10.0, 9.0, RES)
    gx, gy = grid.cell_centers()
    east = (gx > 0.5) & (gx < 6.0 + width) & (gy > 0.5) & (gy < 0.5 + width)
    north = (gx > 6.0) & (gx < 6.0 + width) & (gy > 0.5) & (gy < 8.5)
    cm = LayeredCostmap(grid, ~(east | north))
    cm.scanned[:] = True
    return cm


def test_in_an_l_corridor_the_loaded_robot_turns_at_the_corner_where_its_swept_load_fits():
    """1.7 m wide: the load (1.45 m from the base centre) cannot turn anywhere in the legs,
    and a disc of its sweep (2.9 m) fits nowhere, but the holonomic base can swing it round
    the corner, turning and moving a step at a time."""
    cm = _l_corridor(1.7)
    start, goal = Pose2D(2.0, 1.35, 0.0), Pose2D(6.85, 6.5, math.pi / 2)
    route = plan_carry_route(cm, start, goal, FOOT, PLANNER)
    assert route.poses[-1] == goal
    space = build_footprint_space(cm, FOOT, 16)
    assert not any(space.pose_blocked(p) for p in route.poses[1:-1])
    turning = [p for p in route.poses if 0.3 < p.yaw < math.pi / 2 - 0.3]
    assert turning and all(5.0 < p.x < 7.7 and p.y < 3.0 for p in turning)  # at the corner, nowhere else
    assert FOOT.circumradius * 2 > 1.7 + 1.0  # (the old swept-disc turn spot could not exist here)


def test_a_corridor_too_narrow_to_turn_the_load_in_has_no_route():
    # The loaded robot is 1.8 m long and 0.9 m wide: round a corner of 1.2 m legs no
    # motion takes it (a 0.9 m wide rectangle longer than 2 (sqrt(2) 1.2 - 0.9) = 1.6 m).
    cm = _l_corridor(1.2)
    with pytest.raises(NoPathFound, match="fits"):
        plan_carry_route(cm, Pose2D(2.0, 1.1, 0.0), Pose2D(6.6, 6.5, math.pi / 2), FOOT, PLANNER)
    # Turning round in the straight part is impossible too: nothing to carry it back with.
    cm = _l_corridor(1.5)
    with pytest.raises(NoPathFound):
        plan_carry_route(cm, Pose2D(2.0, 1.25, 0.0), Pose2D(4.0, 1.25, math.pi), FOOT, PLANNER)


def _exactly_free_along(cm: LayeredCostmap, poses: tuple[Pose2D, ...], step: float = 0.01) -> bool:
    """Every pose along the route, position and yaw interpolated as the follower and the
    path guard take a segment, is free by the exact footprint (not the planner's layers)."""
    for a, b in itertools.pairwise(poses):
        n = max(math.ceil(max(a.distance_to(b), 0.6 * abs(b.yaw - a.yaw)) / step), 1)
        for t in np.linspace(0.0, 1.0, n + 1):
            p = Pose2D(a.x + t * (b.x - a.x), a.y + t * (b.y - a.y), a.yaw + t * (b.yaw - a.yaw))
            if not pose_is_free(cm, FOOT, p, unscanned_is_lethal=True):
                return False
    return True


def test_round_a_corner_of_1_5_m_legs_the_loaded_robot_pivots_about_its_middle():
    # Turning in place sweeps its 1.45 m reach, and the 1.7 m corner of the test above is
    # the narrowest it turns in so; pivoting about the middle of its length (the holonomic
    # base turns about any point) takes it round 1.5 m legs, as the generator's side rooms
    # assume (gen_s1_0012: no carry route out without it).
    cm = _l_corridor(1.5)
    start, goal = Pose2D(2.0, 1.25, 0.0), Pose2D(6.75, 6.5, math.pi / 2)
    route = plan_carry_route(cm, start, goal, FOOT, PLANNER)
    assert route.poses[-1] == goal
    assert _exactly_free_along(cm, route.poses)
    moving_turns = [
        (a, b)
        for a, b in zip(route.poses, route.poses[1:], strict=False)
        if a.distance_to(b) > 0.1 and abs(b.yaw - a.yaw) > 0.2
    ]
    assert moving_turns  # it turns while it moves


HOLE = [(9.0, 5.0), (9.5, 5.0), (9.5, 7.0), (9.0, 7.0)]


@pytest.mark.parametrize(
    ("center", "yaw", "length", "width", "spread", "ok", "fragment"),
    [
        ((9.25, 6.0), 0.0, 1.0, 0.8, 0.004, True, ""),
        ((9.25, 6.0), math.radians(8), 1.0, 0.8, 0.004, True, ""),
        ((9.55, 6.0), 0.0, 1.0, 0.8, 0.004, False, "only -0.05 m"),  # 30 cm too far: the near side has nothing
        ((9.25, 6.0), math.pi / 2, 1.0, 0.8, 0.004, True, ""),  # turned: 0.8 along the crossing still bridges
        ((9.25, 6.0), math.pi / 2, 1.0, 0.6, 0.004, False, "only 0.05 m"),  # turned: only 0.6 m along the crossing
        ((9.25, 6.0), 0.0, 1.0, 0.6, 0.004, False, "wide across"),  # narrower than the wheel track
        ((9.25, 6.0), 0.0, 1.0, 0.8, 0.06, False, "flat"),  # tipped into the hole
        ((7.0, 6.0), 0.0, 1.0, 0.8, 0.004, False, "does not cross"),
    ],
)
def test_placement_is_good_only_when_the_board_bridges_with_margin(center, yaw, length, width, spread, ok, fragment):
    placed = PlacedObject(center, yaw, length, width, 0.03, spread, 5000)
    check = check_placement(placed, HOLE, crossing_yaw=0.0, min_width=0.68, bearing_margin=0.15)
    assert check.ok is ok
    if not ok:
        assert any(fragment in r for r in check.reasons), check.reasons


def _flat_frame(points: np.ndarray) -> CameraFrame:
    n = len(points)
    pts = points.reshape(1, n, 3).astype(np.float32)
    k = CameraIntrinsics(n, 1, 500.0, 500.0, n / 2, 0.5, 0.1, 6.0)
    return CameraFrame(
        0.0, np.zeros((1, n, 3), np.uint8), np.ones((1, n), np.float32), pts, k, np.eye(4), Pose2D(8.0, 6.0, 0.0)
    )


def test_observing_a_board_lying_across_the_hole_from_its_points():
    rng = np.random.default_rng(0)
    local = rng.uniform([-0.5, -0.4], [0.5, 0.4], size=(4000, 2))
    yaw = math.radians(5)
    c, s = math.cos(yaw), math.sin(yaw)
    xy = local @ np.array([[c, s], [-s, c]]) + [9.25, 6.02]
    board = np.column_stack([xy, np.full(len(xy), 0.03)])
    floor = np.column_stack([rng.uniform(8, 11, (3000, 2)), np.zeros(3000)])
    placed = observe_placed_object([_flat_frame(np.vstack([board, floor]))], HOLE)
    assert placed is not None
    assert placed.length == pytest.approx(1.0, abs=0.02) and placed.width == pytest.approx(0.8, abs=0.02)
    assert placed.center_xy == pytest.approx((9.25, 6.02), abs=0.01)
    assert math.degrees(placed.yaw) == pytest.approx(5.0, abs=0.5)
    assert observe_placed_object([_flat_frame(floor)], HOLE) is None  # nothing there: no object


def test_mark_traversable_covers_the_hole_under_the_board_only():
    cm = _building()
    xs, ys = cm.grid.cell_centers()
    hole = (xs > 9.0) & (xs < 9.5) & (ys > 5.0) & (ys < 7.0)
    cm.obstructions[hole] = 1
    placed = PlacedObject((9.25, 6.0), 0.0, 1.0, 0.8, 0.03, 0.004, 5000)
    cm.obstacles[cm.grid.world_to_cell(9.25, 6.1)] = True  # seen while it fell
    assert mark_traversable(cm, traversable_polygon(placed)) > 0
    assert not cm.obstacles[cm.grid.world_to_cell(9.25, 6.1)]
    active = cm.active_obstructions() > 0
    assert not active[cm.grid.world_to_cell(9.25, 6.0)]
    assert active[cm.grid.world_to_cell(9.25, 5.2)]  # beside the board the hole is still a hole


def test_a_drop_pose_where_the_loaded_robot_does_not_fit_is_refused():
    cm = _building()
    with pytest.raises(UnreachableDropPose, match=r"drop pose \(11\.50, 6\.00\)"):
        plan_carry_route(cm, Pose2D(8.0, 6.0, 0.0), Pose2D(11.5, 6.0, 0.0), FOOT, PLANNER)


def test_the_loaded_outline_holds_the_arms_that_stand_out_beside_the_load() -> None:
    arms = PlanarArms()
    sideways = {LEFT: np.array([math.pi / 2, 0.0, 0.0]), RIGHT: np.array([-math.pi / 2, 0.0, 0.0])}
    points = arms_floor_points(arms, sideways, 0.0)  # type: ignore[arg-type]
    assert points[:, 1].max() > 0.3 + 0.85, "the left arm reaches 0.9 m out from its mount"
    load = load_polygon(0.6, 0.4, 0.7)
    outline = loaded_outline(load, points)
    assert outline[:, 1].max() == pytest.approx(points[:, 1].max(), abs=2e-3)
    assert outline[:, 1].min() == pytest.approx(points[:, 1].min(), abs=2e-3)
    assert outline[:, 0].max() == pytest.approx(load[:, 0].max(), abs=2e-3), "the load's far edge is still the front"
    bare = loaded_outline(load, None)
    assert bare[:, 1].max() == pytest.approx(load[:, 1].max(), abs=1e-6)


def test_chord_length_spans_first_entry_to_last_exit() -> None:
    square = rectangle_corners((0.0, 0.0), (1.0, 2.0), 0.0)
    assert chord_length(square, (-3.0, 0.5), 0.0) == pytest.approx(1.0)
    assert chord_length(square, (0.0, 0.0), math.pi / 2) == pytest.approx(2.0)
    assert chord_length(square, (0.0, 1.5), 0.0) == 0.0, "misses"


def test_a_drop_pose_beside_a_wall_slides_along_the_hole_to_where_the_loaded_robot_fits() -> None:
    grid = GridSpec.covering(8.0, 4.0, 0.05)
    static = np.zeros(grid.shape, dtype=bool)
    rasterise_convex(static, grid, rectangle_corners((4.0, 3.5), (8.0, 0.2), 0.0))  # a wall at y 3.4-3.6
    costmap = LayeredCostmap(grid, static)
    costmap.scanned[:] = True
    hole = rectangle_corners((5.0, 2.0), (0.5, 3.0), 0.0)  # across y 0.5-3.5
    footprint = loaded_base(load_polygon(1.0, 1.0, 0.88), 0.05)
    drop = Pose2D(5.0 - 0.88, 3.0, 0.0)  # the board would reach y 3.56: into the wall
    slide = slide_drop_pose(costmap, footprint, drop, hole)
    assert slide is not None and -0.6 <= slide < -0.1, "slides away from the wall, not more than needed"
    assert slide_drop_pose(costmap, footprint, Pose2D(drop.x, 2.0, 0.0), hole) == 0.0, "fits: stays"
    narrow = rectangle_corners((5.0, 3.1), (0.5, 0.6), 0.0)  # a hole only by the wall: sliding leaves it
    assert slide_drop_pose(costmap, footprint, drop, narrow) is None


def test_a_long_load_between_two_lattice_headings_starts_even_where_the_headings_swing_it_into_obstacles() -> None:
    grid = GridSpec.covering(8.0, 4.0, 0.05)
    costmap = LayeredCostmap(grid, np.zeros(grid.shape, dtype=bool))
    costmap.scanned[:] = True
    footprint = loaded_base(load_polygon(1.2, 0.8, 0.98), 0.05)
    planner = PlannerConfig(unscanned_is_lethal=False)
    step = 2.0 * math.pi / planner.headings
    start = Pose2D(2.0, 2.0, 0.5 * step)  # half-way between two headings
    exact = np.zeros(grid.shape, dtype=bool)
    for part in footprint.parts():
        exact[footprint_cells(grid, part, start)] = True
    for yaw in (0.0, step):  # cells the far end covers at the two lattice headings only
        for part in footprint.parts():
            rows, cols = footprint_cells(grid, part, Pose2D(2.025, 2.025, yaw))
            costmap.obstacles[rows, cols] |= ~exact[rows, cols]
    assert pose_is_free(costmap, footprint, start, False)
    route = plan_carry_route(costmap, start, Pose2D(5.5, 2.0, 0.0), footprint, planner)
    assert route.poses[0].x == pytest.approx(start.x, abs=0.05) and route.poses[-1].x == pytest.approx(5.5, abs=0.05)


def test_where_the_load_starts_over_its_old_place_the_body_still_keeps_off_that_place() -> None:
    # Docked at a board's end: its old place (seen obstacles: the board's top, over a
    # pedestal) lies under the lifted load, the body's front one cell into it. The route
    # to a drop pose on the far side must take the body round the old place, not across it.
    grid = GridSpec.covering(10.0, 8.0, 0.05)
    costmap = LayeredCostmap(grid, np.zeros(grid.shape, dtype=bool))
    costmap.scanned[:] = True
    footprint = loaded_base(load_polygon(1.2, 0.8, 0.98), 0.04)
    start = Pose2D(4.0, 4.0, math.pi + 0.3)  # facing the board, between two lattice headings
    board = rectangle_corners(start.to_world((0.98, 0.0)), (1.3, 0.9), start.yaw)
    old_place = np.zeros(grid.shape, dtype=bool)
    rasterise_convex(old_place, grid, board)
    costmap.obstacles |= old_place
    body_at_start = np.zeros(grid.shape, dtype=bool)
    body_at_start[footprint_cells(grid, footprint.parts()[0], start)] = True
    assert (body_at_start & old_place).any()  # the docked body overlaps it
    route = plan_carry_route(
        costmap,
        start,
        Pose2D(2.2, 6.0, math.pi),
        footprint,
        PlannerConfig(unscanned_is_lethal=False),
        load_exempt=old_place,
    )
    assert (route.poses[-1].x, route.poses[-1].y) == pytest.approx((2.2, 6.0), abs=0.05)
    for pose in route.poses:
        body = np.zeros(grid.shape, dtype=bool)
        body[footprint_cells(grid, footprint.parts()[0], pose)] = True
        assert not (body & old_place & ~body_at_start).any(), pose


def _body_cells(grid: GridSpec, pose: Pose2D) -> np.ndarray:
    body = np.zeros(grid.shape, dtype=bool)
    body[footprint_cells(grid, FOOT.parts()[0], pose)] = True
    return body


@pytest.mark.parametrize("patch_y", [(1.0, 3.2), (0.0, 8.0)])
def test_the_carry_keeps_the_wheels_on_seen_floor_where_it_can(patch_y: tuple[float, float]) -> None:
    # Carrying, the load hides the floor ahead of the body from the camera: a route over
    # unscanned floor there ends path_blocked (generated gen_s1_0003, gen_s1_0021). With
    # seen floor round the patch, the body goes round it (the load may pass above it);
    # with unscanned floor wall to wall, the route over it is the one there is.
    cm = _building()
    xs, ys = cm.grid.cell_centers()
    patch = (xs > 2.8) & (xs < 3.6) & (ys > patch_y[0]) & (ys < patch_y[1])
    cm.scanned[patch] = False
    start, goal = Pose2D(1.5, 2.0, 0.0), Pose2D(4.3, 2.0, 0.0)
    planner = PlannerConfig(unscanned_is_lethal=False, time_budget_s=30.0)
    plain = plan_carry_route(cm, start, goal, FOOT, planner)
    assert any((_body_cells(cm.grid, p) & patch).any() for p in plain.poses)  # straight across
    route = plan_carry_route(cm, start, goal, FOOT, planner, seen_floor_first=True)
    assert (route.poses[-1].x, route.poses[-1].y) == pytest.approx((goal.x, goal.y), abs=1e-6)
    over = [p for p in route.poses if (_body_cells(cm.grid, p) & patch).any()]
    if patch_y == (0.0, 8.0):
        assert over  # no other way
    else:
        assert not over, over[0]


def test_the_load_passes_above_unscanned_floor_and_the_wheels_do_not() -> None:
    cm = _building()
    pose = Pose2D(2.0, 2.0, 0.0)
    under_load = np.zeros(cm.grid.shape, dtype=bool)
    under_load[footprint_cells(cm.grid, FOOT.parts()[1], pose)] = True
    cm.scanned[under_load & ~_body_cells(cm.grid, pose)] = False
    assert pose_is_free(cm, FOOT, pose, unscanned_is_lethal=True)
    space = build_footprint_space(cm, FOOT, 16, unscanned_is_lethal=True)
    assert not space.pose_blocked(pose)
    cm.scanned[_body_cells(cm.grid, pose)] = False
    assert not pose_is_free(cm, FOOT, pose, unscanned_is_lethal=True)
    assert build_footprint_space(cm, FOOT, 16, unscanned_is_lethal=True).pose_blocked(pose)


def test_a_carry_planned_again_where_the_load_stands_over_an_obstacle_backs_out_straight_first():
    """A carry stopped on its way with its load over something seen since (gen_s1_0003: a
    board's corner on a pedestal under the load's far end) is planned again from where the
    load fits, straight behind it: here 0.45 m back, beyond the 0.3 m that used to be tried."""
    cm = _building()
    start, goal = Pose2D(3.0, 3.0, 0.0), Pose2D(8.0, 6.0, 0.0)
    xs, ys = cm.grid.cell_centers()
    far_end = start.x + 0.88 + 0.5  # the load's far edge
    cm.obstacles[(np.abs(xs - (far_end - 0.35)) < 0.05) & (np.abs(ys - 3.0) < 0.1)] = True
    route = plan_carry_route(cm, start, goal, FOOT, PLANNER)
    assert route.poses[0] == start and route.poses[-1] == goal
    first = route.poses[1]
    assert first.yaw == start.yaw and first.y == pytest.approx(start.y)
    assert 0.3 < start.x - first.x <= 0.6  # backed straight out, no further than needed
    assert pose_is_free(cm, FOOT, first, True, None)
