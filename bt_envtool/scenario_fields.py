"""Checking the fields of a scenario document (``shared/scenario-format.md``): one check
per kind of value (numbers in a range, vectors, names, convex polygons), and the walker
(:class:`Document`, :class:`Node`) that reads a mapping's fields through them and names
the field path (``unknown.objects[2].size``) in every :class:`~bt_envtool.errors.ScenarioError`.
The sections and the rules that relate fields are :mod:`bt_envtool.scenario_loader`.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from typing import Any, NoReturn, TypeVar, cast

import numpy as np

from bt_envtool.errors import ScenarioError
from bt_envtool.faults import FaultSpec, FaultSpecError, parse_fault
from bt_envtool.geometry import is_convex, polygon_area, wrap_angle
from bt_envtool.scenario import Vec2, Vec3

T = TypeVar("T")
_NAME = re.compile(r"[a-z0-9_]+")


# --- field checks -------------------------------------------------------------------
class FieldError(Exception):
    """A field breaks a rule; ``suffix`` extends the field path (``[1]`` for a list item)."""

    def __init__(self, problem: str, suffix: str = "") -> None:
        super().__init__(problem)
        self.problem = problem
        self.suffix = suffix


@dataclass(frozen=True)
class Range:
    """Which numbers a field accepts, and how to say so in one and in the plural."""

    one: str
    many: str
    accepts: Callable[[float], bool]


FINITE = Range("a finite number", "finite numbers", math.isfinite)
POSITIVE = Range("a positive finite number", "positive finite numbers", lambda v: math.isfinite(v) and v > 0)
UNIT = Range("a number in [0, 1]", "numbers in [0, 1]", lambda v: 0.0 <= v <= 1.0)
FRICTION = Range("a number in [0, 2]", "numbers in [0, 2]", lambda v: 0.0 <= v <= 2.0)
TORSO = Range("a number in [0, 0.31]", "numbers in [0, 0.31]", lambda v: 0.0 <= v <= 0.31)


def show(value: object) -> str:
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def is_number(value: object) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def number(rng: Range) -> Callable[[object], float]:
    def check(value: object) -> float:
        if isinstance(value, bool):
            raise FieldError(f"must be {rng.one}, got a boolean ({value})")
        if not is_number(value) or not rng.accepts(float(cast(float, value))):
            raise FieldError(f"must be {rng.one}, got {show(value)}")
        return float(cast(float, value))

    return check


def vector(n: int, rng: Range) -> Callable[[object], tuple[float, ...]]:
    def check(value: object) -> tuple[float, ...]:
        ok = isinstance(value, (list, tuple)) and len(value) == n
        ok = ok and all(is_number(v) and rng.accepts(float(v)) for v in cast(list, value))
        if not ok:
            raise FieldError(f"must be {n} {rng.many}, got {show(value)}")
        return tuple(float(v) for v in cast(list, value))

    return check


def vec2(rng: Range) -> Callable[[object], Vec2]:
    return cast(Callable[[object], Vec2], vector(2, rng))


def vec3(rng: Range) -> Callable[[object], Vec3]:
    return cast(Callable[[object], Vec3], vector(3, rng))


def integer(value: object) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise FieldError(f"must be an integer, got {show(value)}")
    return value


def text(value: object) -> str:
    if not isinstance(value, str):
        raise FieldError(f"must be a string, got {show(value)}")
    return value


def nonempty_text(value: object) -> str:
    if not isinstance(value, str) or not value:
        raise FieldError(f"must be a non-empty string, got {show(value)}")
    return value


def boolean(value: object) -> bool:
    if not isinstance(value, bool):
        raise FieldError(f"must be true or false, got {show(value)}")
    return value


def one_of(*choices: object) -> Callable[[object], Any]:
    def check(value: object) -> object:
        if isinstance(value, bool) or value not in choices:
            allowed = " or ".join(show(c) for c in choices)
            raise FieldError(f"must be {allowed}, got {show(value)}")
        return value

    return check


def scenario_name(value: object) -> str:
    if not isinstance(value, str) or not _NAME.fullmatch(value):
        raise FieldError(f"must match [a-z0-9_]+ (lowercase letters, digits, underscores), got {show(value)}")
    return value


def _turning_once(poly: np.ndarray) -> bool:
    """True when a polygon whose corners all turn one way turns exactly once (not a star)."""
    edges = np.roll(poly, -1, axis=0) - poly
    headings = np.arctan2(edges[:, 1], edges[:, 0])
    turns = [wrap_angle(b - a) for a, b in zip(headings, np.roll(headings, -1), strict=True)]
    return abs(abs(sum(turns)) - 2.0 * math.pi) < 1e-6


def convex_polygon(value: object) -> tuple[Vec2, ...]:
    """At least 3 distinct [x, y] points forming a convex polygon of either winding."""
    if not isinstance(value, (list, tuple)) or len(value) < 3:
        raise FieldError(f"must be a list of at least 3 [x, y] points, got {show(value)}")
    points = []
    for i, item in enumerate(value):
        try:
            points.append(vec2(FINITE)(item))
        except FieldError as exc:
            raise FieldError(exc.problem, f"[{i}]") from None
    # Repeated consecutive points (including last == first) add nothing: drop them.
    points = [p for p, q in zip(points, points[1:] + points[:1], strict=True) if p != q]
    if len(set(points)) < 3:
        raise FieldError(f"must have at least 3 distinct points, got {len(set(points))}")
    poly = np.array(points)
    if abs(polygon_area(poly)) < 1e-12:
        raise FieldError(f"must enclose an area (its points are collinear), got {show(value)}")
    if not is_convex(poly) or not _turning_once(poly):
        raise FieldError(f"must be convex, got {show(value)}")
    return tuple(points)


def fault_list(value: object) -> tuple[FaultSpec, ...]:
    """A list of fault SPEC strings (:mod:`bt_envtool.faults`), e.g. ``[slip@carry, frames:0.3]``."""
    if not isinstance(value, (list, tuple)):
        raise FieldError(f"must be a list of fault specs such as [slip@carry, frames:0.3], got {show(value)}")
    specs = []
    for i, item in enumerate(value):
        if not isinstance(item, str):
            raise FieldError(f"must be a fault spec string such as slip@carry, got {show(item)}", f"[{i}]")
        try:
            specs.append(parse_fault(item))
        except FaultSpecError as exc:
            raise FieldError(str(exc), f"[{i}]") from None
    return tuple(specs)


# --- walking the document -----------------------------------------------------------
_MISSING = object()


@dataclass
class Document:
    """One scenario document being read: its source (named in every error) and the mappings
    read so far (to list the keys nobody read)."""

    source: str
    nodes: list[Node] = field(default_factory=list)

    def reject(self, path: str, problem: str) -> NoReturn:
        raise ScenarioError(self.source, path, problem)

    def unknown_fields(self) -> list[str]:
        """The field paths of keys no check has read (the format accepts them)."""
        return [node.path_of(str(key)) for node in self.nodes for key in sorted(set(node.data) - node.seen, key=str)]


class Node:
    """One mapping of the document, at a field path; reads its fields through checks."""

    def __init__(self, ctx: Document, data: Mapping[Any, Any], path: str) -> None:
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
        except FieldError as exc:
            self.ctx.reject(self.path_of(key) + exc.suffix, exc.problem)

    def req(self, key: str, check: Callable[[object], T], hint: str = "") -> T:
        value = self._raw(key)
        if value is _MISSING:
            self.ctx.reject(self.path_of(key), f"is required{hint}")
        return self._checked(key, value, check)

    def opt(self, key: str, check: Callable[[object], T]) -> T | None:
        value = self._raw(key)
        return None if value is _MISSING else self._checked(key, value, check)

    def section(self, key: str, required: bool = True) -> Node:
        value = self._raw(key)
        if value is _MISSING:
            if required:
                self.ctx.reject(self.path_of(key), "is required")
            value = {}
        if not isinstance(value, Mapping):
            self.ctx.reject(self.path_of(key), f"must be a mapping, got {show(value)}")
        return Node(self.ctx, value, self.path_of(key))

    def items(self, key: str, required: bool = False) -> Iterator[Node]:
        value = self._raw(key)
        if value is _MISSING:
            if required:
                self.ctx.reject(self.path_of(key), "is required (an empty list [] is fine)")
            value = []
        if not isinstance(value, (list, tuple)):
            self.ctx.reject(self.path_of(key), f"must be a list, got {show(value)}")
        for i, item in enumerate(value):
            path = f"{self.path_of(key)}[{i}]"
            if not isinstance(item, Mapping):
                self.ctx.reject(path, f"must be a mapping, got {show(item)}")
            yield Node(self.ctx, item, path)


def given(**values: object) -> dict[str, Any]:
    """The keyword arguments that were given, so the model's own defaults fill the rest."""
    return {k: v for k, v in values.items() if v is not None}
