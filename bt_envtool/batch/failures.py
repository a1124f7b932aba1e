"""Why an episode failed: its error code and the failing behaviour.

The run report's ``failure`` field (``{"behaviour": ..., "code": ...}``) says so when the
tree ended the run with a coded failure; the batch writes the same field for episodes it
ended itself (``episode_timeout``, ``worker_crashed``, ...). Otherwise the code is read
from the report's ``reason`` sentence, whose forms the runner and the tree write:

* ``RelaxedPlan failed with goal_occupied: ...`` (a behaviour's coded failure);
* ``no object can resolve the obstruction (exploration_exhausted: ...)``;
* ``ValueError in behaviour 'PlanCarry' (PlanCarry) while ticking ...`` (an exception);
* ``the robot lost its support ...``, ``the simulated time limit of 900 s ...``,
  ``the base drove into the static map ...``, ``interrupted by the user ...``.

A reason none of these match falls back to the outcome as the code.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

# The code of an episode that reached the goal in a scenario built to be infeasible.
UNEXPECTED_SUCCESS = "unexpected_reached_goal"

_CODED = re.compile(r"^(?P<behaviour>.+?) failed with (?P<code>[a-z][a-z0-9_]*)(?::|$)")
_INFEASIBLE = re.compile(r"^no object can resolve the obstruction \((?P<code>[a-z][a-z0-9_]*)\b")
_EXCEPTION = re.compile(r"^(?P<code>[A-Za-z_][\w.]*) in behaviour '(?P<behaviour>[^']*)'")
_BARE_EXCEPTION = re.compile(r"^(?P<code>[A-Z]\w*(?:Error|Exception|Exit|Interrupt)) while ")
_PHRASES = (
    ("the robot lost its support", "fell"),
    ("the simulated time limit", "sim_time_limit"),
    ("the base drove into the static map", "drove_into_static_map"),
    ("interrupted by the user", "interrupted"),
    ("the tree failed without giving an outcome", "no_outcome"),
    ("no branch of solve could make progress", "no_error_code"),
)


@dataclass(frozen=True)
class FailureClass:
    """An episode's failure: ``code`` (machine-readable) and the failing ``behaviour`` (None
    when no behaviour is to blame: a fall, a timeout, a crashed worker)."""

    code: str
    behaviour: str | None = None

    def label(self) -> str:
        return self.code if self.behaviour is None else f"{self.code} ({self.behaviour})"


def classify_reason(outcome: str, reason: str) -> FailureClass:
    """The failure a report's ``reason`` sentence names (see the module docstring)."""
    text = reason.strip()
    for pattern in (_CODED, _EXCEPTION):
        match = pattern.match(text)
        if match:
            return FailureClass(match["code"], match["behaviour"] or None)
    for pattern in (_INFEASIBLE, _BARE_EXCEPTION):
        match = pattern.match(text)
        if match:
            return FailureClass(match["code"])
    lowered = text.lower()
    for phrase, code in _PHRASES:
        if lowered.startswith(phrase):
            return FailureClass(code)
    return FailureClass(outcome or "unknown")


def classify(record: Mapping[str, Any]) -> FailureClass:
    """The failure of one results line (or run report): its ``failure`` field when
    present, else what its ``reason`` names."""
    failure = record.get("failure")
    if isinstance(failure, Mapping) and failure.get("code"):
        behaviour = failure.get("behaviour")
        return FailureClass(str(failure["code"]), None if behaviour is None else str(behaviour))
    return classify_reason(str(record.get("outcome", "")), str(record.get("reason") or ""))


def is_failure(record: Mapping[str, Any]) -> bool:
    """Whether an episode counts as a failure: a labelled one that did not end as intended,
    an unlabelled one that did not reach the goal."""
    correct = record.get("correct")
    if correct is not None:
        return not correct
    return record.get("outcome") != "reached_goal"


def failure_of(record: Mapping[str, Any]) -> FailureClass:
    """The class a failed episode is grouped under; an unexpected success has its own."""
    if record.get("outcome") == "reached_goal":
        return FailureClass(UNEXPECTED_SUCCESS)
    return classify(record)
