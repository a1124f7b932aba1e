"""What the robot thought of each candidate object: one verdict per box, for pictures
(``candidates.png``) and recordings.

Built only from what the blackboard holds (the present candidates, the object-search
query, the target and the excluded ids) with the same judgement the tree uses
(:func:`~bt_envtool.skills.perception.candidate_evaluation.evaluate_candidates`); nothing
here decides anything. :class:`CandidateVerdict` is a small, plain record so that a report
can carry it too (add fields; keep the existing ones).

Units: metres, radians; world frame.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Literal

from bt_envtool.skills.perception.candidate_evaluation import EvaluationConfig, evaluate_candidates
from bt_envtool.skills.perception.observations import Candidate, CandidateQuery

Verdict = Literal["target", "suitable", "rejected", "excluded", "not judged"]
VERDICTS: tuple[Verdict, ...] = ("target", "suitable", "rejected", "excluded", "not judged")
VERDICT_MEANING: dict[Verdict, str] = {
    "target": "target: the object chosen to use",
    "suitable": "suitable: fits the query, ranked lower",
    "rejected": "rejected: fails the query (reasons shown)",
    "excluded": "excluded: manipulation gave up on it",
    "not judged": "not judged: no query yet",
}


@dataclass(frozen=True)
class CandidateVerdict:
    """One candidate's box and what was decided about it.

    Attributes:
        candidate_id: the candidate's id.
        center_xy: centre of its top face [m].
        yaw: direction of its length axis [rad].
        length, width: top-face extents [m].
        verdict: see :data:`VERDICT_MEANING`.
        reasons: rejection codes (``too_short``, ``not_flat``, ...) for ``rejected``.
        detail: one sentence with the numbers (rejection messages, or the cost).
    """

    candidate_id: int
    center_xy: tuple[float, float]
    yaw: float
    length: float
    width: float
    verdict: Verdict
    reasons: tuple[str, ...] = ()
    detail: str = ""

    @property
    def label(self) -> str:
        """``#2 rejected: too_short`` / ``#1 target``: what a picture writes beside the box."""
        text = f"#{self.candidate_id} {self.verdict}"
        return text + (": " + ", ".join(self.reasons) if self.reasons else "")


@dataclass(frozen=True)
class VerdictSnapshot:
    """The verdicts at one moment, and the query they were judged against (None: none yet)."""

    stamp: float
    verdicts: tuple[CandidateVerdict, ...]
    query: CandidateQuery | None


def _verdict(
    candidate: Candidate, verdict: Verdict, reasons: tuple[str, ...] = (), detail: str = ""
) -> CandidateVerdict:
    return CandidateVerdict(
        candidate.candidate_id,
        (float(candidate.center_xy[0]), float(candidate.center_xy[1])),
        float(candidate.yaw),
        float(candidate.length),
        float(candidate.width),
        verdict,
        reasons,
        detail,
    )


def judge_candidates(
    candidates: Sequence[Candidate],
    query: CandidateQuery | None,
    target_id: int | None = None,
    excluded: Iterable[int] = (),
    robot_xy: tuple[float, float] | None = None,
    config: EvaluationConfig | None = None,
) -> tuple[CandidateVerdict, ...]:
    """A verdict per candidate, in id order: ``excluded`` first (manipulation gave up on it),
    then ``target`` (the id the tree chose), else the query's judgement (``suitable`` or
    ``rejected`` with every reason); ``not judged`` when there is no query."""
    excluded_ids = frozenset(excluded)
    ordered = sorted(candidates, key=lambda c: c.candidate_id)
    if query is None:
        return tuple(_verdict(c, "excluded" if c.candidate_id in excluded_ids else "not judged") for c in ordered)
    judged = [c for c in ordered if c.candidate_id not in excluded_ids]
    evaluation = evaluate_candidates(judged, query, robot_xy, config)
    costs = {s.item.candidate_id: s.cost for s in evaluation.accepted}
    rejections = {r.item.candidate_id: r for r in evaluation.rejected}
    out: list[CandidateVerdict] = []
    for c in ordered:
        cid = c.candidate_id
        if cid in excluded_ids:
            out.append(_verdict(c, "excluded"))
        elif cid in rejections:
            out.append(_verdict(c, "rejected", rejections[cid].codes, rejections[cid].reason))
        else:
            verdict: Verdict = "target" if cid == target_id else "suitable"
            out.append(_verdict(c, verdict, (), f"cost {costs[cid]:.2f}"))
    return tuple(out)
