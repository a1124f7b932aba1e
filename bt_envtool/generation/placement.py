"""Putting things into a canonical floor plan: furniture, boards, crates, start and goal.

A :class:`Draft` collects what a family draws, in the canonical frame of
:mod:`~bt_envtool.generation.layout`; :class:`Occupancy` keeps each new thing clear of
what is already there, so most draws pass the fairness checks the first time (those
checks still decide). Boards are drawn as :class:`BoardSpec` (length along ``yaw``),
optionally on a pedestal centred under them.

Units: metres, radians, kilograms.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from shapely.geometry import Point, Polygon, box

from bt_envtool.generation.drawing import Draw, mm
from bt_envtool.generation.footprints import BASE_LOCAL, GRASP, STANDOFF, placed, swept, unit
from bt_envtool.generation.layout import FloorPlan, Rect
from bt_envtool.geometry import rectangle_corners
from bt_envtool.robot_model import PR2_BASE
from bt_envtool.scenario import MapBox, Vec2

_TRIES = 60  # local draws per thing before giving up on it
HANDS_CLEAR = 0.06 + 0.05 + 0.02  # [m]: a board's edges from walls: the hands outside them, a clearance
FURNITURE = ((1.2, 0.6, 0.75), (0.6, 1.2, 1.0), (0.9, 0.9, 0.75), (0.4, 1.0, 1.8), (1.6, 0.8, 0.75))  # desks, shelves


@dataclass
class BoardSpec:
    """A board (and its pedestal's ``(along, across, height)``, or None: on the floor)."""

    length: float
    width: float
    centre: Vec2
    yaw: float
    mass: float
    pedestal: tuple[float, float, float] | None
    role: str  # "tool" or "decoy": recorded in the manifest only

    def polygon(self) -> Polygon:
        return Polygon(rectangle_corners(self.centre, (self.length, self.width), self.yaw))


@dataclass
class CrateSpec:
    """A loose heavy box on the floor."""

    size: tuple[float, float, float]
    centre: Vec2
    yaw: float
    mass: float

    def polygon(self) -> Polygon:
        return Polygon(rectangle_corners(self.centre, self.size[:2], self.yaw))


@dataclass
class Draft:
    """Everything a family has drawn so far (canonical frame)."""

    plan: FloorPlan
    params: dict[str, Any]
    furniture: list[MapBox] = field(default_factory=list)
    boards: list[BoardSpec] = field(default_factory=list)
    crates: list[CrateSpec] = field(default_factory=list)
    holes: list[tuple[Vec2, ...]] = field(default_factory=list)
    spills: list[tuple[Vec2, ...]] = field(default_factory=list)
    start: tuple[float, float, float] = (0.0, 0.0, 0.0)
    goal: Vec2 = (0.0, 0.0)
    tasks: list[tuple[int, str, int]] = field(default_factory=list)  # (board index, kind, obstruction index)
    detour_hole: int | None = None
    occupancy: Occupancy = field(init=False)

    def __post_init__(self) -> None:
        self.occupancy = Occupancy()


class Occupancy:
    """The footprints placed so far; a new one must keep ``clearance`` [m] from them."""

    def __init__(self) -> None:
        self._shapes: list[Polygon] = []

    def fits(self, shape: Polygon, clearance: float) -> bool:
        grown = shape.buffer(clearance, join_style="mitre")
        return not any(grown.intersects(s) for s in self._shapes)

    def add(self, shape: Polygon) -> None:
        self._shapes.append(shape)

    def mark(self) -> int:
        """A mark to :meth:`rollback` to."""
        return len(self._shapes)

    def rollback(self, mark: int) -> None:
        """Forget what was added since ``mark``."""
        del self._shapes[mark:]


def corridor_span(plan: FloorPlan, x0: float, x1: float) -> tuple[Vec2, ...]:
    """A strip of the corridor from x0 to x1, wall line to wall line (a hole or a spill
    that spans the corridor)."""
    c = plan.corridor
    return ((mm(x0), c.y0), (mm(x1), c.y0), (mm(x1), c.y1), (mm(x0), c.y1))


def mouth_zone(plan: FloorPlan, depth: float = 1.8) -> Polygon:
    """The room floor in front of the corridor's mouth, kept free of furniture."""
    c = plan.corridor
    return box(plan.room.x1 - depth, c.y0 - 0.6, plan.room.x1, c.y1 + 0.6)


def place_furniture(draw: Draw, draft: Draft, count: int) -> None:
    """Up to ``count`` map boxes against the room's walls (axis-aligned), clear of the
    corridor's mouth and of each other."""
    inner = draft.plan.room.inner()
    keep_clear = mouth_zone(draft.plan)
    for _ in range(count):
        sx, sy, sz = draw.choice(FURNITURE)
        for _ in range(_TRIES):
            wall = draw.choice(("south", "north", "west", "east"))
            if wall in ("south", "north"):
                x = draw.uniform(inner.x0 + sx / 2, inner.x1 - sx / 2)
                y = mm(inner.y0 + sy / 2 if wall == "south" else inner.y1 - sy / 2)
            else:
                y = draw.uniform(inner.y0 + sy / 2, inner.y1 - sy / 2)
                x = mm(inner.x0 + sx / 2 if wall == "west" else inner.x1 - sx / 2)
            shape = box(x - sx / 2, y - sy / 2, x + sx / 2, y + sy / 2)
            if not shape.intersects(keep_clear) and draft.occupancy.fits(shape, 0.9):
                draft.occupancy.add(shape)
                draft.furniture.append(MapBox((x, y), (sx, sy, sz), 0.0))
                break


def pedestal_for(draw: Draw, length: float, width: float, min_overhang: float) -> tuple[float, float, float]:
    """A pedestal top the board overhangs by at least ``min_overhang`` [m] each side."""
    along = draw.uniform(0.25, max(0.25, length - 2 * min_overhang - 0.01))
    across = draw.uniform(0.25, max(0.25, width - 2 * min_overhang - 0.01))
    return (along, across, draw.uniform(0.40, 0.55))


def stance_room(board: BoardSpec, space: Rect, occupancy: Occupancy) -> Polygon | None:
    """The room the robot needs at one end of the board, if it has it there: the base at
    the grasp stance and on its straight approach, and room to turn at the approach pose,
    inside ``space`` and clear of what is placed. None when neither end has it."""
    inner = box(*space.inner(0.05 + 0.02).as_list())
    turn = PR2_BASE.body_radius + 0.05
    for heading in (board.yaw, board.yaw + math.pi):
        stance = np.asarray(board.centre) - (STANDOFF + board.length / 2) * unit(heading)
        approach = stance - GRASP.approach_distance * unit(heading)
        path = swept(BASE_LOCAL, approach, stance, heading)
        if not (inner.contains(path) and occupancy.fits(path, 0.05)):
            continue
        spot = Point(*approach).buffer(turn)
        if inner.contains(spot) and occupancy.fits(spot, 0.0):
            return path.union(spot)
    return None


def place_board(draw: Draw, draft: Draft, spec: BoardSpec, space: Rect, clearance: float = 0.15) -> BoardSpec | None:
    """``spec`` moved to a random centre and yaw in ``space`` where it fits with room to
    stand at one end, and recorded; None when no such place was found."""
    inner = space.inner(0.05 + clearance)
    for _ in range(_TRIES):
        spec.centre = (draw.uniform(inner.x0, inner.x1), draw.uniform(inner.y0, inner.y1))
        spec.yaw = draw.angle()
        if try_add_board(draft, spec, space, clearance):
            return spec
    return None


def try_add_board(draft: Draft, spec: BoardSpec, space: Rect, clearance: float = 0.15) -> bool:
    """Record ``spec`` where it is if it lies in ``space``, clear, with room at one end."""
    shape = spec.polygon()
    if not box(*space.inner(0.05 + HANDS_CLEAR).as_list()).contains(shape):
        return False
    if not draft.occupancy.fits(shape, clearance):
        return False
    room = stance_room(spec, space, draft.occupancy)
    if room is None:
        return False
    draft.occupancy.add(shape)
    draft.occupancy.add(room)  # kept free for the robot
    draft.boards.append(spec)
    return True


def place_crate(draw: Draw, draft: Draft, crate: CrateSpec, space: Rect, near: Vec2 | None = None) -> bool:
    """Record ``crate`` at ``near`` if given (and it fits), else at a random place in ``space``."""
    inner = space.inner(0.05 + 0.1)
    for _ in range(1 if near is not None else _TRIES):
        if near is None:
            crate.centre = (draw.uniform(inner.x0, inner.x1), draw.uniform(inner.y0, inner.y1))
            crate.yaw = draw.angle()
        shape = crate.polygon()
        if box(*inner.as_list()).contains(shape) and draft.occupancy.fits(shape, 0.1):
            draft.occupancy.add(shape)
            draft.crates.append(crate)
            return True
    return False


def place_start(draw: Draw, draft: Draft) -> bool:
    """A start pose in the room with the base and its turning disc clear."""
    inner = draft.plan.room.inner(0.05 + PR2_BASE.body_radius + 0.05)
    for _ in range(_TRIES):
        x, y, yaw = draw.uniform(inner.x0, inner.x1), draw.uniform(inner.y0, inner.y1), draw.angle()
        spot = placed(BASE_LOCAL, (x, y), yaw).buffer(PR2_BASE.body_radius - PR2_BASE.body_width / 2 + 0.1)
        if draft.occupancy.fits(spot, 0.05):
            draft.occupancy.add(spot)
            draft.start = (x, y, yaw)
            return True
    return False


def place_goal(draw: Draw, draft: Draft, after_x: float, clearance: float = 0.45) -> None:
    """A goal in the corridor past ``after_x`` [m], at least ``clearance`` from its walls."""
    c = draft.plan.corridor.inner()
    lo = mm(after_x)
    draft.goal = (draw.uniform(lo, c.x1 - clearance), draw.uniform(c.y0 + clearance, c.y1 - clearance))


def hole_in_room(draw: Draw, draft: Draft, size: tuple[float, float], keep: float) -> tuple[Vec2, ...] | None:
    """A rectangular hole somewhere on the straight way from the start to the mouth, at
    least ``keep`` [m] from walls and everything placed."""
    start = np.asarray(draft.start[:2])
    mouth = np.array([draft.plan.room.x1, draft.plan.axis_y])
    inner = box(*draft.plan.room.inner(0.05 + keep).as_list())
    for _ in range(_TRIES):
        t = draw.uniform(0.35, 0.75)
        cx, cy = (mm(v) for v in start + t * (mouth - start))
        shape = box(cx - size[0] / 2, cy - size[1] / 2, cx + size[0] / 2, cy + size[1] / 2)
        if inner.contains(shape) and draft.occupancy.fits(shape, keep):
            draft.occupancy.add(shape)
            return tuple((mm(x), mm(y)) for x, y in shape.exterior.coords[:-1])
    return None
