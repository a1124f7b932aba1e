"""From a canonical draft to the scenario of the file and its intent (world frame).

Turns the draft by its exit direction (:class:`~bt_envtool.generation.layout.ExitFrame`),
names the objects in a shuffled order (``board_a``, its ``pedestal_a``, ..., ``crate_a``)
so that a name says nothing about a board's role, and writes a neutral description of the
known map only (room, corridor, side room, furniture).

Units: metres, radians, kilograms.
"""

from __future__ import annotations

import string
from typing import Any

from bt_envtool.generation.drawing import Draw, mm, rad
from bt_envtool.generation.intent import Door, Intent, Task
from bt_envtool.generation.layout import ExitFrame, Rect
from bt_envtool.generation.placement import BoardSpec, Draft
from bt_envtool.generation.tools import THICKNESS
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
    Wall,
)

BOARD_COLOR = (0.70, 0.55, 0.35)
PEDESTAL_COLOR = (0.35, 0.37, 0.40)
CRATE_COLOR = (0.45, 0.30, 0.20)


def _rect(frame: ExitFrame, r: Rect) -> tuple[float, float, float, float]:
    (ax, ay), (bx, by) = frame.point((r.x0, r.y0)), frame.point((r.x1, r.y1))
    return (min(ax, bx), min(ay, by), max(ax, bx), max(ay, by))


def _board_objects(frame: ExitFrame, letter: str, board: BoardSpec) -> list[SceneObject]:
    x, y = frame.point(board.centre)
    yaw = rad(frame.yaw(board.yaw))
    out = []
    z = 0.0
    if board.pedestal is not None:
        along, across, z = board.pedestal
        out.append(
            SceneObject(f"pedestal_{letter}", (along, across, z), (x, y, 0.0, yaw), color=PEDESTAL_COLOR, static=True)
        )
    size = (board.length, board.width, THICKNESS)
    out.append(SceneObject(f"board_{letter}", size, (x, y, z, yaw), mass=board.mass, color=BOARD_COLOR))
    return out


def _objects(draw: Draw, draft: Draft, frame: ExitFrame) -> tuple[tuple[SceneObject, ...], dict[int, str]]:
    """The objects in file order, and board index -> name."""
    order = draw.shuffled(range(len(draft.boards)))
    objects: list[SceneObject] = []
    names: dict[int, str] = {}
    for letter, i in zip(string.ascii_lowercase, order, strict=False):
        names[i] = f"board_{letter}"
        objects += _board_objects(frame, letter, draft.boards[i])
    for letter, crate in zip(string.ascii_lowercase, draft.crates, strict=False):
        x, y = frame.point(crate.centre)
        pose = (x, y, 0.0, rad(frame.yaw(crate.yaw)))
        objects.append(SceneObject(f"crate_{letter}", crate.size, pose, mass=crate.mass, color=CRATE_COLOR))
    return tuple(objects), names


def _map(draft: Draft, frame: ExitFrame) -> StaticMap:
    walls = tuple(Wall(frame.point(w.start), frame.point(w.end), w.thickness) for w in draft.plan.walls())
    swap = frame.quarter_turns % 2 == 1
    boxes = tuple(
        MapBox(frame.point(b.center), (b.size[1], b.size[0], b.size[2]) if swap else b.size, 0.0)
        for b in draft.furniture
    )
    return StaticMap(size=frame.map_size, walls=walls, boxes=boxes)


def describe(draft: Draft, frame: ExitFrame) -> str:
    """A neutral description of the known map (nothing of what lies unknown in it); room
    sizes are world x by y extents [m] between wall lines."""
    p = draft.plan

    def size(r: Rect) -> str:
        w, h = (r.width, r.height) if frame.quarter_turns % 2 == 0 else (r.height, r.width)
        return f"{w:g} m x {h:g} m"

    text = (
        f"A generated building: a {size(p.room)} room and a corridor {p.clear_width:g} m wide and "
        f"{p.corridor.width:g} m long leaving it to the {frame.exit}"
    )
    if p.side_room is not None and p.door is not None:
        text += f", with a {size(p.side_room)} side room off the corridor behind a {p.door.width:g} m door"
    count = len(draft.furniture)
    text += "." if not count else f". The room has {count} piece{'s' if count > 1 else ''} of furniture."
    return text


def assemble(draw: Draw, draft: Draft, exit: str, name: str, outcome: str) -> tuple[Scenario, Intent, dict[str, Any]]:
    """The world-frame scenario, its intent and the drawn parameters (JSON-ready)."""
    frame = ExitFrame.for_plan(draft.plan, exit)
    objects, names = _objects(draw, draft, frame)
    x, y = frame.point(draft.start[:2])
    scenario = Scenario(
        name=name,
        map=_map(draft, frame),
        robot=RobotStart(x, y, rad(frame.yaw(draft.start[2]))),
        goal=Goal(frame.point(draft.goal), 0.3),
        unknown=UnknownWorld(
            holes=tuple(Hole(tuple(frame.point(p) for p in h)) for h in draft.holes),
            spills=tuple(Spill(tuple(frame.point(p) for p in s)) for s in draft.spills),
            objects=objects,
        ),
        seed=draw.integer(0, 2**31 - 1),
        description=describe(draft, frame),
    )
    intent = _intent(draft, frame, names, outcome)
    boards = [
        {
            "name": names[i],
            "role": b.role,
            "length": b.length,
            "width": b.width,
            "mass": b.mass,
            "pedestal": None if b.pedestal is None else list(b.pedestal),
        }
        for i, b in sorted(enumerate(draft.boards), key=lambda ib: names[ib[0]])
    ]
    params = {**draft.params, "exit": exit, "boards": boards, "crates": len(draft.crates), "intent": intent.to_params()}
    return scenario, intent, params


def _intent(draft: Draft, frame: ExitFrame, names: dict[int, str], outcome: str) -> Intent:
    plan = draft.plan
    c = plan.corridor
    axis: tuple[Vec2, Vec2] = (frame.point((c.x0, plan.axis_y)), frame.point((c.x1, plan.axis_y)))
    door = None
    if plan.door is not None:
        a, b = plan.door.endpoints()
        door = Door(frame.point(a), frame.point(b), frame.direction((0.0, float(plan.side))))
    return Intent(
        outcome=outcome,
        room=_rect(frame, plan.room),
        corridor_axis=axis,
        corridor_clear=mm(plan.clear_width),
        tasks=tuple(Task(names[i], kind, index) for i, kind, index in draft.tasks),
        detour_hole=draft.detour_hole,
        door=door,
        side_room=None if plan.side_room is None else _rect(frame, plan.side_room),
    )
