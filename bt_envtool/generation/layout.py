"""Floor plans of generated buildings: a room, a corridor leaving it, maybe a side room.

Plans are drawn in a *canonical frame*, with the corridor leaving the room to the east
(+x) along its centre line; :class:`ExitFrame` then turns the whole building so that the
corridor leaves east, north, west or south, and shifts it so that the floor is
``[0, sx] x [0, sy]``. Rectangles are given by their *wall lines* (the centre lines of
walls ``WALL_THICKNESS`` thick), as the shipped scenarios are written; a corridor
``clear`` wide has its wall lines ``clear + WALL_THICKNESS`` apart.

The walls are every side of every space, merged where spaces share a side and cut where
the corridor's mouth or a door opens: the spaces are walled all round, so the floor
outside them (if any) is closed off.

Units: metres, radians.
"""

from __future__ import annotations

import math
from collections import defaultdict
from dataclasses import dataclass
from typing import Any

from bt_envtool.generation.drawing import Draw, mm
from bt_envtool.scenario import Vec2, Wall

WALL_THICKNESS = 0.1  # [m]
EXITS = ("east", "north", "west", "south")  # the corridor's direction, in quarter turns from east
_FLUSH = 0.3  # [m]: a corridor closer than this to the room's side is put flush with it


@dataclass(frozen=True)
class Rect:
    """An axis-aligned rectangle ``[x0, x1] x [y0, y1]`` [m] (wall lines, canonical frame)."""

    x0: float
    y0: float
    x1: float
    y1: float

    @property
    def width(self) -> float:
        return self.x1 - self.x0

    @property
    def height(self) -> float:
        return self.y1 - self.y0

    def inner(self, inset: float = WALL_THICKNESS / 2) -> Rect:
        """The rectangle shrunk by ``inset`` [m] on every side (default: the wall faces)."""
        return Rect(self.x0 + inset, self.y0 + inset, self.x1 - inset, self.y1 - inset)

    def as_list(self) -> list[float]:
        return [self.x0, self.y0, self.x1, self.y1]


@dataclass(frozen=True)
class Opening:
    """A gap ``[low, high]`` [m] in the wall line ``coordinate`` (y = c when ``horizontal``,
    else x = c), canonical frame."""

    horizontal: bool
    coordinate: float
    low: float
    high: float

    @property
    def width(self) -> float:
        return self.high - self.low

    def endpoints(self) -> tuple[Vec2, Vec2]:
        if self.horizontal:
            return (self.low, self.coordinate), (self.high, self.coordinate)
        return (self.coordinate, self.low), (self.coordinate, self.high)


@dataclass(frozen=True)
class FloorPlan:
    """A canonical plan: the room west, the corridor leaving its east side.

    Attributes:
        room, corridor: wall-line rectangles; the corridor's west side is its mouth.
        side_room: a room beside the corridor, or None; ``side`` is +1 when it lies north
            of the corridor (+y), -1 south.
        door: the side room's door in the corridor wall, or None.
    """

    room: Rect
    corridor: Rect
    side_room: Rect | None = None
    door: Opening | None = None
    side: int = 1

    @property
    def clear_width(self) -> float:
        """The corridor's clear width between its wall faces [m]."""
        return self.corridor.height - WALL_THICKNESS

    @property
    def axis_y(self) -> float:
        """y [m] of the corridor's centre line."""
        return (self.corridor.y0 + self.corridor.y1) / 2

    @property
    def mouth(self) -> Opening:
        return Opening(False, self.corridor.x0, self.corridor.y0, self.corridor.y1)

    def spaces(self) -> tuple[Rect, ...]:
        rooms = (self.room, self.corridor)
        return rooms if self.side_room is None else (*rooms, self.side_room)

    def bounds(self) -> Rect:
        """The rectangle holding every space's wall lines."""
        spaces = self.spaces()
        return Rect(
            min(r.x0 for r in spaces), min(r.y0 for r in spaces), max(r.x1 for r in spaces), max(r.y1 for r in spaces)
        )

    def walls(self) -> tuple[Wall, ...]:
        """Every side of every space, merged along shared lines and cut at the openings."""
        lines: dict[tuple[bool, float], list[tuple[float, float]]] = defaultdict(list)
        for r in self.spaces():
            lines[(True, r.y0)].append((r.x0, r.x1))
            lines[(True, r.y1)].append((r.x0, r.x1))
            lines[(False, r.x0)].append((r.y0, r.y1))
            lines[(False, r.x1)].append((r.y0, r.y1))
        openings = [self.mouth] + ([self.door] if self.door is not None else [])
        walls = []
        for (horizontal, c), spans in sorted(lines.items()):
            cuts = [(o.low, o.high) for o in openings if o.horizontal == horizontal and abs(o.coordinate - c) < 1e-9]
            for lo, hi in _subtract(_merge(spans), cuts):
                start, end = ((lo, c), (hi, c)) if horizontal else ((c, lo), (c, hi))
                walls.append(Wall(start, end, WALL_THICKNESS))
        return tuple(walls)


def _merge(spans: list[tuple[float, float]]) -> list[tuple[float, float]]:
    out: list[tuple[float, float]] = []
    for lo, hi in sorted(spans):
        if out and lo <= out[-1][1] + 1e-9:
            out[-1] = (out[-1][0], max(out[-1][1], hi))
        else:
            out.append((lo, hi))
    return out


def _subtract(spans: list[tuple[float, float]], cuts: list[tuple[float, float]]) -> list[tuple[float, float]]:
    for c_lo, c_hi in cuts:
        pieces = []
        for lo, hi in spans:
            pieces += [(lo, min(hi, c_lo)), (max(lo, c_hi), hi)]
        spans = [(lo, hi) for lo, hi in pieces if hi - lo > 1e-6]
    return spans


@dataclass(frozen=True)
class PlanRanges:
    """The ranges a plan is drawn from [m] (defaults: sized like the shipped scenarios)."""

    room: tuple[float, float] = (5.0, 8.0)
    clear: tuple[float, float] = (1.7, 2.4)
    corridor_length: tuple[float, float] = (3.5, 6.0)
    side_room_width: tuple[float, float] = (4.0, 5.0)
    side_room_depth: tuple[float, float] = (4.0, 5.0)
    beyond_side_room: tuple[float, float] = (2.8, 3.8)  # corridor length past the side room
    door: tuple[float, float] = (1.2, 1.8)


def draw_plan(draw: Draw, ranges: PlanRanges, side_room: bool = False) -> tuple[FloorPlan, dict[str, Any]]:
    """A random canonical plan and the parameters drawn (a JSON-ready dict)."""
    rx, ry = draw.uniform(*ranges.room), draw.uniform(*ranges.room)
    clear = draw.uniform(*ranges.clear)
    span = clear + WALL_THICKNESS
    width = draw.uniform(*ranges.side_room_width) if side_room else 0.0
    # A side room lines the corridor's first metres; the corridor goes on beyond it.
    length = mm(width + draw.uniform(*ranges.beyond_side_room)) if side_room else draw.uniform(*ranges.corridor_length)
    y0 = draw.uniform(0.0, ry - span)
    if y0 < _FLUSH:
        y0 = 0.0
    elif ry - span - y0 < _FLUSH:
        y0 = mm(ry - span)
    corridor = Rect(rx, y0, mm(rx + length), mm(y0 + span))
    params: dict[str, Any] = {
        "room_size": [rx, ry],
        "corridor_clear": clear,
        "corridor_length": length,
        "corridor_offset": y0,
    }
    if not side_room:
        return FloorPlan(Rect(0.0, 0.0, rx, ry), corridor), params
    side = draw.choice((1, -1))
    depth = draw.uniform(*ranges.side_room_depth)
    door = draw.uniform(*ranges.door)
    door_lo = draw.uniform(rx + 0.3, rx + width - 0.3 - door)
    line = corridor.y1 if side > 0 else corridor.y0
    room_y = (line, mm(line + depth)) if side > 0 else (mm(line - depth), line)
    plan = FloorPlan(
        Rect(0.0, 0.0, rx, ry),
        corridor,
        Rect(rx, room_y[0], mm(rx + width), room_y[1]),
        Opening(True, line, door_lo, mm(door_lo + door)),
        side,
    )
    params["side_room"] = {"side": "left" if side > 0 else "right", "size": [width, depth], "door": door}
    return plan, params


@dataclass(frozen=True)
class ExitFrame:
    """Turns canonical coordinates (corridor east) into the world frame of the file.

    A canonical point is first shifted by ``-origin`` (so the plan's bounds start at 0),
    then turned by ``EXITS.index(exit)`` quarter turns counter-clockwise and shifted back
    into the positive quadrant; ``size`` is the canonical (shifted) extent [m].
    """

    exit: str
    origin: Vec2
    size: Vec2

    @classmethod
    def for_plan(cls, plan: FloorPlan, exit: str) -> ExitFrame:
        b = plan.bounds()
        return cls(exit, (b.x0, b.y0), (mm(b.width), mm(b.height)))

    @property
    def quarter_turns(self) -> int:
        return EXITS.index(self.exit)

    @property
    def map_size(self) -> Vec2:
        sx, sy = self.size
        return (sx, sy) if self.quarter_turns % 2 == 0 else (sy, sx)

    def point(self, p: tuple[float, ...]) -> Vec2:
        x, y = p[0] - self.origin[0], p[1] - self.origin[1]
        sx, sy = self.size
        k = self.quarter_turns
        out = ((x, y), (sy - y, x), (sx - x, sy - y), (y, sx - x))[k]
        return (mm(out[0]), mm(out[1]))

    def direction(self, v: tuple[float, float]) -> Vec2:
        """A direction (not a point): turned only."""
        c, s = [(1, 0), (0, 1), (-1, 0), (0, -1)][self.quarter_turns]
        return (round(c * v[0] - s * v[1], 6) + 0.0, round(s * v[0] + c * v[1], 6) + 0.0)

    def yaw(self, angle: float) -> float:
        return angle + self.quarter_turns * math.pi / 2
