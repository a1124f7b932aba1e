"""Is there a way to carry a board from where it lies to where it must be laid?

A sufficient test, not a planner: it looks for one route made of the simplest physical
moves of the loaded robot (see :mod:`~bt_envtool.generation.footprints`), each checked
with shapely against the obstacles grown by a clearance:

1. from the grasp stance, move straight (heading fixed, the holonomic base may go
   sideways) to a *turn spot*, directly or after backing off first (the spots tried are
   those nearest the exit plan's first line, a few per parallel line);
2. at the turn spot, turn on the spot: the disc swept by the board and hands
   (:attr:`Carry.turn_radius`, plus a margin) must be clear of what the board may not
   touch, the disc swept by the base of what the base may not touch;
3. go straight to the exit plan's first pose, directly or by a straight run-up to it,
   and follow the plan's legs (straight moves, or a turn about the loaded robot's
   middle) to the drop pose, where the board lies centred on the obstruction.

The base may touch no wall, box, object (its own pedestal included), hole or spill still
open; the board and hands no wall, box or other object (they are held above their own
pedestal). Holes and spills lie on the floor, so the board may pass over them.

Units: metres, radians.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import shapely
from shapely.geometry.base import BaseGeometry

from bt_envtool.generation.footprints import BASE_LOCAL, Carry, disc, swept, unit
from bt_envtool.geometry import FloatArray
from bt_envtool.robot_model import PR2_BASE

CARRY_CLEARANCE = 0.05  # [m] kept from every obstacle while carrying
TURN_MARGIN = 0.05  # [m] added to the swept radius of a turn
_SPOT_STEP = 0.2  # [m] grid of candidate turn spots
_SPOT_LIMIT = 40  # candidate turn spots tried per exit plan
_BACK_OFFS = (0.5, 1.0)  # [m]: straight back from the stance before heading for a spot
_RUN_UPS = (0.2, 1.0)  # [m]: straight run-ups to the exit plan's first pose, beyond the board's length
_PIVOT_SHIFTS = (0.0, 0.15, 0.3)  # [m]: a pivot's centre off the corridor axis, toward the door
_PER_LINE = 6  # candidate turn spots tried per line parallel to the exit's first leg


@dataclass(frozen=True)
class Line:
    """A straight move of the base centre from ``a`` to ``b`` at heading ``yaw``."""

    a: FloatArray
    b: FloatArray
    yaw: float


@dataclass(frozen=True)
class Spin:
    """A turn about ``centre``: the board and hands sweep the disc ``radius`` [m], the
    base the disc ``base_radius`` [m] (the board is held above its own pedestal, the
    base is not)."""

    centre: FloatArray
    radius: float
    base_radius: float


Move = Line | Spin


@dataclass(frozen=True)
class ExitPlan:
    """How the loaded robot leaves its turn spot: at ``heading`` straight to ``first``, then
    ``legs`` to the drop pose."""

    name: str
    heading: float
    first: FloatArray
    legs: tuple[Move, ...]


@dataclass
class CarryScene:
    """The obstacles of one carry (each grown by ``CARRY_CLEARANCE``, prepared).

    Args:
        base: what the base may not touch; load: what the board and hands may not touch.
        area: the floor rectangle.
    """

    base: BaseGeometry
    load: BaseGeometry
    area: BaseGeometry

    def __post_init__(self) -> None:
        self.base = self.base.buffer(CARRY_CLEARANCE, join_style="mitre")
        self.load = self.load.buffer(CARRY_CLEARANCE, join_style="mitre")
        for g in (self.base, self.load):
            shapely.prepare(g)

    def move_free(self, carry: Carry, move: Move) -> bool:
        if isinstance(move, Spin):
            if self.base.intersects(disc(move.centre, move.base_radius)):
                return False
            return not self.load.intersects(disc(move.centre, move.radius))
        if self.base.intersects(swept(BASE_LOCAL, move.a, move.b, move.yaw)):
            return False
        return not self.load.intersects(swept(carry.load, move.a, move.b, move.yaw))

    def turn_spots(self, spin: Spin, toward: ExitPlan, stance: FloatArray) -> list[FloatArray]:
        """Points where ``spin`` (its centre ignored) fits, nearest the exit plan's first line."""
        region = self.area.difference(self.load).buffer(-spin.radius)
        region = region.intersection(self.area.difference(self.base).buffer(-spin.base_radius))
        if region.is_empty:
            return []
        x0, y0, x1, y1 = region.bounds
        grid_x, grid_y = np.meshgrid(np.arange(x0, x1 + 1e-9, _SPOT_STEP), np.arange(y0, y1 + 1e-9, _SPOT_STEP))
        xs, ys = grid_x.ravel(), grid_y.ravel()
        inside = shapely.contains_xy(region, xs, ys)
        pts = np.column_stack([xs[inside], ys[inside]])
        if len(pts) == 0:
            return []
        u = unit(toward.heading)
        rel = pts - toward.first
        off_line = np.abs(rel[:, 0] * u[1] - rel[:, 1] * u[0])
        lane = np.round(off_line / _SPOT_STEP)
        order = np.lexsort((np.hypot(*(pts - stance).T), lane))
        rank = np.zeros(len(order), dtype=int)  # rank of each spot within its lane
        for k in range(1, len(order)):
            rank[k] = rank[k - 1] + 1 if lane[order[k]] == lane[order[k - 1]] else 0
        keep = order[rank < _PER_LINE]
        return [pts[i] for i in keep[:_SPOT_LIMIT]]


def find_route(
    scene: CarryScene, carry: Carry, stance: FloatArray, heading: float, plans: tuple[ExitPlan, ...]
) -> list[Move] | None:
    """The first route found (its moves), or None: see the module docstring."""
    turn = Spin(stance, carry.turn_radius + TURN_MARGIN, PR2_BASE.body_radius + TURN_MARGIN)
    for plan in plans:
        tail = [Line(plan.first, plan.first, plan.heading), *plan.legs]
        if not all(scene.move_free(carry, m) for m in tail):
            continue
        for spot in scene.turn_spots(turn, plan, stance):
            spin = Spin(spot, turn.radius, turn.base_radius)
            if not scene.move_free(carry, spin):
                continue
            aheads = _aheads(spot, plan, carry)
            ahead = next((a for a in aheads if all(scene.move_free(carry, m) for m in a)), None)
            if ahead is None:
                continue
            for lead in _leads(stance, heading, spot):
                if all(scene.move_free(carry, m) for m in lead):
                    return [*lead, spin, *ahead, *plan.legs]
    return None


def _aheads(spot: FloatArray, plan: ExitPlan, carry: Carry) -> list[list[Move]]:
    """Ways from a turn spot to the plan's first pose at its heading: straight, or first to
    a point straight behind it, far enough back for the board to clear the way in."""
    out: list[list[Move]] = [[Line(spot, plan.first, plan.heading)]]
    for extra in _RUN_UPS:
        via = plan.first - (carry.front + extra) * unit(plan.heading)
        out.append([Line(spot, via, plan.heading), Line(via, plan.first, plan.heading)])
    return out


def _leads(stance: FloatArray, heading: float, spot: FloatArray) -> list[list[Move]]:
    """Ways from the stance to a turn spot at the grasp heading: straight, or backing off."""
    out: list[list[Move]] = [[Line(stance, spot, heading)]]
    for back in _BACK_OFFS:
        via = stance - back * unit(heading)
        out.append([Line(stance, via, heading), Line(via, spot, heading)])
    return out


def exit_plans(
    carry: Carry,
    axis: tuple[FloatArray, FloatArray],
    drop: FloatArray,
    door: tuple[FloatArray, FloatArray] | None,
) -> tuple[ExitPlan, ...]:
    """The ways out toward ``drop`` (base centre at the drop pose) along the corridor axis.

    Without a door: head along the corridor from the room, through its mouth ``axis[0]``.
    With a door (its centre and the unit vector into the side room): *strafe* out, the
    board already along the corridor, sideways through the door; or *pivot*: drive out
    through the door head first into the corridor and turn there about the loaded
    robot's middle, a point on the axis or a little toward the door (the disc it sweeps
    may bulge into the doorway).
    """
    mouth, end = axis
    u = (end - mouth) / np.linalg.norm(end - mouth)
    heading = math.atan2(u[1], u[0])
    if door is None:
        return (ExitPlan("mouth", heading, mouth, (Line(mouth, drop, heading),)),)
    centre, into = door
    on_axis = mouth + float(np.dot(centre - mouth, u)) * u
    back = carry.middle * u
    inside = centre + (0.05 + carry.half_width + CARRY_CLEARANCE + 0.05) * into - back
    strafe = ExitPlan(
        "strafe", heading, inside, (Line(inside, on_axis - back, heading), Line(on_axis - back, drop, heading))
    )
    out_heading = math.atan2(-into[1], -into[0])
    spin_radii = (carry.pivot_radius + TURN_MARGIN, carry.pivot_base_radius + TURN_MARGIN)
    pivots = tuple(
        ExitPlan(
            f"pivot {shift:g}",
            out_heading,
            on_axis + (shift + carry.middle) * into,
            (Spin(on_axis + shift * into, *spin_radii), Line(on_axis + shift * into - back, drop, heading)),
        )
        for shift in _PIVOT_SHIFTS
    )
    return (strafe, *pivots)
