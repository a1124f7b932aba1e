"""Constraint-relaxed planner on synthetic costmaps (PR2 footprint unless said otherwise)."""

from __future__ import annotations

import importlib.util
import math
import sys
import time
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np
import pytest

from bt_envtool.errors import ErrorCode, GoalOccupied, NoPathFound, PlanningTimeout, StartOccupied
from bt_envtool.geometry import Pose2D
from bt_envtool.robot_model import PR2_BASE
from bt_envtool.skills.map.costmap import LayeredCostmap
from bt_envtool.skills.map.grid import GridSpec
from bt_envtool.skills.navigation.configuration_space import build_config_space
from bt_envtool.skills.navigation.relaxed_planner import PlannerConfig, plan_relaxed

RES = 0.05
PENALTY = 1e4
REPO = Path(__file__).resolve().parents[3]


def _load(name: str, path: Path) -> ModuleType:
    spec = importlib.util.spec_from_file_location(name, path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


baseline = _load("baseline_astar_under_test", REPO / "benchmarks" / "baseline_astar.py")


def empty_costmap(size_x: float, size_y: float, res: float = RES, walls: bool = True) -> LayeredCostmap:
    """All scanned; a one-cell wall round the border when ``walls``."""
    grid = GridSpec.covering(size_x, size_y, res)
    static = np.zeros(grid.shape, dtype=bool)
    if walls:
        static[[0, -1], :] = True
        static[:, [0, -1]] = True
    costmap = LayeredCostmap(grid, static)
    costmap.scanned[:] = True
    return costmap


def box(costmap: LayeredCostmap, x0: float, x1: float, y0: float, y1: float) -> np.ndarray:
    """Cells whose centres lie in ``[x0, x1) x [y0, y1)`` [m]."""
    gx, gy = costmap.grid.cell_centers()
    return (gx >= x0) & (gx < x1) & (gy >= y0) & (gy < y1)


def corridor(length: float = 10.0, inner_width: float = 2.0) -> LayeredCostmap:
    """A corridor along x: walls below y=0.1 and above y=0.1+inner_width [m]."""
    costmap = empty_costmap(length, inner_width + 0.2)
    costmap.static |= box(costmap, 0.0, length, 0.0, 0.1) | box(costmap, 0.0, length, 0.1 + inner_width, 10.0)
    return costmap


def config_ids(costmap: LayeredCostmap, config: PlannerConfig, poses: tuple[Pose2D, ...]) -> list[int]:
    cspace = build_config_space(costmap, config)
    rows, cols, _ = costmap.grid.points_to_cells([(p.x, p.y) for p in poses])
    return cspace.obstruction[rows, cols].tolist()


# --- open space --------------------------------------------------------------------
def test_open_corridor_is_the_straight_line() -> None:
    costmap = corridor()
    start, goal = Pose2D(1.025, 1.125, 0.3), (9.025, 1.125)
    plan = plan_relaxed(costmap, start, goal, PlannerConfig())
    assert plan.is_sound and plan.obstruction_ids == () and plan.violations == ()
    assert plan.length_m == pytest.approx(8.0, abs=1e-9)
    assert plan.cost == pytest.approx(8.0, abs=1e-9)
    assert (plan.poses[0].x, plan.poses[0].y) == (1.025, 1.125)
    assert (plan.poses[-1].x, plan.poses[-1].y) == goal
    assert all(p.yaw == 0.0 for p in plan.poses)


def test_open_diagonal_has_octile_length_and_matches_the_plain_search() -> None:
    costmap = empty_costmap(8.0, 8.0)
    costmap.obstructions[box(costmap, 6.5, 7.5, 0.5, 1.5)] = 3  # off the way
    start, goal = Pose2D(1.025, 1.025), (6.025, 3.025)  # 100 x 40 cells
    config = PlannerConfig()
    plan = plan_relaxed(costmap, start, goal, config)
    octile = RES * (60 + 40 * math.sqrt(2.0))
    assert plan.is_sound
    assert plan.cost == pytest.approx(octile, abs=1e-9)
    assert plan.length_m == pytest.approx(octile, abs=1e-9)
    reference = baseline.plan_baseline(costmap, start, goal, config)
    assert plan.cost == pytest.approx(reference.cost, abs=1e-6)
    # Yaw follows the segments; the last pose keeps the previous one.
    for a, b in zip(plan.poses, plan.poses[1:], strict=False):
        assert a.yaw == pytest.approx(math.atan2(b.y - a.y, b.x - a.x))
    assert plan.poses[-1].yaw == plan.poses[-2].yaw


def test_start_and_goal_in_one_cell() -> None:
    costmap = empty_costmap(4.0, 4.0)
    plan = plan_relaxed(costmap, Pose2D(2.01, 2.01, 1.0), (2.04, 2.02), PlannerConfig())
    assert [(p.x, p.y) for p in plan.poses] == [(2.01, 2.01), (2.04, 2.02)]
    assert plan.cost == 0.0 and plan.is_sound


def test_detour_is_preferred_to_crossing() -> None:
    costmap = empty_costmap(8.0, 8.0)
    hole = box(costmap, 3.5, 4.5, 2.5, 5.5)  # in the straight line, room to pass either side
    costmap.obstructions[hole] = 1
    start, goal = Pose2D(1.0, 4.0), (7.0, 4.0)
    config = PlannerConfig()
    plan = plan_relaxed(costmap, start, goal, config)
    assert plan.is_sound and plan.obstruction_ids == ()
    assert plan.length_m > 6.0 + 0.5  # around the hole, not through it
    assert set(config_ids(costmap, config, plan.poses)) == {0}
    reference = baseline.plan_baseline(costmap, start, goal, config)
    assert plan.cost == pytest.approx(reference.cost, abs=1e-6)
    # Sound first: even a penalty below the detour's extra length does not make it cross.
    cheap = PlannerConfig(penalty=0.01)
    assert plan_relaxed(costmap, start, goal, cheap).is_sound
    assert baseline.plan_baseline(costmap, start, goal, cheap).cost < plan.cost


# --- crossing obstructions ---------------------------------------------------------
def test_blocked_corridor_crosses_exactly_the_hole() -> None:
    costmap = corridor()
    costmap.obstructions[box(costmap, 5.0, 5.5, 0.0, 3.0)] = 7  # spans the corridor
    start, goal = Pose2D(1.025, 1.125), (9.025, 1.125)
    config = PlannerConfig()
    plan = plan_relaxed(costmap, start, goal, config)
    assert not plan.is_sound
    assert plan.obstruction_ids == (7,)
    (v,) = plan.violations
    assert v.obstruction_id == 7
    assert 0 < v.entry_index < v.exit_index < len(plan.poses) - 1
    assert v.entry_xy == (plan.poses[v.entry_index].x, plan.poses[v.entry_index].y)
    assert v.exit_xy == (plan.poses[v.exit_index].x, plan.poses[v.exit_index].y)
    # The support disc first touches the hole one support radius before its edge.
    r = PR2_BASE.support_radius
    assert abs(v.entry_xy[0] - (5.0 - r)) <= RES
    assert abs(v.exit_xy[0] - (5.5 + r)) <= RES
    ids = config_ids(costmap, config, plan.poses)
    assert set(ids[v.entry_index : v.exit_index + 1]) == {7}
    assert set(ids[: v.entry_index]) | set(ids[v.exit_index + 1 :]) == {0}
    # One entry: staying inside the hole costs only length.
    assert plan.cost == pytest.approx(8.0 + PENALTY, abs=1e-6)
    assert plan.length_m == pytest.approx(8.0, abs=1e-9)


def test_two_holes_are_reported_in_crossing_order() -> None:
    costmap = corridor()
    costmap.obstructions[box(costmap, 6.5, 7.0, 0.0, 3.0)] = 1
    costmap.obstructions[box(costmap, 3.0, 3.5, 0.0, 3.0)] = 2
    start, goal = Pose2D(1.025, 1.125), (9.025, 1.125)
    plan = plan_relaxed(costmap, start, goal, PlannerConfig())
    assert plan.obstruction_ids == (2, 1)
    assert [v.obstruction_id for v in plan.violations] == [2, 1]
    first, second = plan.violations
    assert first.exit_index < second.entry_index
    assert first.entry_xy[0] < 3.0 < first.exit_xy[0] and second.entry_xy[0] < 6.5 < second.exit_xy[0]
    assert plan.cost == pytest.approx(8.0 + 2 * PENALTY, abs=1e-6)
    # Going back the other way reverses the order.
    back = plan_relaxed(costmap, Pose2D(9.025, 1.125), (1.025, 1.125), PlannerConfig())
    assert back.obstruction_ids == (1, 2)


def test_traversable_override_makes_the_hole_drivable() -> None:
    costmap = corridor()
    hole = box(costmap, 5.0, 5.5, 0.0, 3.0)
    costmap.obstructions[hole] = 7
    costmap.traversable[hole] = True  # a board lies over it
    plan = plan_relaxed(costmap, Pose2D(1.025, 1.125), (9.025, 1.125), PlannerConfig())
    assert plan.is_sound and plan.cost == pytest.approx(8.0)


def test_small_penalty_trades_against_length() -> None:
    """No sound path: the crossing is chosen by cost, and cost counts entries, not cells."""
    costmap = corridor()
    costmap.obstructions[box(costmap, 5.0, 5.5, 0.0, 3.0)] = 1
    plan = plan_relaxed(costmap, Pose2D(1.025, 1.125), (9.025, 1.125), PlannerConfig(penalty=0.25))
    assert plan.obstruction_ids == (1,)
    assert plan.cost == pytest.approx(8.25, abs=1e-9)


# --- footprint ---------------------------------------------------------------------
@pytest.mark.parametrize(("gap", "passes"), [(0.6, False), (1.1, True)])
def test_gap_must_fit_the_body_disc(gap: float, passes: bool) -> None:
    costmap = empty_costmap(8.0, 8.0)
    wall = box(costmap, 3.9, 4.1, 0.0, 8.0) & ~box(costmap, 0.0, 8.0, 4.0 - gap / 2, 4.0 + gap / 2)
    costmap.static |= wall
    start, goal = Pose2D(1.5, 4.0), (6.5, 4.0)
    if passes:
        plan = plan_relaxed(costmap, start, goal, PlannerConfig())
        assert plan.is_sound
        assert any(abs(p.x - 4.0) < RES for p in plan.poses)
        # Every pose keeps the body disc off the walls (distance to each lethal cell's square).
        lethal_xy = np.stack(costmap.grid.cell_centers(), axis=-1)[costmap.lethal()]
        for p in plan.poses:
            gap_xy = np.maximum(np.abs(lethal_xy - (p.x, p.y)) - RES / 2, 0.0)
            assert np.hypot(gap_xy[:, 0], gap_xy[:, 1]).min() >= PR2_BASE.body_radius
    else:
        with pytest.raises(NoPathFound):
            plan_relaxed(costmap, start, goal, PlannerConfig())


def test_carrying_widens_the_body() -> None:
    costmap = empty_costmap(8.0, 8.0)
    costmap.static |= box(costmap, 3.9, 4.1, 0.0, 8.0) & ~box(costmap, 0.0, 8.0, 3.45, 4.55)  # 1.1 m gap
    start, goal = Pose2D(1.5, 4.0), (6.5, 4.0)
    assert plan_relaxed(costmap, start, goal, PlannerConfig()).is_sound
    with pytest.raises(NoPathFound):
        plan_relaxed(costmap, start, goal, PlannerConfig(body_radius=0.8))


def test_unscanned_space_is_lethal_only_when_asked() -> None:
    costmap = empty_costmap(8.0, 4.0)
    costmap.scanned[:] = False
    costmap.scanned[box(costmap, 0.0, 5.0, 0.0, 4.0)] = True  # x > 5 m never seen
    start, goal = Pose2D(1.0, 2.0), (7.0, 2.0)
    with pytest.raises(GoalOccupied):
        plan_relaxed(costmap, start, goal, PlannerConfig(unscanned_is_lethal=True))
    plan = plan_relaxed(costmap, start, goal, PlannerConfig(unscanned_is_lethal=False))
    assert plan.is_sound and plan.length_m == pytest.approx(6.0, abs=0.05)
    # A goal inside the seen part: the body stays clear of the unseen boundary.
    plan = plan_relaxed(costmap, start, (4.4, 2.0), PlannerConfig(unscanned_is_lethal=True))
    assert max(p.x for p in plan.poses) <= 5.0 - PR2_BASE.body_radius


def test_goal_tolerance_reaches_a_goal_next_to_a_wall() -> None:
    costmap = empty_costmap(6.0, 6.0)
    costmap.static |= box(costmap, 4.0, 6.0, 0.0, 6.0)
    goal = (4.1, 3.0)  # inside the wall
    with pytest.raises(GoalOccupied):
        plan_relaxed(costmap, Pose2D(1.0, 3.0), goal, PlannerConfig())
    plan = plan_relaxed(costmap, Pose2D(1.0, 3.0), goal, PlannerConfig(goal_tolerance=0.7))
    last = plan.poses[-1]
    assert math.hypot(last.x - goal[0], last.y - goal[1]) <= 0.7
    assert last.x <= 4.0 - PR2_BASE.body_radius


def test_no_cutting_past_a_lethal_corner() -> None:
    """A one-cell diagonal wall: 8-connected labelling joins its sides, the moves do not."""
    costmap = empty_costmap(2.0, 2.0, res=0.1, walls=False)
    n = costmap.grid.width
    rows = np.arange(n)
    costmap.static[rows, n - 1 - rows] = True
    point = PlannerConfig(body_radius=0.0, support_radius=0.0)
    start, goal = Pose2D(0.25, 0.25), (1.75, 1.75)
    with pytest.raises(NoPathFound):
        plan_relaxed(costmap, start, goal, point)
    # A hole in the wall: crossing it is the only way.
    costmap.static[10, 9] = False
    costmap.obstructions[10, 9] = 5
    plan = plan_relaxed(costmap, start, goal, point)
    assert plan.obstruction_ids == (5,)
    assert plan.cost == pytest.approx(baseline.plan_baseline(costmap, start, goal, point).cost, abs=1e-6)


# --- errors ------------------------------------------------------------------------
def test_start_outside_the_map() -> None:
    costmap = empty_costmap(4.0, 4.0)
    with pytest.raises(StartOccupied, match=r"\(-1\.000, 2\.000\)") as err:
        plan_relaxed(costmap, Pose2D(-1.0, 2.0), (2.0, 2.0), PlannerConfig())
    assert err.value.details["x"] == -1.0 and err.value.details["y"] == 2.0
    assert err.value.code == ErrorCode.START_OCCUPIED


def test_start_in_a_wall() -> None:
    costmap = empty_costmap(6.0, 6.0)
    costmap.static |= box(costmap, 2.0, 2.5, 0.0, 6.0)
    with pytest.raises(StartOccupied, match=r"\(2\.200, 3\.000\)"):
        plan_relaxed(costmap, Pose2D(2.2, 3.0), (5.0, 3.0), PlannerConfig())
    with pytest.raises(StartOccupied, match=r"\(2\.700, 3\.000\)"):  # the body would touch it
        plan_relaxed(costmap, Pose2D(2.7, 3.0), (5.0, 3.0), PlannerConfig())


def test_the_body_may_not_reach_past_the_map_edge() -> None:
    costmap = empty_costmap(4.0, 4.0, walls=False)
    for unscanned_is_lethal in (True, False):
        with pytest.raises(StartOccupied, match=r"\(0\.300, 2\.000\)"):
            plan_relaxed(costmap, Pose2D(0.3, 2.0), (2.0, 2.0), PlannerConfig(unscanned_is_lethal=unscanned_is_lethal))


def test_goal_outside_the_map_or_in_a_wall() -> None:
    costmap = empty_costmap(6.0, 6.0)
    costmap.static |= box(costmap, 4.0, 4.5, 0.0, 6.0)
    with pytest.raises(GoalOccupied, match=r"\(7\.500, 1\.000\)") as err:
        plan_relaxed(costmap, Pose2D(1.0, 3.0), (7.5, 1.0), PlannerConfig())
    assert err.value.details["x"] == 7.5
    with pytest.raises(GoalOccupied, match=r"\(4\.200, 3\.000\)"):
        plan_relaxed(costmap, Pose2D(1.0, 3.0), (4.2, 3.0), PlannerConfig())


def test_walled_off_goal_is_no_path() -> None:
    costmap = empty_costmap(8.0, 4.0)
    costmap.static |= box(costmap, 3.9, 4.1, 0.0, 4.0)
    costmap.obstructions[box(costmap, 2.0, 2.5, 0.0, 4.0)] = 1  # crossing it does not help
    with pytest.raises(NoPathFound, match="even across obstructions"):
        plan_relaxed(costmap, Pose2D(1.0, 2.0), (6.0, 2.0), PlannerConfig())


def test_tiny_budget_times_out_quickly() -> None:
    costmap = empty_costmap(50.0, 50.0)  # 1000 x 1000 cells
    t0 = time.perf_counter()
    with pytest.raises(PlanningTimeout):
        plan_relaxed(costmap, Pose2D(1.0, 1.0), (49.0, 49.0), PlannerConfig(time_budget_s=1e-4))
    assert time.perf_counter() - t0 < 2.0


def test_budget_is_checked_inside_the_search() -> None:
    """A serpentine the octile heuristic cannot see through: layers are quick, search is not."""
    costmap = empty_costmap(40.0, 40.0, res=0.05, walls=True)  # 800 x 800 cells
    for i, x in enumerate(np.arange(1.0, 39.0, 1.0)):
        gap = box(costmap, x, x + 0.05, 38.0, 40.0) if i % 2 == 0 else box(costmap, x, x + 0.05, 0.0, 2.0)
        costmap.static |= box(costmap, x, x + 0.05, 0.0, 40.0) & ~gap
    t0 = time.perf_counter()
    build_config_space(costmap, PlannerConfig(body_radius=0.1, support_radius=0.1))
    layers_s = time.perf_counter() - t0  # the full search takes over 1 s; leave layers ample time
    config = PlannerConfig(body_radius=0.1, support_radius=0.1, time_budget_s=min(max(0.2, 10 * layers_s), 0.5))
    t0 = time.perf_counter()
    with pytest.raises(PlanningTimeout, match="searching"):
        plan_relaxed(costmap, Pose2D(0.5, 0.5), (39.5, 0.5), config)
    assert time.perf_counter() - t0 < config.time_budget_s + 1.0


def test_config_validation() -> None:
    bads: list[dict[str, Any]] = [
        {"penalty": -1.0},
        {"body_radius": -0.1},
        {"support_radius": -0.1},
        {"time_budget_s": -1.0},
        {"goal_tolerance": -0.5},
        {"penalty": math.nan},
    ]
    for bad in bads:
        with pytest.raises(ValueError, match=next(iter(bad))):
            PlannerConfig(**bad)


# --- agreement with the baseline ---------------------------------------------------
def random_costmap(rng: np.random.Generator) -> LayeredCostmap:
    """40 x 40 cells of 0.1 m: random wall blocks, random obstructions (ids 1..3, some
    of them bands across the map) and a few unscanned cells."""
    costmap = empty_costmap(4.0, 4.0, res=0.1)
    for _ in range(rng.integers(3, 9)):
        r, c = rng.integers(0, 40, size=2)
        h, w = rng.integers(1, 12, size=2)
        costmap.static[r : r + h, c : c + w] = True
    for k in range(1, rng.integers(2, 5)):
        r, c = rng.integers(0, 40, size=2)
        h, w = rng.integers(1, 15, size=2)
        if rng.random() < 0.5:  # a band across the map, which splits it
            h, w, r, c = (h // 2 + 1, 40, r, 0) if rng.random() < 0.5 else (40, w // 2 + 1, 0, c)
        costmap.obstructions[r : r + h, c : c + w] = k
    costmap.scanned[:] = rng.random(costmap.grid.shape) > 0.01
    return costmap


@pytest.mark.parametrize("seed", range(60))
def test_equals_the_baseline_on_random_maps(seed: int) -> None:
    rng = np.random.default_rng(seed)
    costmap = random_costmap(rng)
    config = PlannerConfig(
        body_radius=0.15, support_radius=0.1, unscanned_is_lethal=bool(seed % 2), penalty=[1e4, 3.0, 0.5][seed % 3]
    )
    free = np.argwhere(~build_config_space(costmap, config).blocked)
    assert len(free) >= 2
    (sr, sc), (gr, gc) = free[rng.choice(len(free), size=2, replace=False)]
    start = Pose2D(*costmap.grid.cell_to_world(sr, sc))
    goal = costmap.grid.cell_to_world(gr, gc)
    reference = baseline.plan_baseline(costmap, start, goal, config)
    if reference is None:
        with pytest.raises(NoPathFound):
            plan_relaxed(costmap, start, goal, config)
        return
    plan = plan_relaxed(costmap, start, goal, config)
    ids = build_config_space(costmap, config).obstruction
    reference_sound = all(ids[cell] == 0 for cell in reference.cells)
    if plan.is_sound and not reference_sound:
        # Sound first: only a penalty smaller than the detour lets the baseline cut across.
        assert config.penalty < 1e4
        assert plan.cost >= reference.cost - 1e-6
    else:
        assert plan.cost == pytest.approx(reference.cost, abs=1e-6)
        assert plan.is_sound == reference_sound


def test_equals_the_baseline_on_the_benchmark_maps() -> None:
    planner_bench = _load("planner_bench_under_test", REPO / "benchmarks" / "planner.py")
    for blocked in (False, True):
        costmap, start, goal = planner_bench.building_map(10.0, blocked)
        config = PlannerConfig()
        plan = plan_relaxed(costmap, start, goal, config)
        reference = baseline.plan_baseline(costmap, start, goal, config)
        assert plan.cost == pytest.approx(reference.cost, abs=1e-6)
        assert plan.is_sound is not blocked


def test_a_board_the_wheels_fit_on_is_crossable_with_the_wheel_rectangle_not_the_disc():
    """A 0.72 m board bridging a hole across a 2 m corridor, laid 1 degree off the corridor
    axis: the wheels (0.58 m track) fit on it with 7 cm to spare on each side, the
    rotation-invariant support disc (0.71 m across) does not."""
    grid = GridSpec.covering(6.0, 2.0, 0.05)
    cm = LayeredCostmap(grid, np.zeros(grid.shape, dtype=bool))
    cm.scanned[:] = True
    xs, ys = grid.cell_centers()
    cm.obstructions[(xs > 2.75) & (xs < 3.25)] = 1  # the hole spans the full width
    yaw = math.radians(1.0)
    u = (xs - 3.0) * math.cos(yaw) + (ys - 1.0) * math.sin(yaw)
    v = -(xs - 3.0) * math.sin(yaw) + (ys - 1.0) * math.cos(yaw)
    cm.traversable[(np.abs(u) < 0.49) & (np.abs(v) < 0.35)] = True  # the board, shrunk 1 cm
    start, goal = Pose2D(0.8, 1.0, 0.0), (5.2, 1.0)
    rect = PlannerConfig(body_radius=0.3, support_half_extents=PR2_BASE.support_half_extents)
    assert plan_relaxed(cm, start, goal, rect).is_sound
    disc = PlannerConfig(body_radius=0.3)
    assert not plan_relaxed(cm, start, goal, disc).is_sound


def test_away_from_placed_objects_the_support_stays_the_rotation_invariant_disc():
    """A 0.65 m strip beside a hole: wide enough for the wheels at the right heading, not
    for the disc; the base may be turned any way there, so the plan must not squeeze by."""
    grid = GridSpec.covering(6.0, 2.0, 0.05)
    cm = LayeredCostmap(grid, np.zeros(grid.shape, dtype=bool))
    cm.scanned[:] = True
    xs, ys = grid.cell_centers()
    cm.obstructions[(xs > 2.75) & (xs < 3.25) & (ys < 1.36)] = 1
    config = PlannerConfig(body_radius=0.3, support_half_extents=PR2_BASE.support_half_extents)
    plan = plan_relaxed(cm, Pose2D(0.8, 1.0, 0.0), (5.2, 1.0), config)
    assert plan.obstruction_ids == (1,)
