"""Load and validate scenario files (``shared/scenario-format.md``, version 1).

:func:`load_scenario` reads a YAML file and returns a typed :class:`~bt_envtool.scenario.Scenario`
with defaults filled; every rule of the format is checked and a broken file raises
:class:`~bt_envtool.errors.ScenarioError` naming the file, the field path
(``unknown.objects[2].size``) and what is wrong. Validation runs in two passes: each field
on its own (types, lengths, ranges), then the placement rules that relate fields (inside
the floor, a clear start footprint, holes apart). Unknown keys are accepted and logged at
debug level, since the project may add fields. The checks of single fields and the walker
that names field paths are :mod:`bt_envtool.scenario_fields`; the sections and the
placement rules are here.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from logging import getLogger
from pathlib import Path
from typing import cast

import numpy as np
import yaml

from bt_envtool.errors import ScenarioError
from bt_envtool.geometry import convex_polygons_overlap, rectangle_corners
from bt_envtool.robot_model import PR2_BASE
from bt_envtool.scenario import (
    Goal,
    Hole,
    MapBox,
    RobotStart,
    Scenario,
    SceneObject,
    Spill,
    StaticMap,
    UnknownWorld,
    Wall,
)
from bt_envtool.scenario_fields import (
    FINITE,
    FRICTION,
    POSITIVE,
    TORSO,
    UNIT,
    Document,
    Node,
    boolean,
    convex_polygon,
    fault_list,
    given,
    integer,
    nonempty_text,
    number,
    one_of,
    scenario_name,
    text,
    vec2,
    vec3,
    vector,
)
from bt_envtool.skills.map.static_map import box_corners, wall_corners

log = getLogger(__name__)

FORMAT_VERSION = 1
ASSETS_ENV = "BT_ENVTOOL_ASSETS"


def _xy(point: tuple[float, ...]) -> str:
    return f"({point[0]:g}, {point[1]:g})"


# --- sections -----------------------------------------------------------------------
def _parse_map(node: Node) -> StaticMap:
    walls = tuple(
        Wall(
            w.req("from", vec2(FINITE)),
            w.req("to", vec2(FINITE)),
            **given(thickness=w.opt("thickness", number(POSITIVE))),
        )
        for w in node.items("walls", required=True)
    )
    boxes = tuple(
        MapBox(b.req("center", vec2(FINITE)), b.req("size", vec3(POSITIVE)), **given(yaw=b.opt("yaw", number(FINITE))))
        for b in node.items("boxes")
    )
    return StaticMap(
        size=node.req("size", vec2(POSITIVE)),
        walls=walls,
        boxes=boxes,
        **given(
            resolution=node.opt("resolution", number(POSITIVE)),
            wall_height=node.opt("wall_height", number(POSITIVE)),
        ),
    )


def _parse_robot(node: Node) -> RobotStart:
    x, y, yaw = node.req("start", vector(3, FINITE))
    return RobotStart(x, y, yaw, **given(torso=node.opt("torso", number(TORSO))))


def _parse_goal(node: Node) -> Goal:
    return Goal(node.req("position", vec2(FINITE)), **given(tolerance=node.opt("tolerance", number(POSITIVE))))


def _parse_object(node: Node) -> SceneObject:
    return SceneObject(
        name=node.req("name", nonempty_text),
        shape=node.req("shape", one_of("box")),
        size=node.req("size", vec3(POSITIVE)),
        pose=cast(tuple[float, float, float, float], node.req("pose", vector(4, FINITE))),
        **given(
            mass=node.opt("mass", number(POSITIVE)),
            friction=node.opt("friction", number(FRICTION)),
            color=node.opt("color", vec3(UNIT)),
            static=node.opt("static", boolean),
        ),
    )


def _parse_unknown(node: Node) -> UnknownWorld:
    holes = tuple(
        Hole(h.req("polygon", convex_polygon), **given(depth=h.opt("depth", number(POSITIVE))))
        for h in node.items("holes")
    )
    spills = tuple(
        Spill(
            s.req("polygon", convex_polygon),
            **given(friction=s.opt("friction", number(FRICTION)), color=s.opt("color", vec3(UNIT))),
        )
        for s in node.items("spills")
    )
    objects = tuple(_parse_object(o) for o in node.items("objects"))
    first_use: dict[str, int] = {}
    for i, obj in enumerate(objects):
        if obj.name in first_use:
            node.ctx.reject(
                f"unknown.objects[{i}].name",
                f"{obj.name!r} is already the name of unknown.objects[{first_use[obj.name]}]; names must be unique",
            )
        first_use[obj.name] = i
    return UnknownWorld(holes=holes, spills=spills, objects=objects)


# --- placement rules ----------------------------------------------------------------
def _check_inside_floor(ctx: Document, s: Scenario) -> None:
    sx, sy = s.map.size
    floor = f"the floor [0, {sx:g}] x [0, {sy:g}]"

    def inside(x: float, y: float) -> bool:
        return -1e-9 <= x <= sx + 1e-9 and -1e-9 <= y <= sy + 1e-9

    if not inside(s.robot.x, s.robot.y):
        ctx.reject("robot.start", f"must lie inside {floor}, got {_xy((s.robot.x, s.robot.y))}")
    if not inside(*s.goal.position):
        ctx.reject("goal.position", f"must lie inside {floor}, got {_xy(s.goal.position)}")
    for i, obj in enumerate(s.unknown.objects):
        if not inside(obj.pose[0], obj.pose[1]):
            ctx.reject(f"unknown.objects[{i}].pose", f"must lie inside {floor}, got x, y = {_xy(obj.pose)}")
    polygons = [(f"unknown.holes[{i}].polygon", h.polygon) for i, h in enumerate(s.unknown.holes)]
    polygons += [(f"unknown.spills[{i}].polygon", sp.polygon) for i, sp in enumerate(s.unknown.spills)]
    for path, points in polygons:
        outside = [p for p in points if not inside(*p)]
        if outside:
            ctx.reject(path, f"must lie inside {floor}, but {_xy(outside[0])} is outside")


def _check_start_clear(ctx: Document, s: Scenario) -> None:
    """The base footprint at the start pose overlaps no wall, hole or object (touching is fine)."""
    side = (PR2_BASE.body_length, PR2_BASE.body_width)
    footprint = rectangle_corners((s.robot.x, s.robot.y), side, s.robot.yaw)
    blockers = [(f"map.walls[{i}]", wall_corners(w)) for i, w in enumerate(s.map.walls)]
    blockers += [(f"unknown.holes[{i}]", np.array(h.polygon)) for i, h in enumerate(s.unknown.holes)]
    blockers += [
        (f"unknown.objects[{i}] ({o.name})", rectangle_corners(o.pose[:2], o.size[:2], o.pose[3]))
        for i, o in enumerate(s.unknown.objects)
    ]
    for label, shape in blockers:
        if convex_polygons_overlap(footprint, shape):
            ctx.reject(
                "robot.start",
                f"the robot's {side[0]:g} m x {side[1]:g} m base footprint at "
                f"({s.robot.x:g}, {s.robot.y:g}, yaw {s.robot.yaw:g}) overlaps {label}",
            )
    for i, box in enumerate(s.map.boxes):  # not a rule of the format: worth a warning only
        if convex_polygons_overlap(footprint, box_corners(box)):
            log.warning("%s: the robot's start footprint overlaps map.boxes[%d]", ctx.source, i)


def _check_holes_apart(ctx: Document, s: Scenario) -> None:
    holes = s.unknown.holes
    for j in range(len(holes)):
        for i in range(j):
            if convex_polygons_overlap(holes[i].polygon, holes[j].polygon):
                ctx.reject(f"unknown.holes[{j}].polygon", f"overlaps unknown.holes[{i}]; holes must not overlap")


# --- entry points -------------------------------------------------------------------
def parse_scenario(data: object, source: str) -> Scenario:
    """Validate already-parsed YAML ``data`` read from ``source`` into a :class:`Scenario`."""
    ctx = Document(source)
    if data is None:
        ctx.reject("", "is empty; a scenario needs format, name, map, robot and goal")
    if not isinstance(data, Mapping):
        ctx.reject("", f"must be a YAML mapping at the top level, got {type(data).__name__}")
    root = Node(ctx, data, "")
    root.req("format", one_of(FORMAT_VERSION), hint=f" (this loader reads format {FORMAT_VERSION})")
    scenario = Scenario(
        name=root.req("name", scenario_name),
        map=_parse_map(root.section("map")),
        robot=_parse_robot(root.section("robot")),
        goal=_parse_goal(root.section("goal")),
        unknown=_parse_unknown(root.section("unknown", required=False)),
        format=FORMAT_VERSION,
        source=source,
        **given(
            seed=root.opt("seed", integer),
            description=root.opt("description", text),
            faults=root.opt("faults", fault_list),
        ),
    )
    _check_inside_floor(ctx, scenario)
    _check_start_clear(ctx, scenario)
    _check_holes_apart(ctx, scenario)
    for path in ctx.unknown_fields():
        log.debug("%s: ignoring unknown field %s", source, path)
    log.debug("%s: loaded scenario %r", source, scenario.name)
    return scenario


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario YAML file; raises :class:`ScenarioError` on any problem."""
    source = str(path)
    try:
        content = Path(path).read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ScenarioError(source, "", "file not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError(source, "", f"cannot read the file ({exc})") from None
    try:
        data = yaml.safe_load(content)
    except yaml.YAMLError as exc:
        raise ScenarioError(source, "", f"is not valid YAML: {_describe_yaml_error(exc)}") from None
    return parse_scenario(data, source)


def _describe_yaml_error(exc: yaml.YAMLError) -> str:
    if isinstance(exc, yaml.MarkedYAMLError) and exc.problem_mark is not None:
        mark = exc.problem_mark
        return f"{exc.problem} at line {mark.line + 1}, column {mark.column + 1}"
    return str(exc).replace("\n", " ")


def assets_dir() -> Path:
    """The assets folder: ``$BT_ENVTOOL_ASSETS`` if set, else ``assets/`` at the repository root."""
    override = os.environ.get(ASSETS_ENV)
    return Path(override) if override else Path(__file__).resolve().parent.parent / "assets"


def shipped_scenarios() -> dict[str, Path]:
    """The shipped scenarios, name -> file, sorted by name."""
    folder = assets_dir() / "scenarios"
    return {p.stem: p for p in sorted(folder.glob("*.yaml"))} if folder.is_dir() else {}


def resolve_scenario(name_or_path: str) -> Path:
    """An existing file as is, else the shipped scenario of that name; else :class:`ScenarioError`."""
    path = Path(name_or_path)
    if path.is_file():
        return path
    shipped = shipped_scenarios()
    if name_or_path in shipped:
        return shipped[name_or_path]
    names = ", ".join(shipped) or "none found"
    raise ScenarioError(
        name_or_path, "", f"unknown scenario: no such file and no shipped scenario of that name (shipped: {names})"
    )
