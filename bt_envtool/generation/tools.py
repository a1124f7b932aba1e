"""What a board must be to resolve an obstruction in a generated building.

The project's own rule decides (:data:`~bt_envtool.skills.affordance.inverse_affordance.OBSTRUCTION_RULES`:
a hole needs the crossing plus 0.15 m of bearing at each edge, a spill the crossing plus
0.05 m each side; both need the wheel track plus 0.05 m each side across), measured
where the corridor's axis crosses the obstruction; the generator adds ``LENGTH_MARGIN``
and ``WIDTH_MARGIN`` so that an intended tool is never borderline, and keeps intended
tools within the ranges the issue asks for. The board rests on a static pedestal whose
top it overhangs by ``MIN_OVERHANG`` on every side (the shipped ``damaged_building``:
a 0.8 x 1.0 m board on a 0.4 x 0.4 m pedestal), so the grippers can pinch its side edges.

Units: metres, radians, kilograms.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from bt_envtool.errors import InvalidCandidate
from bt_envtool.generation.floor import Floor, Obstruction
from bt_envtool.generation.footprints import GRASP, BoardAxis
from bt_envtool.generation.intent import Intent, Task
from bt_envtool.skills.affordance.inverse_affordance import OBSTRUCTION_RULES, AffordanceConfig, lane_extent
from bt_envtool.skills.manipulation.grasp_geometry import BoxEstimate, check_graspable

LENGTH_MARGIN = 0.05  # [m] beyond the affordance rule's minimum length (and short of it for decoys)
WIDTH_MARGIN = 0.05  # [m] beyond its minimum width
MIN_OVERHANG = 0.15  # [m]: a board overhangs its pedestal's top by this on every side
TOOL_LENGTH = (0.8, 1.4)  # [m]
TOOL_WIDTH = (0.75, 0.9)  # [m]
TOOL_MASS = (2.0, 3.0)  # [kg]
THICKNESS = 0.03  # [m]
PEDESTAL_HEIGHT = (0.40, 0.55)  # [m]
_EPS = 1e-6


@dataclass(frozen=True)
class Crossing:
    """Where the corridor axis crosses an obstruction: the wheel lane's span ``length``
    [m], its ``centre`` [m] and the ``heading`` along the corridor [rad]."""

    length: float
    centre: np.ndarray
    heading: float


def crossing_of(floor: Floor, intent: Intent, which: Obstruction) -> Crossing:
    """The affordance rule's crossing of ``which`` along the corridor axis."""
    mouth, end = (np.asarray(p, dtype=float) for p in intent.corridor_axis)
    u = (end - mouth) / np.linalg.norm(end - mouth)
    polygon = np.asarray(floor.obstruction(which).exterior.coords[:-1])
    s0, s1 = lane_extent(polygon, mouth, u, AffordanceConfig().lane_width / 2)
    return Crossing(max(0.0, s1 - s0), mouth + 0.5 * (s0 + s1) * u, math.atan2(u[1], u[0]))


def required_size(kind: str, crossing_length: float) -> tuple[float, float]:
    """(length, width) [m] an intended tool needs, margins included."""
    need = OBSTRUCTION_RULES[kind](crossing_length, AffordanceConfig())
    return need.min_length + LENGTH_MARGIN, need.min_width + WIDTH_MARGIN


def board_problems(floor: Floor, intent: Intent, task: Task) -> Iterator[str]:
    """Why ``task``'s board is not an intended tool for its obstruction (nothing if it is)."""
    obj = floor.defs[task.board]
    axis = BoardAxis.of(obj)
    crossing = crossing_of(floor, intent, (task.kind, task.index))
    need_length, need_width = required_size(task.kind, crossing.length)
    checks = (
        (axis.length < need_length - _EPS, f"is {axis.length:.3f} m long, under the {need_length:.3f} m needed"),
        (axis.width < need_width - _EPS, f"is {axis.width:.3f} m wide, under the {need_width:.3f} m needed"),
        (not _within(axis.length, TOOL_LENGTH), f"length {axis.length:.3f} m is outside {TOOL_LENGTH}"),
        (not _within(axis.width, TOOL_WIDTH), f"width {axis.width:.3f} m is outside {TOOL_WIDTH}"),
        (not _within(obj.mass, TOOL_MASS), f"mass {obj.mass} kg is outside {TOOL_MASS}"),
        (abs(obj.size[2] - THICKNESS) > _EPS, f"is {obj.size[2]} m thick, not {THICKNESS}"),
    )
    for failed, what in checks:
        if failed:
            yield f"{task.board} {what}"
    yield from pedestal_problems(floor, task.board)
    box = BoxEstimate(axis.centre, axis.yaw, axis.length, axis.width, obj.size[2], obj.pose[2] + obj.size[2])
    try:
        check_graspable(box, GRASP)
    except InvalidCandidate as exc:
        yield f"{task.board} cannot be grasped: {exc}"


def pedestal_problems(floor: Floor, board: str) -> Iterator[str]:
    """Why ``board`` does not rest on a fitting pedestal (nothing if it does)."""
    pedestal = floor.pedestal_of(board)
    if pedestal is None:
        yield f"{board} rests on no static pedestal"
        return
    height = floor.defs[pedestal].size[2]
    if not _within(height, PEDESTAL_HEIGHT):
        yield f"{board}'s pedestal is {height} m high, outside {PEDESTAL_HEIGHT}"
    inner = floor.objects[board].buffer(-(MIN_OVERHANG - 1e-3), join_style="mitre")
    if not inner.contains(floor.objects[pedestal]):
        yield f"{board} does not overhang its pedestal by {MIN_OVERHANG} m on every side"


def _within(value: float, bounds: tuple[float, float]) -> bool:
    return bounds[0] - _EPS <= value <= bounds[1] + _EPS
