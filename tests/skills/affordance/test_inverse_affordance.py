"""Inverse affordance mapping: obstruction + crossing -> what object resolves it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bt_envtool.geometry import Pose2D
from bt_envtool.robot_model import PR2_BASE
from bt_envtool.skills.affordance.inverse_affordance import (
    OBSTRUCTION_RULES,
    AffordanceConfig,
    ObstructionInfo,
    inverse_affordance_query,
)
from bt_envtool.skills.map.costmap import LayeredCostmap
from bt_envtool.skills.map.grid import GridSpec
from bt_envtool.skills.navigation.relaxed_planner import PlannerConfig, Violation, plan_relaxed

HOLE = ObstructionInfo(1, "hole", ((9.0, 5.0), (9.5, 5.0), (9.5, 7.0), (9.0, 7.0)))
LANE = PR2_BASE.wheel_track + 2 * 0.05  # 0.6812 m


def crossing(obstruction_id: int, entry: tuple[float, float], exit_: tuple[float, float]) -> Violation:
    return Violation(obstruction_id, 10, 30, entry, exit_)


def test_hole_crossed_square_on() -> None:
    q = inverse_affordance_query(HOLE, crossing(1, (8.65, 6.1), (9.85, 6.1)))
    assert q.kind == "hole" and q.obstruction_id == 1
    assert q.crossing_length == pytest.approx(0.5)
    assert q.min_length == pytest.approx(0.8)
    assert q.min_width == pytest.approx(0.6812) and q.min_width == pytest.approx(LANE)
    assert q.require_flat_top
    assert (q.crossing_pose.x, q.crossing_pose.y, q.crossing_pose.yaw) == pytest.approx((9.25, 6.1, 0.0))
    assert (q.max_thickness, q.max_length, q.max_width, q.max_mass) == (0.06, 1.6, 1.1, 8.0)
    assert q.satisfiable() == (True, "ok")


def test_hole_crossed_the_other_way() -> None:
    q = inverse_affordance_query(HOLE, crossing(1, (9.85, 5.6), (8.65, 5.6)))
    assert q.crossing_length == pytest.approx(0.5)
    assert (q.crossing_pose.x, q.crossing_pose.y) == pytest.approx((9.25, 5.6))
    assert abs(q.crossing_pose.yaw) == pytest.approx(math.pi)


def test_spill_needs_cover_not_bearing() -> None:
    spill = ObstructionInfo(4, "spill", ((2.0, 1.0), (2.8, 1.0), (2.8, 1.6), (2.0, 1.6)))
    q = inverse_affordance_query(spill, crossing(4, (2.4, 0.6), (2.4, 2.0)))
    assert q.crossing_length == pytest.approx(0.6)
    assert q.min_length == pytest.approx(0.7)  # 5 cm each side
    assert q.min_width == pytest.approx(LANE)
    assert not q.require_flat_top
    assert (q.crossing_pose.x, q.crossing_pose.y, q.crossing_pose.yaw) == pytest.approx((2.4, 1.3, math.pi / 2))


def test_diagonal_crossing_spans_the_whole_wheel_lane() -> None:
    """At 45 deg each wheel meets the hole's edge at a different place along the crossing:
    chord 0.5 sqrt(2) plus the lane width (tan 45 deg = 1)."""
    q = inverse_affordance_query(HOLE, crossing(1, (8.5, 5.5), (10.0, 7.0)))
    assert q.crossing_length == pytest.approx(0.5 * math.sqrt(2.0) + LANE)
    assert (q.crossing_pose.x, q.crossing_pose.y) == pytest.approx((9.25, 6.25))
    assert q.crossing_pose.yaw == pytest.approx(math.pi / 4)
    ok, why = q.satisfiable()
    assert not ok and why == "required length 1.69 m > carriable 1.60 m"


def test_diagonal_crossing_of_a_square_hole() -> None:
    """Through a square's corners the diagonal is the longest span anywhere in the lane."""
    square = ObstructionInfo(2, "hole", ((4.5, 4.5), (5.5, 4.5), (5.5, 5.5), (4.5, 5.5)))
    q = inverse_affordance_query(square, crossing(2, (4.0, 4.0), (6.0, 6.0)))
    assert q.crossing_length == pytest.approx(math.sqrt(2.0))
    assert (q.crossing_pose.x, q.crossing_pose.y) == pytest.approx((5.0, 5.0))


def test_non_convex_polygon_uses_the_overall_extent() -> None:
    # A U-shaped hole crossed through both arms: the object must span both.
    u_hole = ObstructionInfo(
        3, "hole", ((0.0, 0.0), (1.0, 0.0), (1.0, 2.0), (0.7, 2.0), (0.7, 0.3), (0.3, 0.3), (0.3, 2.0), (0.0, 2.0))
    )
    q = inverse_affordance_query(u_hole, crossing(3, (-0.5, 1.2), (1.5, 1.2)))
    assert q.crossing_length == pytest.approx(1.0)
    assert q.crossing_pose.x == pytest.approx(0.5)


def test_accepts_gives_the_reason() -> None:
    q = inverse_affordance_query(HOLE, crossing(1, (8.65, 6.1), (9.85, 6.1)))
    assert q.accepts(1.0, 0.8, 0.02) == (True, "ok")
    assert q.accepts(0.8, LANE, 0.06) == (True, "ok")  # limits are inclusive
    assert q.accepts(0.5, 0.8, 0.02) == (False, "length 0.50 m < required 0.80 m")
    assert q.accepts(1.0, 0.6, 0.02) == (False, "width 0.60 m < required 0.68 m")
    assert q.accepts(1.0, 0.8, 0.10, mass_estimate=5.0) == (False, "thickness 0.100 m > grippable 0.060 m")
    assert q.accepts(2.0, 0.8, 0.02) == (False, "length 2.00 m > carriable 1.60 m")
    assert q.accepts(1.0, 1.2, 0.02) == (False, "width 1.20 m > carriable 1.10 m")
    assert q.accepts(1.0, 0.8, 0.02, mass_estimate=9.5) == (False, "mass 9.5 kg > liftable 8.0 kg")
    ok, why = q.accepts(0.5, 0.6, 0.02)
    assert not ok and why == "length 0.50 m < required 0.80 m; width 0.60 m < required 0.68 m"


def test_mass_is_estimated_from_volume() -> None:
    q = inverse_affordance_query(HOLE, crossing(1, (8.65, 6.1), (9.85, 6.1)))
    assert q.estimate_mass(1.0, 1.0, 0.05) == pytest.approx(6.0)  # 0.05 m^3 at 120 kg/m^3
    assert q.accepts(1.5, 1.0, 0.06)[0] is False  # 10.8 kg
    assert q.accepts(1.5, 1.0, 0.06)[1] == "mass 10.8 kg > liftable 8.0 kg"
    assert q.accepts(1.2, 0.9, 0.06)[0] is True  # 7.8 kg


def test_config_margins_change_the_requirements() -> None:
    config = AffordanceConfig(bearing_margin=0.25, width_margin=0.1)
    q = inverse_affordance_query(HOLE, crossing(1, (8.65, 6.1), (9.85, 6.1)), config)
    assert q.min_length == pytest.approx(1.0)
    assert q.min_width == pytest.approx(PR2_BASE.wheel_track + 0.2)
    with pytest.raises(ValueError, match="bearing_margin"):
        AffordanceConfig(bearing_margin=-0.1)
    with pytest.raises(ValueError, match="max_mass"):
        AffordanceConfig(max_mass=0.0)


def test_rules_table_has_the_known_kinds() -> None:
    assert set(OBSTRUCTION_RULES) == {"hole", "spill"}
    with pytest.raises(ValueError, match="'ramp'"):
        inverse_affordance_query(ObstructionInfo(1, "ramp", HOLE.polygon), crossing(1, (8.65, 6.1), (9.85, 6.1)))


@pytest.mark.parametrize(
    ("polygon", "problem"),
    [
        ((), "0 distinct points"),
        (((1.0, 1.0), (2.0, 1.0)), "2 distinct points"),
        (((1.0, 1.0), (2.0, 1.0), (1.0, 1.0), (2.0, 1.0)), "2 distinct points"),
        (((0.0, 0.0), (1.0, 1.0), (2.0, 2.0)), "zero area"),
    ],
)
def test_degenerate_polygon_is_refused(polygon: tuple[tuple[float, float], ...], problem: str) -> None:
    with pytest.raises(ValueError, match=problem):
        inverse_affordance_query(ObstructionInfo(1, "hole", polygon), crossing(1, (0.0, 0.5), (3.0, 0.5)))


def test_inconsistent_crossings_are_refused() -> None:
    with pytest.raises(ValueError, match="violation of obstruction 2"):
        inverse_affordance_query(HOLE, crossing(2, (8.65, 6.1), (9.85, 6.1)))
    with pytest.raises(ValueError, match="coincide"):
        inverse_affordance_query(HOLE, crossing(1, (9.2, 6.1), (9.2, 6.1)))
    with pytest.raises(ValueError, match="misses"):
        inverse_affordance_query(HOLE, crossing(1, (8.0, 9.0), (11.0, 9.0)))


def test_query_from_a_planned_crossing() -> None:
    """End to end: the relaxed plan's violation yields a board that bridges the hole."""
    grid = GridSpec.covering(12.0, 3.0, 0.05)
    static = np.zeros(grid.shape, dtype=bool)
    static[[0, -1], :] = True
    static[:, [0, -1]] = True
    costmap = LayeredCostmap(grid, static)
    costmap.scanned[:] = True
    gx, _ = grid.cell_centers()
    costmap.obstructions[(gx >= 9.0) & (gx < 9.5)] = 1
    plan = plan_relaxed(costmap, Pose2D(1.025, 1.525), (11.025, 1.525), PlannerConfig())
    (v,) = plan.violations
    hole = ObstructionInfo(1, "hole", ((9.0, 0.0), (9.5, 0.0), (9.5, 3.0), (9.0, 3.0)))
    q = inverse_affordance_query(hole, v)
    assert q.crossing_length == pytest.approx(0.5)
    assert q.min_length == pytest.approx(0.8)
    assert (q.crossing_pose.x, q.crossing_pose.y, q.crossing_pose.yaw) == pytest.approx((9.25, 1.525, 0.0))
    assert q.accepts(1.0, 0.7, 0.03) == (True, "ok")


def test_a_path_that_only_grazes_the_obstruction_is_measured_along_the_path() -> None:
    """gen_s1_0031: one configuration inside (the wheel support over a spill's uncovered
    edge), entry and exit coincide; the run ended in error. The direction is the path's
    on either side of it."""
    from bt_envtool.skills.affordance.inverse_affordance import with_direction

    graze = Violation(1, 2, 2, (9.05, 6.1), (9.05, 6.1))
    with pytest.raises(ValueError, match="coincide"):
        inverse_affordance_query(HOLE, graze)
    poses = [Pose2D(8.85 + 0.1 * i, 6.1, 0.0) for i in range(5)]  # eastwards along y = 6.1
    q = inverse_affordance_query(HOLE, with_direction(graze, poses))
    assert q.crossing_pose.yaw == pytest.approx(0.0) and q.crossing_length == pytest.approx(0.5)
    spinning = [Pose2D(9.05, 6.1, 0.0), Pose2D(9.05, 6.1, math.pi / 2), Pose2D(9.05, 6.1, math.pi / 2)]
    q = inverse_affordance_query(HOLE, with_direction(Violation(1, 1, 1, (9.05, 6.1), (9.05, 6.1)), spinning))
    assert q.crossing_pose.yaw == pytest.approx(math.pi / 2)  # turning there: along its heading
    crossing_ = crossing(1, (8.65, 6.1), (9.85, 6.1))
    assert with_direction(crossing_, poses) is crossing_
