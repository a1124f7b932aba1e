"""The footprint planner over (cell, heading): the PR2's square base (and a carried load)
where the disc planner saw a 0.94 m disc."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bt_envtool.errors import GoalOccupied, NoPathFound, PlanningTimeout, StartOccupied
from bt_envtool.geometry import Pose2D, wrap_angle
from bt_envtool.robot_model import PR2_BASE
from bt_envtool.skills.map.costmap import LayeredCostmap
from bt_envtool.skills.map.footprint import Footprint, bare_base, footprint_cells, pose_is_free
from bt_envtool.skills.map.grid import GridSpec
from bt_envtool.skills.navigation.footprint_planner import space_for
from bt_envtool.skills.navigation.relaxed_planner import PlannerConfig, plan_relaxed
from tests.skills.navigation.lattice_reference import reference_cost
from tests.skills.navigation.test_relaxed_planner import box, empty_costmap, random_costmap

RES = 0.05
BARE = bare_base(0.03)
CONFIG = PlannerConfig(footprint=BARE, time_budget_s=30.0)
HALF = PR2_BASE.body_length / 2


def door_map(width: float) -> LayeredCostmap:
    """8 x 4 m, all scanned, a 0.2 m wall across x = 4 with a door of ``width`` [m] centred
    on y = 2 (cell-aligned)."""
    costmap = empty_costmap(8.0, 4.0)
    costmap.static |= box(costmap, 3.9, 4.1, 0.0, 4.0) & ~box(costmap, 3.9, 4.1, 2.0 - width / 2, 2.0 + width / 2)
    return costmap


def _clear_of_lethal(costmap: LayeredCostmap, footprint: Footprint, poses: tuple[Pose2D, ...]) -> bool:
    return all(pose_is_free(costmap, footprint, p, unscanned_is_lethal=True) for p in poses)


# --- what the real footprint makes possible ------------------------------------------------------
def test_a_075_m_door_is_passed_aligned_and_the_disc_planner_refuses_it() -> None:
    costmap = door_map(0.75)
    start, goal = Pose2D(1.5, 2.0, 0.0), (6.5, 2.0)
    with pytest.raises(NoPathFound):
        plan_relaxed(costmap, start, goal, PlannerConfig())  # the disc: 0.94 m across
    plan = plan_relaxed(costmap, start, goal, CONFIG)
    assert plan.is_sound
    in_door = [p for p in plan.poses if 3.8 <= p.x <= 4.2]
    assert in_door and all(abs(wrap_angle(p.yaw) % (math.pi / 2)) < 1e-6 for p in in_door)  # square to the door
    assert _clear_of_lethal(costmap, BARE, plan.poses)
    assert plan.poses[-1].x == goal[0] and plan.poses[-1].y == goal[1]


def test_a_door_narrower_than_the_square_is_refused() -> None:
    with pytest.raises(NoPathFound, match="even across obstructions"):
        plan_relaxed(door_map(0.70), Pose2D(1.5, 2.0, 0.0), (6.5, 2.0), CONFIG)


def test_a_goal_within_tolerance_of_a_wall_is_reached_at_its_nearest_free_configuration() -> None:
    costmap = empty_costmap(6.0, 4.0)
    costmap.static |= box(costmap, 5.0, 6.0, 0.0, 4.0)  # the corridor's end wall at x = 5
    start = Pose2D(1.0, 2.0, 0.0)
    near = (5.0 - 0.55, 2.0)  # the goal: 0.55 m from the wall, tolerance 0.3
    plan = plan_relaxed(costmap, start, near, PlannerConfig(footprint=BARE, goal_tolerance=0.3))
    assert (plan.poses[-1].x, plan.poses[-1].y) == near  # the square fits there: the exact goal
    inside = (5.0 + 0.1, 2.0)  # in the wall: the nearest free configuration within 0.7 m
    with pytest.raises(GoalOccupied):
        plan_relaxed(costmap, start, inside, CONFIG)
    plan = plan_relaxed(costmap, start, inside, PlannerConfig(footprint=BARE, goal_tolerance=0.7))
    last = plan.poses[-1]
    assert math.hypot(last.x - inside[0], last.y - inside[1]) <= 0.7
    assert last.x + HALF + BARE.margin <= 5.0 + 1e-9  # against the wall, not a disc radius away
    assert last.x > 5.0 - HALF - BARE.margin - 2 * RES  # as near as the lattice allows


def test_a_goal_that_no_configuration_within_tolerance_fits_is_goal_occupied_naming_it() -> None:
    costmap = empty_costmap(6.0, 4.0)
    costmap.static |= box(costmap, 3.0, 6.0, 0.0, 4.0)
    with pytest.raises(GoalOccupied, match=r"\(4\.000, 2\.000\)") as err:
        plan_relaxed(costmap, Pose2D(1.0, 2.0), (4.0, 2.0), PlannerConfig(footprint=BARE, goal_tolerance=0.3))
    assert err.value.details["reason"] == "blocked"


def test_a_boxed_in_goal_is_no_path_found() -> None:
    costmap = empty_costmap(8.0, 4.0)
    costmap.static |= box(costmap, 3.9, 4.1, 0.0, 4.0)
    costmap.obstructions[box(costmap, 2.0, 2.5, 0.0, 4.0)] = 1  # crossing it does not help
    with pytest.raises(NoPathFound, match="even across obstructions"):
        plan_relaxed(costmap, Pose2D(1.0, 2.0), (6.0, 2.0), CONFIG)


def test_a_start_the_padded_square_overlaps_is_start_occupied() -> None:
    costmap = empty_costmap(6.0, 4.0)
    costmap.static |= box(costmap, 2.0, 2.5, 0.0, 4.0)
    with pytest.raises(StartOccupied, match=r"\(1\.660, 2\.000\)"):  # 0.6 cm from the wall
        plan_relaxed(costmap, Pose2D(1.66, 2.0, 0.0), (1.0, 2.0), CONFIG)
    with pytest.raises(StartOccupied, match="outside the map"):
        plan_relaxed(costmap, Pose2D(-1.0, 2.0), (1.0, 2.0), CONFIG)


def test_a_goal_heading_is_reached_exactly() -> None:
    costmap = empty_costmap(6.0, 4.0)
    plan = plan_relaxed(costmap, Pose2D(1.0, 2.0, 0.3), (4.0, 2.5), CONFIG, goal_yaw=2.0)
    assert plan.poses[0] == Pose2D(1.0, 2.0, 0.3)
    assert plan.poses[-1] == Pose2D(4.0, 2.5, pytest.approx(2.0))


def test_the_base_faces_where_it_goes_in_open_space() -> None:
    costmap = empty_costmap(10.0, 10.0)
    plan = plan_relaxed(costmap, Pose2D(1.0, 1.0, 0.0), (8.0, 8.0), CONFIG)  # 9.9 m to the north-east
    xy = np.array([(p.x, p.y) for p in plan.poses])
    middle = plan.poses[len(plan.poses) // 2]
    assert abs(wrap_angle(middle.yaw - math.pi / 4)) <= math.radians(22.5) + 1e-6
    assert np.all(np.diff(xy[:, 0]) >= -1e-9)  # no detour
    turns_in_place = sum(1 for a, b in zip(plan.poses, plan.poses[1:], strict=False) if (a.x, a.y) == (b.x, b.y))
    assert turns_in_place == 0  # the turn is spread along the way, where there is room


# --- obstructions stay soft, on the wheel support --------------------------------------------------
def corridor(length: float = 10.0, inner_width: float = 2.0) -> LayeredCostmap:
    costmap = empty_costmap(length, inner_width + 0.2)
    costmap.static |= box(costmap, 0.0, length, 0.0, 0.1) | box(costmap, 0.0, length, 0.1 + inner_width, 10.0)
    return costmap


def test_crossings_are_reported_with_their_ids_and_stretches_in_order() -> None:
    costmap = corridor()
    costmap.obstructions[box(costmap, 6.5, 7.0, 0.0, 3.0)] = 1
    costmap.obstructions[box(costmap, 3.0, 3.5, 0.0, 3.0)] = 2
    start, goal = Pose2D(1.025, 1.125), (9.025, 1.125)
    plan = plan_relaxed(costmap, start, goal, CONFIG)
    assert plan.obstruction_ids == (2, 1)
    first, second = plan.violations
    assert first.obstruction_id == 2 and second.obstruction_id == 1
    assert first.exit_index < second.entry_index
    # The wheel rectangle (0.49 m long) enters a hole half its length before the hole.
    hl = PR2_BASE.support_half_extents[0]
    assert abs(first.entry_xy[0] - (3.0 - hl)) <= RES and abs(first.exit_xy[0] - (3.5 + hl)) <= RES
    assert abs(second.entry_xy[0] - (6.5 - hl)) <= RES and abs(second.exit_xy[0] - (7.0 + hl)) <= RES
    space = space_for(costmap, CONFIG)
    ids = [space.pose_obstruction(p) for p in plan.poses]
    assert set(ids[first.entry_index : first.exit_index + 1]) == {2}
    assert set(ids[: first.entry_index]) == {0}
    assert plan.cost >= 8.0 + 2 * CONFIG.penalty
    # Sound first: around a hole with room to pass, the plan goes round.
    costmap = empty_costmap(8.0, 8.0)
    costmap.obstructions[box(costmap, 3.5, 4.5, 2.5, 5.5)] = 1
    plan = plan_relaxed(costmap, Pose2D(1.0, 4.0), (7.0, 4.0), PlannerConfig(footprint=BARE, penalty=0.01))
    assert plan.is_sound and plan.length_m > 6.5


def test_a_placed_board_is_crossed_along_its_length_by_the_wheels() -> None:
    """A 0.8 m board at 30 degrees across a hole that spans a 3 m wide hall: the wheels
    (0.58 m track) fit on it at a heading along it, and the plan crosses it sound."""
    grid = GridSpec.covering(8.0, 4.0, RES)
    costmap = LayeredCostmap(grid, np.zeros(grid.shape, dtype=bool))
    costmap.scanned[:] = True
    xs, ys = grid.cell_centers()
    yaw = math.radians(30.0)
    u = (xs - 4.0) * math.cos(yaw) + (ys - 2.0) * math.sin(yaw)
    v = -(xs - 4.0) * math.sin(yaw) + (ys - 2.0) * math.cos(yaw)
    costmap.obstructions[np.abs(u) < 0.35] = 1  # a 0.7 m band at 30 degrees, wall to wall
    costmap.traversable[(np.abs(u) < 0.69) & (np.abs(v) < 0.39) & (costmap.obstructions > 0)] = True
    start, goal = Pose2D(1.0, 1.0, 0.0), (7.0, 3.0)
    plan = plan_relaxed(costmap, start, goal, CONFIG)
    assert plan.is_sound
    on_board = [p for p in plan.poses if abs((p.x - 4.0) * math.cos(yaw) + (p.y - 2.0) * math.sin(yaw)) < 0.3]
    assert on_board
    for p in on_board:  # the wheels' rectangle lies on the board: heading within a step of 30 degrees
        assert (
            abs(wrap_angle(p.yaw - yaw)) <= math.radians(22.5) + 1e-6
            or abs(wrap_angle(p.yaw - yaw - math.pi)) <= math.radians(22.5) + 1e-6
        )
    costmap.traversable[:] = False
    assert plan_relaxed(costmap, start, goal, CONFIG).obstruction_ids == (1,)


# --- exactness, budgets, determinism ------------------------------------------------------------
SMALL = Footprint(body=((-0.2, -0.1), (0.2, -0.1), (0.2, 0.1), (-0.2, 0.1)), support_half_extents=(0.12, 0.08))


@pytest.mark.parametrize("seed", range(24))
def test_the_search_is_exact_against_a_brute_force_dijkstra(seed: int) -> None:
    """On random 4 x 4 m maps (walls, obstruction bands, unscanned cells) the planner's cost
    equals a plain Dijkstra over every state of the same lattice: the sound optimum when a
    sound path exists, else the penalised one (so the heuristics are admissible)."""
    rng = np.random.default_rng(seed)
    costmap = random_costmap(rng)
    config = PlannerConfig(
        footprint=SMALL,
        unscanned_is_lethal=bool(seed % 2),
        penalty=[1e4, 3.0, 0.5][seed % 3],
        headings=8 if seed % 4 == 0 else 16,
        goal_tolerance=[0.0, 0.25][seed % 2],
        turn_blend=0.0,
        time_budget_s=30.0,
    )
    free = np.argwhere(~space_for(costmap, config).blocked[0])
    (sr, sc), (gr, gc) = free[rng.choice(len(free), size=2, replace=False)]
    start = Pose2D(*costmap.grid.cell_to_world(sr, sc), float(rng.uniform(-3.0, 3.0)))
    goal = costmap.grid.cell_to_world(gr, gc)
    goal_yaw = float(rng.uniform(-3.0, 3.0)) if seed % 3 == 1 else None
    sound = reference_cost(costmap, start, goal, config, sound_only=True, goal_yaw=goal_yaw)
    best = sound if math.isfinite(sound) else reference_cost(costmap, start, goal, config, False, goal_yaw)
    if not math.isfinite(best):
        with pytest.raises((NoPathFound, GoalOccupied, StartOccupied)):
            plan_relaxed(costmap, start, goal, config, goal_yaw)
        return
    plan = plan_relaxed(costmap, start, goal, config, goal_yaw)
    assert plan.cost == pytest.approx(best, abs=1e-6)
    assert plan.is_sound == math.isfinite(sound)


def test_the_same_inputs_give_the_same_path() -> None:
    costmap = corridor()
    costmap.obstructions[box(costmap, 5.0, 5.5, 0.0, 3.0)] = 7
    plans = [plan_relaxed(costmap, Pose2D(1.0, 1.1, 0.4), (9.0, 1.0), CONFIG) for _ in range(3)]
    assert plans[0].poses == plans[1].poses == plans[2].poses
    assert plans[0].expansions == plans[1].expansions > 0


def test_the_expansion_budget_is_deterministic() -> None:
    costmap = corridor()
    config = PlannerConfig(footprint=BARE, max_expansions=50)
    with pytest.raises(PlanningTimeout, match="expansions"):
        plan_relaxed(costmap, Pose2D(1.0, 1.1), (9.0, 1.1), config)


def test_footprint_cells_are_the_cells_the_square_shares_area_with() -> None:
    grid = GridSpec.covering(2.0, 2.0, 0.1)
    rows, cols = footprint_cells(grid, bare_base().parts()[0], Pose2D(1.0, 1.0, 0.0))
    # 0.668 m centred on a cell corner: 0.334 m each way reaches 4 cells (0.3 + 0.034) each side.
    assert (rows.min(), rows.max(), cols.min(), cols.max()) == (6, 13, 6, 13)
    rows, cols = footprint_cells(grid, bare_base().parts()[0], Pose2D(1.0, 1.0, math.pi / 4))
    assert cols.max() - cols.min() + 1 == 10  # the diagonal (0.945 m) spans 10 cells


def test_the_path_faces_its_travel_direction_except_where_only_another_heading_fits() -> None:
    """A 0.4 m x 1.0 m footprint (long across its heading) goes from a hall into a 0.8 m
    corridor: in the hall it faces where it goes, in the corridor it must go sideways."""
    wide = Footprint(body=((-0.2, -0.5), (0.2, -0.5), (0.2, 0.5), (-0.2, 0.5)), support_half_extents=(0.15, 0.4))
    costmap = empty_costmap(10.0, 4.0)
    costmap.static |= box(costmap, 5.0, 10.0, 0.0, 1.6) | box(costmap, 5.0, 10.0, 2.4, 4.0)  # corridor y 1.6..2.4
    config = PlannerConfig(footprint=wide, time_budget_s=30.0)
    plan = plan_relaxed(costmap, Pose2D(1.0, 0.8, math.pi / 2), (9.0, 2.0), config)
    in_corridor = [p for p in plan.poses if p.x > 5.3]
    assert in_corridor and all(abs(abs(wrap_angle(p.yaw)) - math.pi / 2) < 1e-6 for p in in_corridor)
    xy = np.array([(p.x, p.y) for p in plan.poses])
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))])
    in_hall = [
        i for i, p in enumerate(plan.poses) if 2.2 < p.x < 3.4
    ]  # (turned from the start; turns for the corridor)
    assert in_hall
    for i in in_hall:  # in the hall it faces where it goes (the chord 0.3 m either side)
        a = np.array([np.interp(s[i] - 0.3, s, xy[:, 0]), np.interp(s[i] - 0.3, s, xy[:, 1])])
        b = np.array([np.interp(s[i] + 0.3, s, xy[:, 0]), np.interp(s[i] + 0.3, s, xy[:, 1])])
        travel = math.atan2(b[1] - a[1], b[0] - a[0])
        assert abs(wrap_angle(plan.poses[i].yaw - travel)) < math.radians(10.0), (plan.poses[i], travel)


def test_a_robot_hemmed_in_by_seen_obstacles_plans_out_from_any_pose_it_stands_at() -> None:
    """After a failed grasp the robot stands docked, seen obstacles (the pedestal, the arms'
    leak past the self-filter) touching its outline. plan_path frees the cells under it: at
    the exact pose and at the lattice states the planner starts from (the cell centre at the
    bracketing headings). Freed only at the exact pose, 66 of these 69 poses ended
    start_occupied (generated gen_s1_0010: PlanGraspApproach after a failed grasp)."""
    from bt_envtool.skills.navigation.replanning import plan_path

    for yaw in np.linspace(0.0, math.pi / 2, 23):
        for dx in (0.0, 0.012, 0.024):
            costmap = empty_costmap(6.0, 4.0)
            start = Pose2D(2.0 + dx, 2.0 + dx / 2, float(yaw))
            under = np.zeros_like(costmap.obstacles)
            for part in bare_base(0.0).parts():
                rows, cols = footprint_cells(costmap.grid, part, start)
                under[rows, cols] = True
            # Obstacles all round the body but for a way out towards +x.
            costmap.obstacles |= box(costmap, 1.0, 3.0, 1.0, 3.0) & ~under & ~box(costmap, 2.0, 3.0, 1.4, 2.6)
            plan, _ = plan_path(costmap, start, (5.0, 2.0), CONFIG, None)
            assert plan.is_sound and math.hypot(plan.poses[-1].x - 5.0, plan.poses[-1].y - 2.0) < 1e-6
