"""Load and validate scenario files (``shared/scenario-format.md``, version 1).

:func:`load_scenario` reads a YAML file and returns a typed :class:`~bt_envtool.scenario.Scenario`
with defaults filled; every rule of the format is checked and a broken file raises
:class:`~bt_envtool.errors.ScenarioError` naming the file, the field path
(``unknown.objects[2].size``) and what is wrong. Validation runs in two passes: each field
on its own (types, lengths, ranges), then the placement rules that relate fields (inside
the floor, a clear start footprint, holes apart). Unknown keys are accepted and logged at
debug level, since the project may add fields.
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from logging import getLogger
from pathlib import Path
from typing import Any, NoReturn, TypeVar, cast

import numpy as np
import yaml

from bt_envtool.errors import ScenarioError
from bt_envtool.geometry import convex_polygons_overlap, is_convex, polygon_area, rectangle_corners, wrap_angle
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
    Vec2,
    Vec3,
    Wall,
)
from bt_envtool.skills.map.static_map import box_corners, wall_corners

log = getLogger(__name__)

T = TypeVar("T")
FORMAT_VERSION = 1
ASSETS_ENV = "BT_ENVTOOL_ASSETS"
_NAME = re.compile(r"[a-z0-9_]+")


# --- field checks -------------------------------------------------------------------
class _FieldError(Exception):
    """A field breaks a rule; ``suffix`` extends the field path (``[1]`` for a list item)."""

    def __init__(self, problem: str, suffix: str = "") -> None:
        super().__init__(problem)
        self.problem = problem
        self.suffix = suffix


@dataclass(frozen=True)
class _Range:
    """Which numbers a field accepts, and how to say so in one and in the plural."""

    one: str
    many: str
    accepts: Callable[[float], bool]


FINITE = _Range("a finite number", "finite numbers", math.isfinite)
POSITIVE = _Range("a positive finite number", "positive finite numbers", lambda v: math.isfinite(v) and v > 0)
UNIT = _Range("a number in [0, 1]", "numbers in [0, 1]", lambda v: 0.0 <= v <= 1.0)
FRICTION = _Range("a number in [0, 2]", "numbers in [0, 2]", lambda v: 0.0 <= v <= 2.0)
TORSO = _Range("a number in [0, 0.31]", "numbers in [0, 0.31]", lambda v: 0.0 <= v <= 0.31)


def _show(value: object) -> str:
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def _xy(point: tuple[float, ...]) -> str:
    return f"({point[0]:g}, {point[1]:g})"


def _is_number(value: object) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _number(rng: _Range) -> Callable[[object], float]:
    def check(value: object) -> float:
        if isinstance(value, bool):
            raise _FieldError(f"must be {rng.one}, got a boolean ({value})")
        if not _is_number(value) or not rng.accepts(float(cast(float, value))):
            raise _FieldError(f"must be {rng.one}, got {_show(value)}")
        return float(cast(float, value))

    return check


def _vector(n: int, rng: _Range) -> Callable[[object], tuple[float, ...]]:
    def check(value: object) -> tuple[float, ...]:
        ok = isinstance(value, (list, tuple)) and len(value) == n
        ok = ok and all(_is_number(v) and rng.accepts(float(v)) for v in cast(list, value))
        if not ok:
            raise _FieldError(f"must be {n} {rng.many}, got {_show(value)}")
        return tuple(float(v) for v in cast(list, value))

    return check


def _vec2(rng: _Range) -> Callable[[object], Vec2]:
    return cast(Callable[[object], Vec2], _vector(2, rng))


def _vec3(rng: _Range) -> Callable[[object], Vec3]:
    return cast(Callable[[object], Vec3], _vector(3, rng))


def _integer(value: object) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise _FieldError(f"must be an integer, got {_show(value)}")
    return value


def _text(value: object) -> str:
    if not isinstance(value, str):
        raise _FieldError(f"must be a string, got {_show(value)}")
    return value


def _nonempty_text(value: object) -> str:
    if not isinstance(value, str) or not value:
        raise _FieldError(f"must be a non-empty string, got {_show(value)}")
    return value


def _boolean(value: object) -> bool:
    if not isinstance(value, bool):
        raise _FieldError(f"must be true or false, got {_show(value)}")
    return value


def _one_of(*choices: object) -> Callable[[object], Any]:
    def check(value: object) -> object:
        if isinstance(value, bool) or value not in choices:
            allowed = " or ".join(_show(c) for c in choices)
            raise _FieldError(f"must be {allowed}, got {_show(value)}")
        return value

    return check


def _scenario_name(value: object) -> str:
    if not isinstance(value, str) or not _NAME.fullmatch(value):
        raise _FieldError(f"must match [a-z0-9_]+ (lowercase letters, digits, underscores), got {_show(value)}")
    return value


def _turning_once(poly: np.ndarray) -> bool:
    """True when a polygon whose corners all turn one way turns exactly once (not a star)."""
    edges = np.roll(poly, -1, axis=0) - poly
    headings = np.arctan2(edges[:, 1], edges[:, 0])
    turns = [wrap_angle(b - a) for a, b in zip(headings, np.roll(headings, -1), strict=True)]
    return abs(abs(sum(turns)) - 2.0 * math.pi) < 1e-6


def _polygon(value: object) -> tuple[Vec2, ...]:
    """At least 3 distinct [x, y] points forming a convex polygon of either winding."""
    if not isinstance(value, (list, tuple)) or len(value) < 3:
        raise _FieldError(f"must be a list of at least 3 [x, y] points, got {_show(value)}")
    points = []
    for i, item in enumerate(value):
        try:
            points.append(_vec2(FINITE)(item))
        except _FieldError as exc:
            raise _FieldError(exc.problem, f"[{i}]") from None
    # Repeated consecutive points (including last == first) add nothing: drop them.
    points = [p for p, q in zip(points, points[1:] + points[:1], strict=True) if p != q]
    if len(set(points)) < 3:
        raise _FieldError(f"must have at least 3 distinct points, got {len(set(points))}")
    poly = np.array(points)
    if abs(polygon_area(poly)) < 1e-12:
        raise _FieldError(f"must enclose an area (its points are collinear), got {_show(value)}")
    if not is_convex(poly) or not _turning_once(poly):
        raise _FieldError(f"must be convex, got {_show(value)}")
    return tuple(points)


# --- walking the document -----------------------------------------------------------
_MISSING = object()


@dataclass
class _Context:
    source: str
    nodes: list[_Node] = field(default_factory=list)

    def reject(self, path: str, problem: str) -> NoReturn:
        raise ScenarioError(self.source, path, problem)

    def log_unknown_keys(self) -> None:
        for node in self.nodes:
            for key in sorted(set(node.data) - node.seen, key=str):
                log.debug("%s: ignoring unknown field %s", self.source, node.path_of(str(key)))


class _Node:
    """One mapping of the document, at a field path; reads its fields through checks."""

    def __init__(self, ctx: _Context, data: Mapping[Any, Any], path: str) -> None:
        self.ctx, self.data, self.path = ctx, data, path
        self.seen: set[Any] = set()
        ctx.nodes.append(self)

    def path_of(self, key: str) -> str:
        return f"{self.path}.{key}" if self.path else key

    def _raw(self, key: str) -> object:
        self.seen.add(key)
        value = self.data.get(key, _MISSING)
        return _MISSING if value is None else value  # an empty YAML value means "not given"

    def _checked(self, key: str, value: object, check: Callable[[object], T]) -> T:
        try:
            return check(value)
        except _FieldError as exc:
            self.ctx.reject(self.path_of(key) + exc.suffix, exc.problem)

    def req(self, key: str, check: Callable[[object], T], hint: str = "") -> T:
        value = self._raw(key)
        if value is _MISSING:
            self.ctx.reject(self.path_of(key), f"is required{hint}")
        return self._checked(key, value, check)

    def opt(self, key: str, check: Callable[[object], T]) -> T | None:
        value = self._raw(key)
        return None if value is _MISSING else self._checked(key, value, check)

    def section(self, key: str, required: bool = True) -> _Node:
        value = self._raw(key)
        if value is _MISSING:
            if required:
                self.ctx.reject(self.path_of(key), "is required")
            value = {}
        if not isinstance(value, Mapping):
            self.ctx.reject(self.path_of(key), f"must be a mapping, got {_show(value)}")
        return _Node(self.ctx, value, self.path_of(key))

    def items(self, key: str, required: bool = False) -> Iterator[_Node]:
        value = self._raw(key)
        if value is _MISSING:
            if required:
                self.ctx.reject(self.path_of(key), "is required (an empty list [] is fine)")
            value = []
        if not isinstance(value, (list, tuple)):
            self.ctx.reject(self.path_of(key), f"must be a list, got {_show(value)}")
        for i, item in enumerate(value):
            path = f"{self.path_of(key)}[{i}]"
            if not isinstance(item, Mapping):
                self.ctx.reject(path, f"must be a mapping, got {_show(item)}")
            yield _Node(self.ctx, item, path)


def _given(**values: object) -> dict[str, Any]:
    """The keyword arguments that were given, so the model's own defaults fill the rest."""
    return {k: v for k, v in values.items() if v is not None}


# --- sections -----------------------------------------------------------------------
def _parse_map(node: _Node) -> StaticMap:
    walls = tuple(
        Wall(
            w.req("from", _vec2(FINITE)),
            w.req("to", _vec2(FINITE)),
            **_given(thickness=w.opt("thickness", _number(POSITIVE))),
        )
        for w in node.items("walls", required=True)
    )
    boxes = tuple(
        MapBox(
            b.req("center", _vec2(FINITE)), b.req("size", _vec3(POSITIVE)), **_given(yaw=b.opt("yaw", _number(FINITE)))
        )
        for b in node.items("boxes")
    )
    return StaticMap(
        size=node.req("size", _vec2(POSITIVE)),
        walls=walls,
        boxes=boxes,
        **_given(
            resolution=node.opt("resolution", _number(POSITIVE)),
            wall_height=node.opt("wall_height", _number(POSITIVE)),
        ),
    )


def _parse_robot(node: _Node) -> RobotStart:
    x, y, yaw = node.req("start", _vector(3, FINITE))
    return RobotStart(x, y, yaw, **_given(torso=node.opt("torso", _number(TORSO))))


def _parse_goal(node: _Node) -> Goal:
    return Goal(node.req("position", _vec2(FINITE)), **_given(tolerance=node.opt("tolerance", _number(POSITIVE))))


def _parse_object(node: _Node) -> SceneObject:
    return SceneObject(
        name=node.req("name", _nonempty_text),
        shape=node.req("shape", _one_of("box")),
        size=node.req("size", _vec3(POSITIVE)),
        pose=cast(tuple[float, float, float, float], node.req("pose", _vector(4, FINITE))),
        **_given(
            mass=node.opt("mass", _number(POSITIVE)),
            friction=node.opt("friction", _number(FRICTION)),
            color=node.opt("color", _vec3(UNIT)),
            static=node.opt("static", _boolean),
        ),
    )


def _parse_unknown(node: _Node) -> UnknownWorld:
    holes = tuple(
        Hole(h.req("polygon", _polygon), **_given(depth=h.opt("depth", _number(POSITIVE)))) for h in node.items("holes")
    )
    spills = tuple(
        Spill(
            s.req("polygon", _polygon),
            **_given(friction=s.opt("friction", _number(FRICTION)), color=s.opt("color", _vec3(UNIT))),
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
def _check_inside_floor(ctx: _Context, s: Scenario) -> None:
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


def _check_start_clear(ctx: _Context, s: Scenario) -> None:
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


def _check_holes_apart(ctx: _Context, s: Scenario) -> None:
    holes = s.unknown.holes
    for j in range(len(holes)):
        for i in range(j):
            if convex_polygons_overlap(holes[i].polygon, holes[j].polygon):
                ctx.reject(f"unknown.holes[{j}].polygon", f"overlaps unknown.holes[{i}]; holes must not overlap")


# --- entry points -------------------------------------------------------------------
def parse_scenario(data: object, source: str) -> Scenario:
    """Validate already-parsed YAML ``data`` read from ``source`` into a :class:`Scenario`."""
    ctx = _Context(source)
    if data is None:
        ctx.reject("", "is empty; a scenario needs format, name, map, robot and goal")
    if not isinstance(data, Mapping):
        ctx.reject("", f"must be a YAML mapping at the top level, got {type(data).__name__}")
    root = _Node(ctx, data, "")
    root.req("format", _one_of(FORMAT_VERSION), hint=f" (this loader reads format {FORMAT_VERSION})")
    scenario = Scenario(
        name=root.req("name", _scenario_name),
        map=_parse_map(root.section("map")),
        robot=_parse_robot(root.section("robot")),
        goal=_parse_goal(root.section("goal")),
        unknown=_parse_unknown(root.section("unknown", required=False)),
        format=FORMAT_VERSION,
        source=source,
        **_given(seed=root.opt("seed", _integer), description=root.opt("description", _text)),
    )
    _check_inside_floor(ctx, scenario)
    _check_start_clear(ctx, scenario)
    _check_holes_apart(ctx, scenario)
    ctx.log_unknown_keys()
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
