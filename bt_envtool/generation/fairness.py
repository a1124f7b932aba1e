"""Is a generated building fair? Judged with the robot's physical size, not a planner's.

:func:`fairness_problems` reads a :class:`~bt_envtool.scenario.Scenario` (what the file
says) and its :class:`~bt_envtool.generation.intent.Intent` (the manifest's layout and
intended solution) and returns every rule it breaks, one sentence each (empty: fair):

* placement: objects inside the floor, off walls, boxes, holes, spills and each other
  (a board may rest on its pedestal);
* the start footprint is clear (with a margin) and the robot can turn there;
* the goal is at least ``GOAL_CLEARANCE`` (0.45 m) from walls, boxes, objects, holes and
  spills;
* the robot can stand at one end of each board: the base square at the grasp stance and
  the straight approach to it are free, and the approach pose is reachable from the start
  (the free floor shrunk by the base's circumscribed radius, so it can turn anywhere on
  the way);
* corridors and doors are wider than the loaded robot, with ``PASSAGE_MARGIN``;
* each obstruction alone cuts the start off from the goal (it spans the corridor wall to
  wall), except a detour's hole, which leaves a way round and a gap wider than the base;
* each task's board resolves its obstruction by the project's affordance rule with a
  margin, rests on a pedestal it overhangs, can be grasped, and can be carried there
  (:func:`~bt_envtool.generation.carry.find_route`: it can turn somewhere reachable);
  then the goal is reachable;
* an intended ``infeasible_no_object`` has no board that could resolve an obstruction.

Units: metres, radians, kilograms.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator

import numpy as np
from shapely.geometry import LineString, Point, Polygon
from shapely.geometry.base import BaseGeometry

from bt_envtool.generation.carry import CarryScene, exit_plans, find_route
from bt_envtool.generation.floor import Floor, Obstruction, chord, component_of
from bt_envtool.generation.footprints import (
    BASE_LOCAL,
    GRASP,
    STANDOFF,
    BoardAxis,
    Carry,
    disc,
    placed,
    swept,
    unit,
)
from bt_envtool.generation.intent import INFEASIBLE, Intent, Task
from bt_envtool.generation.tools import LENGTH_MARGIN, Crossing, board_problems, crossing_of
from bt_envtool.robot_model import PR2_BASE
from bt_envtool.skills.affordance.inverse_affordance import OBSTRUCTION_RULES, AffordanceConfig

GOAL_CLEARANCE = 0.45  # [m] from the goal to anything in the way
START_MARGIN = 0.05  # [m] around the start footprint
STANCE_CLEARANCE = 0.03  # [m] around the base at and on the way to a grasp stance
REACH_RADIUS = PR2_BASE.body_radius + 0.02  # [m]: the bare robot turns anywhere on its way
PASSAGE_MARGIN = 0.1  # [m]: corridors and doors exceed the loaded robot's width by this
DETOUR_MARGIN = 0.25  # [m]: a detour's gap exceeds the base width by this
_EPS = 1e-6


def fairness_problems(floor: Floor, intent: Intent, first_only: bool = False) -> list[str]:
    """Every fairness rule the scenario breaks (see the module docstring); with
    ``first_only``, stop at the first."""
    checks: tuple[Callable[[Floor, Intent], Iterator[str]], ...] = (
        _placement,
        _start,
        _goal,
        _stances,
        _passages,
        _blocking,
        _tasks,
        _outcome,
    )
    problems: list[str] = []
    for check in checks:
        for problem in check(floor, intent):
            problems.append(problem)
            if first_only:
                return problems
    return problems


def _overlap(a: BaseGeometry, b: BaseGeometry) -> bool:
    return a.intersects(b) and a.intersection(b).area > _EPS


def _placement(floor: Floor, intent: Intent) -> Iterator[str]:
    names = list(floor.objects)
    for i, name in enumerate(names):
        shape = floor.objects[name]
        if not floor.area.contains(shape):
            yield f"object {name} reaches outside the floor"
        if _overlap(shape, floor.static):
            yield f"object {name} overlaps a wall or a map box"
        for j, obstruction in enumerate([*floor.holes, *floor.spills]):
            if _overlap(shape, obstruction):
                yield f"object {name} overlaps obstruction {j} (holes first, then spills)"
        for other in names[i + 1 :]:
            pair = {floor.pedestal_of(name), floor.pedestal_of(other)}
            if _overlap(shape, floor.objects[other]) and name not in pair and other not in pair:
                yield f"objects {name} and {other} overlap"
    for j, obstruction in enumerate([*floor.holes, *floor.spills]):
        if any(_overlap(obstruction, b) for b in floor.boxes):
            yield f"obstruction {j} overlaps a map box"


def _start(floor: Floor, intent: Intent) -> Iterator[str]:
    r = floor.scenario.robot
    everything = floor.obstacles()
    if placed(BASE_LOCAL, (r.x, r.y), r.yaw).buffer(START_MARGIN, join_style="mitre").intersects(everything):
        yield f"the start footprint is not {START_MARGIN} m clear of everything"
    if disc((r.x, r.y), PR2_BASE.body_radius).intersects(everything):
        yield "the robot cannot turn on the spot at its start"


def _goal(floor: Floor, intent: Intent) -> Iterator[str]:
    goal = Point(floor.scenario.goal.position)
    if not floor.area.contains(goal):
        yield "the goal lies outside the floor"
    distance = goal.distance(floor.obstacles())
    if distance < GOAL_CLEARANCE - _EPS:
        yield f"the goal is {distance:.2f} m from a wall or obstacle, under {GOAL_CLEARANCE} m"


def _reach_region(floor: Floor, obstacles: BaseGeometry) -> BaseGeometry | None:
    """The part of the free floor the bare robot can reach from its start."""
    r = floor.scenario.robot
    return component_of(floor.free(obstacles).buffer(-REACH_RADIUS), (r.x, r.y))


def standable_headings(floor: Floor, board: str, reach: BaseGeometry | None, standoff: float = STANDOFF) -> list[float]:
    """The grasp headings at which the robot can stand at an end of ``board``, ``standoff``
    [m] behind its near edge: the base square at the stance and its straight approach
    (``GraspConfig.approach_distance``) are ``STANCE_CLEARANCE`` clear of everything but the
    board, and the approach pose lies in ``reach``."""
    axis = BoardAxis.of(floor.defs[board], standoff)
    blocked = floor.obstacles(skip_objects={board}).buffer(STANCE_CLEARANCE, join_style="mitre")
    out = []
    for heading in axis.headings():
        stance = axis.stance(heading)
        approach = stance - GRASP.approach_distance * unit(heading)
        if reach is None or not reach.covers(Point(approach)):
            continue
        if not blocked.intersects(swept(BASE_LOCAL, approach, stance, heading)):
            out.append(heading)
    return out


def _stances(floor: Floor, intent: Intent) -> Iterator[str]:
    reach = _reach_region(floor, floor.obstacles())
    if reach is None:
        yield "the robot cannot turn on the spot at its start"
        return
    for board in floor.boards:
        if not standable_headings(floor, board, reach):
            yield f"the robot cannot reach and stand at either end of {board}"


def loaded_width(floor: Floor, intent: Intent) -> float:
    """The widest the robot gets carrying any task's board [m] (the bare base without)."""
    widths = [PR2_BASE.body_width]
    for task in intent.tasks:
        axis = BoardAxis.of(floor.defs[task.board])
        widths.append(2 * Carry(axis.length, axis.width).half_width)
    return max(widths)


def corridor_width(floor: Floor, intent: Intent, step: float = 0.25) -> float:
    """The narrowest clear width [m] across the corridor along its axis (map only)."""
    mouth, end = (np.asarray(p, dtype=float) for p in intent.corridor_axis)
    length = float(np.linalg.norm(end - mouth))
    u = (end - mouth) / length
    free = floor.free(floor.static)
    across = (-u[1], u[0])
    return min(chord(free, tuple(mouth + s * u), across) for s in np.arange(0.3, length - 0.3, step))


def _passages(floor: Floor, intent: Intent) -> Iterator[str]:
    need = loaded_width(floor, intent) + PASSAGE_MARGIN
    width = corridor_width(floor, intent)
    if width < need - _EPS:
        yield f"the corridor is {width:.2f} m clear somewhere, under the loaded robot's {need:.2f} m"
    if intent.door is not None:
        a, b = np.asarray(intent.door.a), np.asarray(intent.door.b)
        along = (b - a) / np.linalg.norm(b - a)
        door = chord(floor.free(floor.static), intent.door.centre, (float(along[0]), float(along[1])))
        if door < need - _EPS:
            yield f"the door is {door:.2f} m wide, under the loaded robot's {need:.2f} m"


def _blocking(floor: Floor, intent: Intent) -> Iterator[str]:
    start = (floor.scenario.robot.x, floor.scenario.robot.y)
    goal = disc(floor.scenario.goal.position, floor.scenario.goal.tolerance)
    if intent.detour_hole is not None:
        reach = _reach_region(floor, floor.obstacles())
        if reach is None or not reach.intersects(goal):
            yield "the detour leaves no way round for the robot"
        gap = detour_gap(floor, intent)
        if gap < PR2_BASE.body_width + DETOUR_MARGIN - _EPS:
            yield f"the detour's gap is {gap:.2f} m, under {PR2_BASE.body_width + DETOUR_MARGIN:.2f} m"
        return
    for which in floor.obstructions():
        free = floor.free(floor.static.union(floor.obstruction(which))).buffer(-0.01)
        piece = component_of(free, start)
        if piece is not None and piece.intersects(goal):
            yield f"the {which[0]} {which[1]} does not lie across the way: the goal can be reached around it"


def detour_gap(floor: Floor, intent: Intent) -> float:
    """The widest free stretch [m] beside the detour's hole, across the corridor direction
    through the hole's centre."""
    assert intent.detour_hole is not None
    hole = floor.holes[intent.detour_hole]
    mouth, end = (np.asarray(p, dtype=float) for p in intent.corridor_axis)
    u = (end - mouth) / np.linalg.norm(end - mouth)
    c = np.asarray(hole.centroid.coords[0])
    line = LineString([c - 20 * np.array([-u[1], u[0]]), c + 20 * np.array([-u[1], u[0]])])
    hit = floor.free(floor.obstacles()).intersection(line)
    return max((g.length for g in getattr(hit, "geoms", (hit,)) if g.length > 0), default=0.0)


def _tasks(floor: Floor, intent: Intent) -> Iterator[str]:
    resolved: list[Obstruction] = []
    used: list[str] = []
    placed_boards: list[Polygon] = []
    for task in intent.tasks:
        if task.board not in floor.defs or task.board not in floor.boards:
            yield f"task board {task.board} is not a board of the scenario"
            return
        problems = list(tool_problems(floor, intent, task, resolved, used))
        yield from problems
        if problems:
            return
        crossing = crossing_of(floor, intent, (task.kind, task.index))
        axis = BoardAxis.of(floor.defs[task.board])
        lay = Polygon(_board_outline(axis, crossing))
        if any(_overlap(lay, other) for other in placed_boards):
            yield f"{task.board} laid on its {task.kind} would overlap a board laid before"
        placed_boards.append(lay)
        resolved.append((task.kind, task.index))
        used.append(task.board)
    if intent.tasks:
        reach = _reach_region(floor, floor.obstacles(skip_objects=used, resolved=resolved))
        goal = disc(floor.scenario.goal.position, floor.scenario.goal.tolerance)
        if reach is None or not reach.intersects(goal):
            yield "with every task done, the goal is still out of reach"


def _board_outline(axis: BoardAxis, crossing: Crossing) -> np.ndarray:
    u, v = unit(crossing.heading), unit(crossing.heading + math.pi / 2)
    hl, hw = axis.length / 2, axis.width / 2
    return np.array([crossing.centre + sl * hl * u + sw * hw * v for sl, sw in ((-1, -1), (1, -1), (1, 1), (-1, 1))])


def tool_problems(
    floor: Floor, intent: Intent, task: Task, resolved: list[Obstruction], used: list[str]
) -> Iterator[str]:
    """What stops ``task``'s board from resolving its obstruction, after the earlier tasks."""
    yield from board_problems(floor, intent, task)
    which: Obstruction = (task.kind, task.index)
    crossing = crossing_of(floor, intent, which)
    axis = BoardAxis.of(floor.defs[task.board])
    carry = Carry(axis.length, axis.width)
    pedestal = floor.pedestal_of(task.board)
    skip = {task.board, *used}
    scene = CarryScene(
        base=floor.obstacles(skip_objects=skip, resolved=resolved),
        load=floor.obstacles(skip_objects=skip | {pedestal or ""}, with_obstructions=False),
        area=floor.area,
    )
    drop = carry.drop_base(crossing.centre, crossing.heading)
    door = None
    if intent.door is not None:
        door = (np.asarray(intent.door.centre), np.asarray(intent.door.into))
    axis_pts = tuple(np.asarray(p, dtype=float) for p in intent.corridor_axis)
    plans = exit_plans(carry, (axis_pts[0], axis_pts[1]), drop, door)
    reach = _reach_region(floor, floor.obstacles())
    for heading in standable_headings(floor, task.board, reach):
        if find_route(scene, carry, axis.stance(heading), heading, plans) is not None:
            return
    yield f"{task.board} cannot be carried to its {task.kind}: no end leads to a turn spot and on to the drop pose"


def _outcome(floor: Floor, intent: Intent) -> Iterator[str]:
    if intent.outcome != INFEASIBLE:
        if not intent.tasks and intent.detour_hole is None:
            yield "an intended reached_goal needs a task or a detour"
        return
    if intent.tasks:
        yield "an intended infeasible_no_object must have no task"
    for board in floor.boards:
        obj = floor.defs[board]
        if obj.pose[2] < GRASP.min_bottom_height:
            continue
        longest = max(obj.size[:2])
        for which in floor.obstructions():
            need = OBSTRUCTION_RULES[which[0]](crossing_of(floor, intent, which).length, AffordanceConfig())
            if longest > need.min_length - LENGTH_MARGIN + _EPS:
                yield f"{board} ({longest:.2f} m) is not clearly too short for the {which[0]} {which[1]}"
