"""Faults the simulated world injects into a run, never announced to the robot: what they
are and how they are written (``--fault SPEC`` on the command line, or the ``faults:``
list of a scenario file).

=================  ==========================================================================
``slip@carry``     during the carry, a force on the load's far end tears it out of the grip
``nudge@drop``     right after release, the load is pushed 0.15-0.4 m along or across
                   the crossing
``frames:P``       a share ``P`` (0 < P <= 1) of the head camera's frames is lost
``blackout@T:D``   the head camera gives nothing for ``D`` s from simulated time ``T`` s
``stall@dock``     the base's drive is blocked for 3 s while it docks at an object
``crate@path``     a box appears on the floor ahead of the driving robot
=================  ==========================================================================

:func:`parse_fault` reads one SPEC into a :class:`FaultSpec` or raises
:class:`FaultSpecError` with one sentence. The world decides when each fault happens from
what it can observe (``sim_sapien/faults.py``); this module only describes them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

from bt_envtool.errors import UserInputError

FaultKind = Literal["slip", "nudge", "frames", "blackout", "stall", "crate"]

# The event that triggers each fault written kind@event, and the forms SPEC may take.
_EVENT: dict[str, str] = {"slip": "carry", "nudge": "drop", "stall": "dock", "crate": "path"}
FORMS = ("slip@carry", "nudge@drop", "frames:P", "blackout@T:D", "stall@dock", "crate@path")
STALL_DURATION_S = 3.0  # [s] how long stall@dock blocks the drive


class FaultSpecError(UserInputError):
    """A fault SPEC that cannot be read; the message is one sentence."""


@dataclass(frozen=True)
class FaultSpec:
    """One fault to inject.

    Attributes:
        kind: which fault.
        share: ``frames``: the share of frames lost, in (0, 1].
        start_s: ``blackout``: when the camera goes dark [s of simulated time].
        duration_s: ``blackout``: for how long [s]; ``stall``: :data:`STALL_DURATION_S`.
    """

    kind: FaultKind
    share: float = 0.0
    start_s: float = 0.0
    duration_s: float = 0.0

    def __str__(self) -> str:
        if self.kind == "frames":
            return f"frames:{self.share:g}"
        if self.kind == "blackout":
            return f"blackout@{self.start_s:g}:{self.duration_s:g}"
        return f"{self.kind}@{_EVENT[self.kind]}"


def _number(text: str, what: str, spec: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise FaultSpecError(f"fault {spec!r}: {what} must be a number, got {text!r}") from None
    if not math.isfinite(value):
        raise FaultSpecError(f"fault {spec!r}: {what} must be finite, got {text!r}")
    return value


def parse_fault(spec: str) -> FaultSpec:
    """Read one fault SPEC (see the module docstring); :class:`FaultSpecError` if malformed."""
    text = spec.strip()
    forms = ", ".join(FORMS)
    if text.startswith("frames:"):
        share = _number(text.partition(":")[2], "the share of frames lost P", spec)
        if not 0.0 < share <= 1.0:
            raise FaultSpecError(f"fault {spec!r}: the share of frames lost P must lie in (0, 1], got {share:g}")
        return FaultSpec("frames", share=share)
    if text.startswith("blackout@"):
        start, sep, duration = text.partition("@")[2].partition(":")
        if not sep:
            raise FaultSpecError(f"fault {spec!r}: a blackout is written blackout@T:D (start T and duration D in s)")
        t = _number(start, "the blackout's start T [s]", spec)
        d = _number(duration, "the blackout's duration D [s]", spec)
        if t < 0.0 or d <= 0.0:
            raise FaultSpecError(f"fault {spec!r}: the blackout needs T >= 0 and D > 0 seconds, got T {t:g}, D {d:g}")
        return FaultSpec("blackout", start_s=t, duration_s=d)
    kind, sep, event = text.partition("@")
    if kind.partition(":")[0] in ("frames", "blackout"):
        form = "frames:P (P the share of frames lost)" if kind.startswith("frames") else "blackout@T:D"
        raise FaultSpecError(f"fault {spec!r}: it is written {form}")
    if kind in _EVENT:
        if not sep or event != _EVENT[kind]:
            raise FaultSpecError(f"fault {spec!r}: {kind} is written {kind}@{_EVENT[kind]}")
        return FaultSpec(kind, duration_s=STALL_DURATION_S if kind == "stall" else 0.0)  # type: ignore[arg-type]
    raise FaultSpecError(f"unknown fault {spec!r} (faults: {forms})")


__all__ = ["FORMS", "STALL_DURATION_S", "FaultKind", "FaultSpec", "FaultSpecError", "parse_fault"]
