"""What a generated building is meant to be: its layout and the intended way through.

The generator records this in the manifest (``params["intent"]``) so that the fairness
checks can be re-run from a file and its manifest line alone. The robot never sees it.
Everything is in the world frame of the file. Units: metres.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from bt_envtool.scenario import Vec2

REACHED_GOAL = "reached_goal"
INFEASIBLE = "infeasible_no_object"
OUTCOMES = (REACHED_GOAL, INFEASIBLE)


@dataclass(frozen=True)
class Task:
    """One obstruction the robot must resolve with one board, in the order of ``Intent.tasks``.

    Attributes:
        board: the object's name in ``unknown.objects``.
        kind: ``"hole"`` (bridged) or ``"spill"`` (covered).
        index: the obstruction's index in ``unknown.holes`` or ``unknown.spills``.
    """

    board: str
    kind: str
    index: int


@dataclass(frozen=True)
class Door:
    """A door in the corridor wall: the opening's two ends on the wall line [m], and the
    unit vector from the corridor into the room behind it."""

    a: Vec2
    b: Vec2
    into: Vec2

    @property
    def width(self) -> float:
        return float(((self.b[0] - self.a[0]) ** 2 + (self.b[1] - self.a[1]) ** 2) ** 0.5)

    @property
    def centre(self) -> Vec2:
        return ((self.a[0] + self.b[0]) / 2, (self.a[1] + self.b[1]) / 2)


@dataclass(frozen=True)
class Intent:
    """The layout and intended solution of one generated scenario.

    Attributes:
        outcome: the intended outcome, one of :data:`OUTCOMES`.
        room: the main room's wall-line rectangle ``(x_min, y_min, x_max, y_max)`` [m].
        corridor_axis: the corridor's centre line, from its mouth to its end wall [m].
        corridor_clear: its clear width between the wall faces [m].
        tasks: the obstructions to resolve, in order, each with its board.
        detour_hole: the index of a hole meant to be driven around, or None.
        door: the side room's door, or None; side_room: its wall-line rectangle.
    """

    outcome: str
    room: tuple[float, float, float, float]
    corridor_axis: tuple[Vec2, Vec2]
    corridor_clear: float
    tasks: tuple[Task, ...] = ()
    detour_hole: int | None = None
    door: Door | None = None
    side_room: tuple[float, float, float, float] | None = None

    def __post_init__(self) -> None:
        if self.outcome not in OUTCOMES:
            raise ValueError(f"intended outcome must be one of {OUTCOMES}, got {self.outcome!r}")

    def to_params(self) -> dict[str, Any]:
        """A JSON-ready dict (the outcome is left out: the manifest has it on its own)."""
        out: dict[str, Any] = {
            "room": list(self.room),
            "corridor_axis": [list(p) for p in self.corridor_axis],
            "corridor_clear": self.corridor_clear,
            "tasks": [{"board": t.board, "kind": t.kind, "index": t.index} for t in self.tasks],
        }
        if self.detour_hole is not None:
            out["detour_hole"] = self.detour_hole
        if self.door is not None:
            out["door"] = {"a": list(self.door.a), "b": list(self.door.b), "into": list(self.door.into)}
        if self.side_room is not None:
            out["side_room"] = list(self.side_room)
        return out

    @classmethod
    def from_params(cls, outcome: str, params: Mapping[str, Any]) -> Intent:
        """Read :meth:`to_params` output back (``params`` is the ``intent`` entry)."""

        def vec(v: Any) -> Vec2:
            return (float(v[0]), float(v[1]))

        door = params.get("door")
        side_room = params.get("side_room")
        axis = params["corridor_axis"]
        return cls(
            outcome=outcome,
            room=tuple(float(v) for v in params["room"]),  # type: ignore[arg-type]
            corridor_axis=(vec(axis[0]), vec(axis[1])),
            corridor_clear=float(params["corridor_clear"]),
            tasks=tuple(Task(str(t["board"]), str(t["kind"]), int(t["index"])) for t in params.get("tasks", ())),
            detour_hole=None if params.get("detour_hole") is None else int(params["detour_hole"]),
            door=None if door is None else Door(vec(door["a"]), vec(door["b"]), vec(door["into"])),
            side_room=None if side_room is None else tuple(float(v) for v in side_room),  # type: ignore[arg-type]
        )
