"""The regrasp search (skills/navigation/regrasp_search.py) on synthetic maps: a corridor
too narrow to turn the load in, with and without a table beside it."""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import replace

import numpy as np
import pytest

from bt_envtool.errors import NoPathFound
from bt_envtool.geometry import Pose2D, rectangle_corners
from bt_envtool.skills.manipulation.grasp_geometry import BoxEstimate
from bt_envtool.skills.manipulation.grasp_stance import stance_options
from bt_envtool.skills.map.costmap import LayeredCostmap
from bt_envtool.skills.map.footprint import loaded_base
from bt_envtool.skills.map.grid import GridSpec
from bt_envtool.skills.map.static_map import rasterise_convex
from bt_envtool.skills.navigation.carry_planning import load_polygon, loaded_outline, plan_carry_route
from bt_envtool.skills.navigation.regrasp_search import (
    RegraspSearch,
    RegraspStance,
    Support,
    describe_rejections,
    find_regrasp,
    put_down_places,
    put_down_pose,
)
from bt_envtool.skills.navigation.relaxed_planner import PlannerConfig

RES = 0.05
AHEAD = 0.88  # the stance's object_ahead for a 1.0 m board (0.38 + 0.5)
FOOT = loaded_base(load_polygon(1.0, 0.8, AHEAD), margin=0.04)
PLANNER = PlannerConfig(unscanned_is_lethal=False, time_budget_s=60.0)
HOLE = (10.0, 10.5)  # x extent of the hole across the corridor
CROSSING = Pose2D(10.25, 2.0, 0.0)  # crossed heading east
TABLE = (6.6, 2.42)


def _corridor(table: bool) -> LayeredCostmap:
    """A 1.9 m corridor (y 1..3, walls 0.1 m thick) from x 0 to 14.5, a hole across it at
    x 10..10.5 (an obstruction), and optionally a 0.4 m table against its north wall."""
    grid = GridSpec.covering(14.5, 4.0, RES)
    static = np.zeros(grid.shape, dtype=bool)
    for (x0, y0), (x1, y1) in [((0, 1), (14.5, 1)), ((0, 3), (14.5, 3)), ((0, 1), (0, 3)), ((14.5, 1), (14.5, 3))]:
        yaw = math.atan2(y1 - y0, x1 - x0)
        rasterise_convex(
            static,
            grid,
            rectangle_corners(((x0 + x1) / 2, (y0 + y1) / 2), (math.hypot(x1 - x0, y1 - y0) + 0.1, 0.1), yaw),
        )
    if table:
        rasterise_convex(static, grid, rectangle_corners(TABLE, (0.4, 0.4), 0.0))
    cm = LayeredCostmap(grid, static)
    cm.scanned[:] = True
    xs, ys = grid.cell_centers()
    cm.obstructions[(xs > HOLE[0]) & (xs < HOLE[1]) & (ys > 1) & (ys < 3)] = 1
    return cm


def _stances(costmap: LayeredCostmap, object_pose: Pose2D) -> list[RegraspStance]:
    box = BoxEstimate((object_pose.x, object_pose.y), object_pose.yaw, 1.0, 0.8, 0.03, 0.48)
    return [RegraspStance(s.base_pose, s.approach_pose, s.object_ahead) for s in stance_options(costmap, box)]


def _drop_for(ahead: float) -> Pose2D:
    return put_down_pose(CROSSING, ahead)


SEARCH = RegraspSearch(FOOT, (1.0, 0.8), AHEAD, _drop_for, PLANNER)
# The robot holds the board west of it, facing west, in the corridor east of the table.
START = Pose2D(8.5, 2.0, math.pi)


def test_the_loaded_robot_facing_away_from_the_crossing_has_no_carry_route() -> None:
    with pytest.raises(NoPathFound):
        plan_carry_route(_corridor(table=True), START, _drop_for(AHEAD), FOOT, PLANNER)


def test_a_table_beside_the_corridor_is_where_it_regrasps() -> None:
    cm = _corridor(table=True)
    supports = [Support(TABLE, (0.4, 0.4), 0.0, 0.45)]
    plan = find_regrasp(cm, START, supports, _stances, SEARCH)
    assert plan is not None
    # Put down over the table, pointing west (the way it is held: it cannot turn).
    assert (plan.object_pose.x, plan.object_pose.y) == pytest.approx(TABLE)
    assert abs(abs(plan.object_pose.yaw) - math.pi) < 1e-6
    assert plan.put_down.poses[-1] == put_down_pose(plan.object_pose, AHEAD)
    # Grasped again from its west end, facing the crossing; the carry on ends at the drop pose.
    assert abs(plan.stance.base_pose.yaw) < 1e-6
    assert plan.stance.base_pose.x < TABLE[0]
    assert plan.carry.poses[-1] == _drop_for(plan.stance.object_ahead)
    assert all(p.x < HOLE[0] for p in plan.carry.poses)
    assert plan.walk_m > 1.0  # round the board, beside the table
    assert plan.length_m == pytest.approx(plan.put_down.length_m + plan.walk_m + plan.carry.length_m)


def test_without_a_table_there_is_no_regrasp() -> None:
    cm = _corridor(table=False)
    assert find_regrasp(cm, START, [], _stances, SEARCH) is None
    # A support in the middle of the corridor leaves no way round the board lying on it.
    middle = Support((6.6, 2.0), (0.4, 0.4), 0.0, 0.45)
    rasterise_convex(cm.static, cm.grid, middle.corners())
    assert find_regrasp(cm, START, [middle], _stances, SEARCH) is None


def test_against_a_wall_the_object_goes_down_off_the_supports_middle_where_the_elbows_fit() -> None:
    # The elbows stand 0.74 m out beside a 0.8 m board: held square to the corridor over
    # the table (0.2 m from the wall), the arm on the wall's side would be in the wall.
    arms = np.array([[-0.18, 0.3], [-0.18, -0.3], [0.35, 0.74], [0.35, -0.74]])
    foot = loaded_base(loaded_outline(load_polygon(1.0, 0.8, AHEAD), arms), margin=0.04)
    cm = _corridor(table=False)
    table = Support((6.6, 2.32), (0.4, 0.4), 0.0, 0.45)
    rasterise_convex(cm.static, cm.grid, table.corners())
    search = replace(SEARCH, footprint=foot)
    places = {round(math.degrees(ps[0].yaw)) % 360: ps for ps, _ in put_down_places(cm, table, search)}
    assert 180 not in places
    turned = places[170]  # turned 10 degrees, the wall-side elbow swings off the wall
    assert turned and all(p.y < 2.32 for p in turned)  # off the middle, away from the wall
    assert all(abs(p.y - 2.32) <= 0.15 + 1e-9 and abs(p.x - 6.6) <= 0.15 + 1e-9 for p in turned)  # centre on it


def test_a_failed_put_down_place_is_followed_by_others_apart_from_it_and_the_tally_says_why() -> None:
    # A support in the middle of the corridor: the board on it leaves no way round to its other end.
    cm = _corridor(table=False)
    middle = Support((6.6, 2.0), (0.4, 0.4), 0.0, 0.45)
    rasterise_convex(cm.static, cm.grid, middle.corners())
    tally: Counter[str] = Counter()
    assert find_regrasp(cm, START, [middle], _stances, SEARCH, tally) is None
    docked_headings = SEARCH.yaws - tally["no_fit"] - tally["no_stance"]
    assert docked_headings > 0
    tried = tally["no_carry_on"] + tally["no_carry_there"] + tally["no_walk"]
    assert tried == SEARCH.tries_per_heading * docked_headings  # more than the first place per heading
    assert "places with no carry on from the other end" in describe_rejections(tally)
    # One try per heading is the old search's budget: a third of the places.
    one: Counter[str] = Counter()
    assert find_regrasp(cm, START, [middle], _stances, replace(SEARCH, tries_per_heading=1), one) is None
    assert sum(one[k] for k in ("no_carry_on", "no_carry_there", "no_walk")) == docked_headings
