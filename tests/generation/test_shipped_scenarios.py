"""The shipped scenarios of issue 12 are fair by the generator's physical checks: each file
loads, and with its intended solution (which board resolves which obstruction, along
which corridor) breaks no rule of :func:`~bt_envtool.generation.fairness.fairness_problems`.

``narrow_door`` breaks exactly one, by design: the loaded robot can turn nowhere on its
way, so the carry check finds no turn spot. Its regrasp is checked instead, with the
same footprints: the board carried backwards to the table, put down on it, the robot
round to its other end and the board carried from there to the hole.
"""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np
import pytest
import shapely
from shapely.geometry import Point

from bt_envtool.generation.carry import CarryScene, Line
from bt_envtool.generation.fairness import REACH_RADIUS, STANCE_CLEARANCE, fairness_problems, standable_headings
from bt_envtool.generation.floor import Floor, component_of, object_polygon
from bt_envtool.generation.footprints import BASE_HALF, BASE_LOCAL, GRASP, BoardAxis, Carry, swept, unit
from bt_envtool.generation.intent import REACHED_GOAL, Intent, Task
from bt_envtool.generation.tools import MIN_OVERHANG, PEDESTAL_HEIGHT, crossing_of
from bt_envtool.scenario import Scenario
from bt_envtool.scenario_loader import load_scenario, resolve_scenario

DAMAGED_BUILDING = dict(room=(0.0, 0.0, 7.0, 8.0), corridor_axis=((7.0, 6.0), (12.0, 6.0)), corridor_clear=1.9)
BRIDGE = (Task("board_a", "hole", 0),)
INTENTS: dict[str, Intent] = {
    "goal_near_wall": Intent(REACHED_GOAL, tasks=BRIDGE, **DAMAGED_BUILDING),  # type: ignore[arg-type]
    "board_near_wall": Intent(REACHED_GOAL, tasks=BRIDGE, **DAMAGED_BUILDING),  # type: ignore[arg-type]
    "spill_then_hole": Intent(
        REACHED_GOAL, tasks=(Task("board_a", "spill", 0), Task("board_b", "hole", 0)), **DAMAGED_BUILDING
    ),  # type: ignore[arg-type]
    "corridor_north": Intent(REACHED_GOAL, (0.0, 0.0, 7.0, 6.0), ((4.0, 6.0), (4.0, 12.0)), 1.9, BRIDGE),
    "narrow_door": Intent(REACHED_GOAL, (0.0, 1.0, 4.5, 3.0), ((4.5, 2.0), (14.5, 2.0)), 1.9, BRIDGE),
}
NO_TURN = "board_a cannot be carried to its hole: no end leads to a turn spot and on to the drop pose"


def _scenario(name: str) -> Scenario:
    return load_scenario(resolve_scenario(name))


@pytest.mark.parametrize("name", sorted(set(INTENTS) - {"narrow_door"}))
def test_the_scenario_is_fair_by_the_physical_checks(name: str) -> None:
    assert fairness_problems(Floor(_scenario(name)), INTENTS[name]) == []


def test_spill_then_hole_is_fair_whichever_board_goes_first() -> None:
    swapped = dataclasses.replace(
        INTENTS["spill_then_hole"], tasks=(Task("board_b", "spill", 0), Task("board_a", "hole", 0))
    )
    floor = Floor(_scenario("spill_then_hole"))
    assert fairness_problems(floor, swapped) == []
    assert [kind for kind, _ in floor.obstructions()] == ["hole", "spill"]  # one of each, spill first on the way


def test_the_scenarios_say_what_they_are() -> None:
    goal = _scenario("goal_near_wall").goal
    assert goal.tolerance == pytest.approx(0.3)
    assert 6.95 - goal.position[1] == pytest.approx(0.55)  # the corridor's north wall face
    near = {o.name: o for o in _scenario("board_near_wall").unknown.objects}["board_a"]
    assert 7.95 - (near.pose[1] + max(near.size[:2]) / 2) == pytest.approx(0.30)
    north = _scenario("corridor_north")
    board = {o.name: o for o in north.unknown.objects}["board_a"]
    assert math.degrees(board.pose[3]) == pytest.approx(45.0)
    assert north.goal.position[1] > 9.0 > north.unknown.holes[0].polygon[0][1]  # beyond the hole, to the north


def test_narrow_door_fails_only_the_turn_check_by_design() -> None:
    assert fairness_problems(Floor(_scenario("narrow_door")), INTENTS["narrow_door"]) == [NO_TURN]


# --- narrow_door: the regrasp ---------------------------------------------------------
TABLE = 0  # the map box that is the table
# The standoff the robot takes for narrow_door's board (1.0 x 0.8 m, top at 0.48 m):
# choose_standoff with the PR2's kinematics gives the nominal 0.38 m (measured 2026-12-15);
# the fairness checks assume the farthest one (STANDOFF) for boards they know nothing of.
NARROW_DOOR_STANDOFF = 0.38
# The base centre's straight moves [m]: backwards (heading west) out of the storeroom, the
# board clear of the door, sideways past the table's south side, back again, then sideways
# until the board lies centred over the table (held above it).
TO_THE_TABLE = ((1.73, 2.0), (6.0, 2.0), (6.0, 1.75), (7.48, 1.75), (7.48, 2.42))
# From the regrasp stance (heading east): sideways off the table, then east to the drop pose.
TO_THE_HOLE = ((5.72, 2.42), (5.72, 1.8), (8.9, 1.8))


def _lines(points: tuple[tuple[float, float], ...], heading: float, end: np.ndarray | None = None) -> list[Line]:
    pts = [np.asarray(p, dtype=float) for p in points] + ([] if end is None else [np.asarray(end, dtype=float)])
    return [Line(a, b, heading) for a, b in itertools.pairwise(pts)]


def test_narrow_door_has_a_table_where_the_robot_can_regrasp_and_carry_the_board_to_the_hole() -> None:
    scenario = _scenario("narrow_door")
    floor = Floor(scenario)
    board = floor.defs["board_a"]
    axis = BoardAxis.of(board, NARROW_DOOR_STANDOFF)
    carry = Carry(axis.length, axis.width, NARROW_DOOR_STANDOFF)
    table_def = scenario.map.boxes[TABLE]
    table = floor.boxes[TABLE]
    # A raised surface the robot knows, of pedestal height, that the board overhangs like a pedestal.
    assert PEDESTAL_HEIGHT[0] <= table_def.size[2] <= PEDESTAL_HEIGHT[1]
    on_table = dataclasses.replace(board, pose=(*table_def.center, table_def.size[2], board.pose[3]))
    assert object_polygon(on_table).buffer(-(MIN_OVERHANG - 1e-3), join_style="mitre").contains(table)
    # Where it lies, the board can be grasped from one end only, facing away from the crossing.
    reach = component_of(floor.free(floor.obstacles()).buffer(-REACH_RADIUS), (scenario.robot.x, scenario.robot.y))
    (first,) = standable_headings(floor, "board_a", reach, NARROW_DOOR_STANDOFF)
    crossing = crossing_of(floor, INTENTS["narrow_door"], ("hole", 0))
    assert abs(math.remainder(first - crossing.heading, 2 * math.pi)) == pytest.approx(math.pi)
    # What the base and the held board may touch: the board is held above the table and pedestals.
    others = [p for name, p in floor.objects.items() if name not in ("board_a", "pedestal")]
    load = shapely.union_all([*floor.walls, *others])
    carrying = CarryScene(base=floor.obstacles(skip_objects={"board_a"}), load=load, area=floor.area)
    assert TO_THE_TABLE[0] == pytest.approx(tuple(axis.stance(first)))
    put_down = TO_THE_TABLE[-1]
    assert put_down == pytest.approx(tuple(carry.drop_base(np.asarray(table_def.center), first)))
    assert all(carrying.move_free(carry, m) for m in _lines(TO_THE_TABLE, first))
    # Put down, the robot backs off and walks round: its other end can be stood at, facing the crossing.
    moved = dataclasses.replace(
        scenario,
        unknown=dataclasses.replace(
            scenario.unknown, objects=tuple(on_table if o.name == "board_a" else o for o in scenario.unknown.objects)
        ),
    )
    after = Floor(moved)
    backed = np.asarray(put_down) - 0.4 * unit(first)
    base_obstacles = after.obstacles().buffer(0.03, join_style="mitre")
    assert not base_obstacles.intersects(swept(BASE_LOCAL, np.asarray(put_down), backed, first))
    free = after.free(after.obstacles())
    turns = free.buffer(-REACH_RADIUS)  # where the bare robot can turn on the spot
    regrasp_approach = BoardAxis.of(on_table, NARROW_DOOR_STANDOFF).stance(
        crossing.heading
    ) - GRASP.approach_distance * unit(crossing.heading)
    assert turns.covers(Point(backed)) and turns.covers(Point(regrasp_approach))
    # Between them it translates at a fixed heading (the passage beside the board is 0.97 m).
    translate = free.buffer(-(BASE_HALF[1] + STANCE_CLEARANCE))
    walk = component_of(translate, tuple(backed))
    assert walk is not None and walk.covers(Point(regrasp_approach))
    second = standable_headings(after, "board_a", component_of(turns, tuple(regrasp_approach)), NARROW_DOOR_STANDOFF)
    assert [abs(math.remainder(h - crossing.heading, 2 * math.pi)) for h in second] == [pytest.approx(0.0)]
    # Grasped again, it is carried to the drop pose at the crossing's heading.
    regrasp = BoardAxis.of(on_table, NARROW_DOOR_STANDOFF).stance(second[0])
    assert TO_THE_HOLE[0] == pytest.approx(tuple(regrasp))
    to_hole = CarryScene(base=after.obstacles(skip_objects={"board_a"}), load=load, area=after.area)
    drop = carry.drop_base(crossing.centre, crossing.heading)
    assert all(to_hole.move_free(carry, m) for m in _lines(TO_THE_HOLE, crossing.heading, drop))


def test_nowhere_on_the_way_is_wide_enough_for_the_loaded_robot_to_turn_about_its_middle() -> None:
    floor = Floor(_scenario("narrow_door"))
    carry = Carry(1.0, 0.8)
    # The free floor, the table included as floor (the held board passes over it): no disc
    # the loaded robot sweeps turning about its middle fits anywhere.
    free = floor.free(shapely.union_all(floor.walls))
    assert free.buffer(-carry.pivot_radius).is_empty
