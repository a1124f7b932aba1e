"""The families of generated buildings (issue 11), each a draw in the canonical frame.

Every family draws a room and a corridor (:func:`~bt_envtool.generation.layout.draw_plan`),
a start in the room and a goal in the corridor beyond what is in the way:

=============  =============================================================  ==================
family         what is drawn                                                  intended outcome
=============  =============================================================  ==================
bridge         a hole 0.3-0.6 m long spanning the corridor wall to wall; one  reached_goal
               board that bridges it on a pedestal anywhere in the room
spill          the same with an oil spill to cover                            reached_goal
detour         a hole with a way round it (beside it in the corridor, or in   reached_goal
               the room on the way to the corridor); no tool needed
sequence       a spill, then a hole further along, a board for each           reached_goal
clutter        a bridge with furniture and decoys: short boards on            reached_goal
               pedestals, a 40 kg crate, a long board flat on the floor;
               the tool's one end close to a wall or the crate
side_room      a bridge whose board lies in a room off the corridor, behind   reached_goal
               a door 1.2-1.8 m wide
unsolvable     a hole whose boards are all too short, or whose only long      infeasible_no_object
               board lies flat on the floor
=============  =============================================================  ==================

A draw that cannot place something raises :class:`Redraw`; the generator then draws the
whole scenario again. Units: metres, radians, kilograms.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from bt_envtool.generation.drawing import Draw, mm, rad
from bt_envtool.generation.intent import INFEASIBLE, REACHED_GOAL
from bt_envtool.generation.layout import WALL_THICKNESS, PlanRanges, Rect, draw_plan
from bt_envtool.generation.placement import (
    BoardSpec,
    CrateSpec,
    Draft,
    corridor_span,
    hole_in_room,
    mouth_zone,
    pedestal_for,
    place_board,
    place_crate,
    place_furniture,
    place_goal,
    place_start,
    try_add_board,
)
from bt_envtool.generation.tools import LENGTH_MARGIN, MIN_OVERHANG, TOOL_LENGTH, TOOL_MASS, TOOL_WIDTH, required_size

OBSTRUCTION_LENGTH = (0.3, 0.6)  # [m] along the corridor
BEFORE = 1.0  # [m]: an obstruction's near edge at least this far into the corridor
AFTER = 1.3  # [m] of corridor at least beyond its far edge (room for the goal)
GOAL_BEYOND = 0.7  # [m]: the goal at least this far past the last obstruction
SIDE_ROOM_CLEAR = (2.0, 2.4)  # [m]: the corridor beside a side room
SHORT_MIN = 0.58  # [m]: the smallest decoy board (its pedestal still fits under it)
UNSOLVABLE_HOLE = (0.4, 0.6)  # [m]: long enough for boards clearly too short yet on pedestals


class Redraw(Exception):
    """This draw cannot be completed; draw the scenario again."""


def _setup(draw: Draw, ranges: PlanRanges | None = None, side_room: bool = False, furniture: int = 2) -> Draft:
    plan, params = draw_plan(draw, ranges or PlanRanges(), side_room)
    draft = Draft(plan, params)
    place_furniture(draw, draft, draw.integer(0, furniture))
    draft.params["furniture"] = len(draft.furniture)
    if not place_start(draw, draft):
        raise Redraw("no free start")
    return draft


def _tool(draw: Draw, kind: str, crossing: float, longest: float = TOOL_LENGTH[1], pedestal: bool = True) -> BoardSpec:
    """A board that resolves a ``kind`` crossing ``crossing`` [m] long, with margins."""
    need_length, need_width = required_size(kind, crossing)
    width = draw.uniform(max(TOOL_WIDTH[0], need_width), TOOL_WIDTH[1])
    low = max(TOOL_LENGTH[0], need_length, width + 0.05)
    if low > longest:
        raise Redraw(f"no board length in [{low:.2f}, {longest:.2f}] m")
    length = draw.uniform(low, longest)
    stand = pedestal_for(draw, length, width, MIN_OVERHANG) if pedestal else None
    return BoardSpec(length, width, (0.0, 0.0), 0.0, draw.uniform(*TOOL_MASS), stand, "tool")


def _short(draw: Draw, kind: str, crossing: float) -> BoardSpec:
    """A board on a pedestal clearly too short for the crossing, either way round."""
    top = required_size(kind, crossing)[0] - 2 * LENGTH_MARGIN - 0.01
    if top < SHORT_MIN:
        raise Redraw("the obstruction is too short for a short decoy")
    length = draw.uniform(SHORT_MIN, top)
    width = draw.uniform(SHORT_MIN, length)
    stand = pedestal_for(draw, length, width, MIN_OVERHANG)
    return BoardSpec(length, width, (0.0, 0.0), 0.0, draw.uniform(1.0, 2.0), stand, "decoy")


def _span(
    draw: Draw, draft: Draft, kind: str, lengths: tuple[float, float] = OBSTRUCTION_LENGTH
) -> tuple[float, float]:
    """An obstruction across the corridor: its near edge x [m] and length [m]."""
    c = draft.plan.corridor
    length = draw.uniform(*lengths)
    x0 = draw.uniform(c.x0 + BEFORE, c.x1 - length - AFTER)
    (draft.holes if kind == "hole" else draft.spills).append(corridor_span(draft.plan, x0, x0 + length))
    draft.params[kind] = {"length": length, "offset": mm(x0 - c.x0)}
    return x0, length


def _place(draw: Draw, draft: Draft, board: BoardSpec, space: Rect) -> int:
    if place_board(draw, draft, board, space) is None:
        raise Redraw(f"no place for a {board.length:.2f} m board")
    return len(draft.boards) - 1


def draw_obstructed(draw: Draw, kind: str) -> Draft:
    """``bridge`` (kind ``"hole"``) and ``spill`` (``"spill"``)."""
    draft = _setup(draw)
    x0, length = _span(draw, draft, kind)
    draft.tasks.append((_place(draw, draft, _tool(draw, kind, length), draft.plan.room), kind, 0))
    place_goal(draw, draft, x0 + length + GOAL_BEYOND)
    return draft


def draw_detour(draw: Draw) -> Draft:
    """``detour``: a hole beside a gap in the corridor, or one in the room to drive round."""
    draft = _setup(draw)
    plan, c = draft.plan, draft.plan.corridor
    after = c.x0 + 0.8
    if draw.chance(0.5):
        gap = draw.uniform(1.05, min(1.4, plan.clear_width - 0.4))
        length = draw.uniform(0.4, 0.9)
        x0 = draw.uniform(c.x0 + BEFORE, c.x1 - length - AFTER)
        across = plan.clear_width + WALL_THICKNESS / 2 - gap  # from the wall line to the gap
        y0, y1 = (c.y0, mm(c.y0 + across)) if draw.chance(0.5) else (mm(c.y1 - across), c.y1)
        x1 = mm(x0 + length)
        draft.holes.append(((x0, y0), (x1, y0), (x1, y1), (x0, y1)))
        draft.params["detour"] = {"where": "corridor", "gap": gap, "length": length, "offset": mm(x0 - c.x0)}
        after = x0 + length + GOAL_BEYOND
    else:
        size = (draw.uniform(0.5, 1.2), draw.uniform(0.5, 1.5))
        hole = hole_in_room(draw, draft, size, keep=1.05)
        if hole is None:
            raise Redraw("no room for a hole to drive round")
        draft.holes.append(hole)
        draft.params["detour"] = {"where": "room", "size": list(size)}
    draft.detour_hole = 0
    if draw.chance(0.5):  # a board nobody needs
        board = _tool(draw, "hole", draw.uniform(*OBSTRUCTION_LENGTH))
        board.role = "decoy"
        _place(draw, draft, board, plan.room)
    place_goal(draw, draft, after)
    return draft


def draw_sequence(draw: Draw) -> Draft:
    """``sequence``: a spill, then a hole further along; a board for each."""
    draft = _setup(draw, PlanRanges(corridor_length=(5.8, 7.5)))
    c = draft.plan.corridor
    spill, hole = draw.uniform(*OBSTRUCTION_LENGTH), draw.uniform(*OBSTRUCTION_LENGTH)
    cover, bridge = _tool(draw, "spill", spill), _tool(draw, "hole", hole)
    s0 = mm(c.x0 + draw.uniform(BEFORE, BEFORE + 0.8))
    first = s0 + spill / 2 + (cover.length + bridge.length) / 2 + 0.15 - hole / 2
    h0 = draw.uniform(first, c.x1 - hole - AFTER)
    draft.spills.append(corridor_span(draft.plan, s0, s0 + spill))
    draft.holes.append(corridor_span(draft.plan, h0, h0 + hole))
    draft.params["spill"] = {"length": spill, "offset": mm(s0 - c.x0)}
    draft.params["hole"] = {"length": hole, "offset": mm(h0 - c.x0)}
    draft.tasks.append((_place(draw, draft, cover, draft.plan.room), "spill", 0))
    draft.tasks.append((_place(draw, draft, bridge, draft.plan.room), "hole", 0))
    place_goal(draw, draft, h0 + hole + GOAL_BEYOND)
    return draft


def _tool_near(draw: Draw, draft: Draft, tool: BoardSpec, where: str) -> None:
    """Put the tool with one end 0.15-0.45 m from a wall (``where == "wall"``) or from a
    40 kg crate placed there (``"crate"``)."""
    room = draft.plan.room
    inner = room.inner()
    for _ in range(40):
        gap = draw.uniform(0.15, 0.45)
        if where == "wall":
            side = draw.choice(((0.0, -1.0), (0.0, 1.0), (-1.0, 0.0)))  # south, north, west walls
            normal = np.array(side)
            tool.yaw = rad(math.atan2(-normal[1], -normal[0]) + draw.angle(-0.5, 0.5))
            u = np.array([math.cos(tool.yaw), math.sin(tool.yaw)])
            cross = abs(float(u[0] * normal[1] - u[1] * normal[0]))
            reach = tool.length / 2 * abs(float(u @ normal)) + tool.width / 2 * cross  # extent toward the wall
            along = draw.uniform(0.2, 0.8)
            face = np.array([inner.x0 + along * (inner.x1 - inner.x0), inner.y0 + along * (inner.y1 - inner.y0)])
            face = np.where(normal > 0, [inner.x1, inner.y1], np.where(normal < 0, [inner.x0, inner.y0], face))
            tool.centre = (mm(face[0] - normal[0] * (gap + reach)), mm(face[1] - normal[1] * (gap + reach)))
            if try_add_board(draft, tool, room):
                draft.params["tool_near"] = {"what": "wall", "gap": gap}
                return
        else:
            inner = room.inner(0.05 + tool.length / 2)
            tool.centre, tool.yaw = (draw.uniform(inner.x0, inner.x1), draw.uniform(inner.y0, inner.y1)), draw.angle()
            edge = draw.uniform(0.5, 0.7)
            u = np.array([math.cos(tool.yaw), math.sin(tool.yaw)]) * draw.choice((1.0, -1.0))
            at = np.asarray(tool.centre) + u * (tool.length / 2 + gap + edge / 2)
            crate = CrateSpec((edge, edge, draw.uniform(0.45, 0.6)), (mm(at[0]), mm(at[1])), tool.yaw, 40.0)
            mark = draft.occupancy.mark()
            if place_crate(draw, draft, crate, room, near=crate.centre):
                if try_add_board(draft, tool, room):
                    draft.params["tool_near"] = {"what": "crate", "gap": gap}
                    return
                draft.occupancy.rollback(mark)
                draft.crates.pop()
    raise Redraw(f"no place for the tool near a {where}")


def draw_clutter(draw: Draw) -> Draft:
    """``clutter``: a bridge among furniture and decoys."""
    draft = _setup(draw, PlanRanges(room=(6.0, 8.0)), furniture=4)
    while len(draft.furniture) < 2:
        place_furniture(draw, draft, 1)
    draft.params["furniture"] = len(draft.furniture)
    x0, length = _span(draw, draft, "hole")
    room = draft.plan.room
    tool = _tool(draw, "hole", length)
    where = draw.choice(("wall", "crate", "free"))
    if where == "free":
        _place(draw, draft, tool, room)
    else:
        _tool_near(draw, draft, tool, where)
    draft.tasks.append((len(draft.boards) - 1, "hole", 0))
    draft.occupancy.add(mouth_zone(draft.plan, depth=2.6))  # the decoys leave the way out free
    if not draft.crates:
        edge = draw.uniform(0.5, 0.7)
        if not place_crate(draw, draft, CrateSpec((edge, edge, draw.uniform(0.45, 0.6)), (0, 0), 0.0, 40.0), room):
            raise Redraw("no place for the crate")
    if length + 0.3 - 2 * LENGTH_MARGIN - 0.01 >= SHORT_MIN:
        for _ in range(draw.integer(1, 2)):
            _place(draw, draft, _short(draw, "hole", length), room)
    flat = _tool(draw, "hole", length, pedestal=False)
    flat.role = "decoy"
    _place(draw, draft, flat, room)
    place_goal(draw, draft, x0 + length + GOAL_BEYOND)
    return draft


def draw_side_room(draw: Draw) -> Draft:
    """``side_room``: the only board lies in a room off the corridor, behind a door."""
    # A loaded robot leaves the door head first and turns about its middle in the corridor
    # (or, with a wide door, slides out sideways): both need the wider corridors.
    draft = _setup(draw, PlanRanges(clear=SIDE_ROOM_CLEAR), side_room=True)
    plan = draft.plan
    assert plan.side_room is not None
    c = plan.corridor
    length = draw.uniform(*OBSTRUCTION_LENGTH)
    x0 = draw.uniform(plan.side_room.x1 + 0.3, c.x1 - length - AFTER)
    draft.holes.append(corridor_span(plan, x0, x0 + length))
    draft.params["hole"] = {"length": length, "offset": mm(x0 - c.x0)}
    low = max(TOOL_LENGTH[0], required_size("hole", length)[0])
    tool = _tool(draw, "hole", length, longest=min(TOOL_LENGTH[1], low + 0.25))
    draft.tasks.append((_place(draw, draft, tool, plan.side_room), "hole", 0))
    place_goal(draw, draft, x0 + length + GOAL_BEYOND)
    return draft


def draw_unsolvable(draw: Draw) -> Draft:
    """``unsolvable``: every board too short, or the only long one flat on the floor."""
    draft = _setup(draw)
    x0, length = _span(draw, draft, "hole", UNSOLVABLE_HOLE)
    room = draft.plan.room
    flat = draw.chance(0.5)
    draft.params["variant"] = "flat" if flat else "short"
    if flat:
        board = _tool(draw, "hole", length, pedestal=False)
        board.role = "decoy"
        _place(draw, draft, board, room)
    for _ in range(draw.integer(0 if flat else 1, 2 if flat else 3)):
        _place(draw, draft, _short(draw, "hole", length), room)
    place_goal(draw, draft, x0 + length + GOAL_BEYOND)
    return draft


FAMILY_DRAWS: dict[str, tuple[Callable[[Draw], Draft], str]] = {
    "bridge": (lambda d: draw_obstructed(d, "hole"), REACHED_GOAL),
    "spill": (lambda d: draw_obstructed(d, "spill"), REACHED_GOAL),
    "detour": (draw_detour, REACHED_GOAL),
    "sequence": (draw_sequence, REACHED_GOAL),
    "clutter": (draw_clutter, REACHED_GOAL),
    "side_room": (draw_side_room, REACHED_GOAL),
    "unsolvable": (draw_unsolvable, INFEASIBLE),
}
"""Family name -> (its draw, its intended outcome), in the issue's order."""
