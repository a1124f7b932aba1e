"""What a run decided, for the report to explain it: every candidate perceived and its
verdict (:class:`CandidateLog`), and every tool-use attempt with the steps it took and how
it ended (:class:`AttemptLog`).

Both are fed after every tick by :class:`~bt_envtool.app.report.RunRecorder` from the
blackboard (``/perception/candidates``, ``/manipulation/candidate_verdicts``,
``/manipulation/placements``, ``/task/tool_use_attempts``, ``/task/error``, ...) and from
the tree's snapshot visitor (which behaviours were ticked, with their status). They change
nothing; behaviours only publish what they already decide.

Report entries (JSON-ready; lengths [m], angles [rad], times [s] of simulated time):

* a candidate: ``id``; ``size`` [length, width, thickness]; ``pose`` [x, y, yaw] of its
  top face's centre (the latest estimate while it was present); ``top_height_m``;
  ``rests_on``; ``views``; ``first_seen`` {``t``, ``xy`` where it was, ``robot`` [x, y,
  yaw]}; ``verdict`` and ``verdict_detail`` (:data:`NOT_JUDGED` when no object search
  needed it; ``used`` for a placed one); ``judged_for`` (the obstruction id or null);
  ``placed_at`` (a used one's drivable region where it was placed, [[x, y], ...], else null).
* an attempt: ``number``; ``obstruction`` {``id``, ``kind``}; ``needed`` {``min_length_m``,
  ``min_width_m``}; ``objects`` (candidate ids SuitableCandidateKnown? chose, in order) and
  ``object`` (the last);
  ``started_t``; ``steps`` [{``t``, ``behaviour``, ``status``}]: the leaves of the tool-use
  loop it reached, in order (a leaf ticked on consecutive ticks is one step with its latest
  status); ``regrasps`` (how often it put the object down to grasp it again); ``ended``
  {``t``, ``result``: ``success`` | ``failed`` | ``interrupted`` | ``unfinished``, and for
  a failure ``code``, ``message``, ``source``}.
"""

from __future__ import annotations

import uuid
from dataclasses import dataclass, field
from typing import Any

from py_trees.behaviour import Behaviour
from py_trees.common import Status

from bt_envtool.behaviours import keys
from bt_envtool.behaviours.tool_use import DeclareInfeasible, RecoverableFailure, SuitableCandidateKnown
from bt_envtool.geometry import Pose2D
from bt_envtool.skills.affordance.inverse_affordance import AffordanceQuery
from bt_envtool.skills.perception.observations import Candidate

NOT_JUDGED = "not_judged"
USED = "used"
# Verdicts that are no rejection (the rest are: the printed summary lists those).
NOT_REJECTIONS = frozenset({USED, "chosen", "not_chosen", NOT_JUDGED})
TOOL_USE_LOOP = "ToolUseLoop"  # the subtree whose leaves are an attempt's steps
REGRASP_STEP = "PutDownToRegrasp"  # an attempt's regrasps: this step's successes
MAX_STEPS = 400  # per attempt; beyond, steps are counted, not listed


def _r(value: float, digits: int = 3) -> float:
    return float(round(float(value), digits))


@dataclass
class _Seen:
    latest: Candidate
    first_t: float
    first_xy: tuple[float, float]
    robot: tuple[float, float, float] | None


@dataclass
class CandidateLog:
    """Every candidate that was ever present, with its latest estimate and first sighting."""

    seen: dict[int, _Seen] = field(default_factory=dict)

    def update(self, stamp: float, candidates: list[Candidate], robot: Pose2D | None) -> None:
        where = None if robot is None else (robot.x, robot.y, robot.yaw)
        for c in candidates:
            known = self.seen.get(c.candidate_id)
            if known is None:
                self.seen[c.candidate_id] = _Seen(c, stamp, c.center_xy, where)
            else:
                known.latest = c

    def section(
        self,
        verdicts: dict[int, keys.Verdict],
        placements: tuple[keys.Placement, ...],
        kinds: dict[int, str],
    ) -> list[dict[str, Any]]:
        """The report's ``candidates`` (see the module docstring), by id."""
        placed = {p.candidate_id: p for p in placements}
        out = []
        for cid in sorted(self.seen):
            s = self.seen[cid]
            c = s.latest
            verdict, detail, judged_for = NOT_JUDGED, "no object search needed it while it was known", None
            placed_at = None
            if cid in placed:
                p = placed[cid]
                verdict, judged_for = USED, p.obstruction_id
                detail = f"placed across {kinds.get(p.obstruction_id or -1, 'obstruction')} {p.obstruction_id}"
                placed_at = [[_r(px), _r(py)] for px, py in p.polygon]
            elif cid in verdicts:
                v = verdicts[cid]
                verdict, detail, judged_for = v.code, v.detail, v.obstruction_id
            out.append(
                {
                    "id": cid,
                    "size": [_r(c.length), _r(c.width), _r(c.thickness)],
                    "pose": [_r(c.center_xy[0]), _r(c.center_xy[1]), _r(c.yaw)],
                    "top_height_m": _r(c.top_height),
                    "rests_on": c.rests_on,
                    "views": c.views,
                    "first_seen": {
                        "t": _r(s.first_t, 2),
                        "xy": [_r(s.first_xy[0]), _r(s.first_xy[1])],
                        "robot": None if s.robot is None else [_r(v) for v in s.robot],
                    },
                    "verdict": verdict,
                    "verdict_detail": detail,
                    "judged_for": judged_for,
                    "placed_at": placed_at,
                }
            )
        return out


@dataclass
class _Attempt:
    number: int
    obstruction_id: int | None
    needed: dict[str, float] | None
    started_t: float
    start_tick: int
    objects: list[int] = field(default_factory=list)
    steps: list[dict[str, Any]] = field(default_factory=list)
    steps_dropped: int = 0
    ended: dict[str, Any] | None = None
    _open: dict[uuid.UUID, int] = field(default_factory=dict)  # leaves ticked last tick -> their step

    def record_steps(self, stamp: float, reached: list[tuple[Behaviour, Status]]) -> None:
        now: dict[uuid.UUID, int] = {}
        for behaviour, status in reached:
            index = self._open.get(behaviour.id)
            if index is not None:
                self.steps[index]["status"] = str(status.value)
            elif len(self.steps) < MAX_STEPS:
                index = len(self.steps)
                self.steps.append({"t": _r(stamp, 2), "behaviour": behaviour.name, "status": str(status.value)})
            else:
                self.steps_dropped += 1
                continue
            now[behaviour.id] = index
        self._open = now

    def close(self, stamp: float, result: str, error: keys.TaskError | None = None) -> None:
        if self.ended is not None:
            return
        self.ended = {"t": _r(stamp, 2), "result": result}
        if error is not None:
            self.ended.update(code=str(error.code), message=error.message, source=error.source)


@dataclass
class AttemptLog:
    """Tool-use attempts: opened when ``/task/tool_use_attempts`` rises, ended by a
    placement (success), by the tree judging the failure (RecoverableFailure? or
    DeclareInfeasible ticked: failed, with the attempt's error) or by the next attempt
    (interrupted); one still open when the run ends is unfinished."""

    attempts: list[_Attempt] = field(default_factory=list)
    loop_leaves: frozenset[uuid.UUID] = frozenset()
    _count: int = 0
    _placements: int = 0

    def watch(self, root: Behaviour) -> None:
        """Take the leaves of the tool-use loop (the subtree named :data:`TOOL_USE_LOOP`)."""
        for node in root.iterate():
            if node.name == TOOL_USE_LOOP:
                self.loop_leaves = frozenset(n.id for n in node.iterate() if not n.children)
                return

    def update(self, stamp: float, get: Any, visited: list[tuple[Behaviour, Status]]) -> None:
        """After a tick: ``get(key, default)`` reads the blackboard, ``visited`` is every
        behaviour ticked this tick with its status, in tick order."""
        count = int(get(keys.TOOL_USE_ATTEMPTS, 0))
        tick = int(get(keys.TICK, 0))
        if count > self._count:
            if self.attempts:
                self.attempts[-1].close(stamp, "interrupted")
            query: AffordanceQuery | None = get(keys.QUERY)
            needed = (
                None if query is None else {"min_length_m": _r(query.min_length), "min_width_m": _r(query.min_width)}
            )
            self.attempts.append(_Attempt(count, get(keys.OBSTRUCTION_ID), needed, stamp, tick))
            self._count = count
        if not self.attempts:
            return
        current = self.attempts[-1]
        chose = any(isinstance(b, SuitableCandidateKnown) for b, _ in visited)  # the target is this tick's
        target = get(keys.TARGET_CANDIDATE_ID) if chose else None
        if current.ended is None and target is not None and (not current.objects or current.objects[-1] != target):
            current.objects.append(int(target))
        current.record_steps(stamp, [(b, s) for b, s in visited if b.id in self.loop_leaves])
        placements = len(tuple(get(keys.PLACEMENTS, ())))
        if placements > self._placements:
            self._placements = placements
            current.close(stamp, "success")
        if any(isinstance(b, RecoverableFailure | DeclareInfeasible) for b, _ in visited):
            error = keys.relevant_error(get(keys.ERROR), tick, current.start_tick)
            current.close(stamp, "failed", error)

    def section(self, kinds: dict[int, str], end_t: float, outcome: str) -> list[dict[str, Any]]:
        """The report's ``attempts`` (see the module docstring); one still open when the
        run ended at ``end_t`` [s] with ``outcome`` is ``unfinished``."""
        out = []
        for a in self.attempts:
            entry: dict[str, Any] = {
                "number": a.number,
                "obstruction": {"id": a.obstruction_id, "kind": kinds.get(a.obstruction_id or -1)},
                "needed": a.needed,
                "objects": list(a.objects),
                "object": a.objects[-1] if a.objects else None,
                "started_t": _r(a.started_t, 2),
                "steps": list(a.steps),
                "regrasps": sum(1 for s in a.steps if s["behaviour"] == REGRASP_STEP and s["status"] == "SUCCESS"),
                "ended": a.ended or {"t": _r(end_t, 2), "result": "unfinished", "run_outcome": outcome},
            }
            if a.steps_dropped:
                entry["steps_not_listed"] = a.steps_dropped
            out.append(entry)
        return out


def rejected_lines(candidates: list[dict[str, Any]]) -> list[str]:
    """One line per rejected candidate, for the printed summary."""
    lines = []
    for c in candidates:
        if c["verdict"] in NOT_REJECTIONS:
            continue
        length, width, _ = c["size"]
        x, y, _ = c["pose"]
        first, *more = str(c["verdict_detail"]).split("; also ")
        also = f" (also {', '.join(m.split(':', 1)[0] for m in more)})" if more else ""
        what = f"candidate {c['id']} ({length:.2f} x {width:.2f} m at ({x:.2f}, {y:.2f}))"
        lines.append(f"    {what}: {c['verdict']}: {first}{also}")
    return lines
