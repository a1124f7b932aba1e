"""Booking failed grasp attempts on the candidate they were made on: what excludes a
candidate after repeated failures, and what does not (an attempt cut short on the way).
"""

from __future__ import annotations

from py_trees.common import Status

from bt_envtool.behaviours import keys
from bt_envtool.behaviours.base import RobotBehaviour
from bt_envtool.errors import ErrorCode


class CountGraspFailure(RobotBehaviour):
    """Book a failed grasp attempt on the target; after ``max_per_candidate`` the target is
    excluded so the next suitable candidate is tried, at once when the failure says it
    cannot be used (``invalid_candidate``). Returns FAILURE (the attempt failed), keeping
    the grasp's error code. An exclusion is published as the candidate's verdict: the
    failure's own (``no_stance``, ``on_the_floor``, ...) or
    ``gave_up_after_N_failed_grasps``, with the last failure's message.

    Only a failure recorded since the grasp attempt began (/manipulation/grasp_attempt_tick,
    written by PlanGraspApproach) is booked: an attempt cut short without one (the approach
    path's guard found it blocked by what the robot saw on the way: the retry plans again)
    says nothing about the candidate. Generated gen_s1_0017 excluded a board after two
    approaches so cut short, no grasp made, and ended infeasible_no_object.

    Inputs: /manipulation/target_candidate_id, /manipulation/grasp_failures (dict[int, int]),
        /task/error (TaskError), /manipulation/obstruction_id, /manipulation/grasp_attempt_tick.
    Outputs: /manipulation/grasp_failures, /manipulation/excluded_candidates,
        /manipulation/candidate_verdicts (dict[int, Verdict]).
    """

    def __init__(self, name: str = "CountGraspFailure", max_per_candidate: int = 2) -> None:
        super().__init__(name)
        self.max_per_candidate = max_per_candidate
        self.reads(keys.TARGET_CANDIDATE_ID, keys.ERROR, keys.OBSTRUCTION_ID, keys.GRASP_ATTEMPT_TICK)
        self.writes(keys.GRASP_FAILURES, keys.EXCLUDED_CANDIDATES, keys.CANDIDATE_VERDICTS)

    def update(self) -> Status:
        target = self.read(keys.TARGET_CANDIDATE_ID)
        error: keys.TaskError | None = self.read(keys.ERROR)
        began = self.read(keys.GRASP_ATTEMPT_TICK)
        if error is None or (began is not None and error.tick < int(began)):
            self.feedback_message = f"the attempt on candidate {target} was cut short: not booked on it"
            return Status.FAILURE
        failures = dict(self.read(keys.GRASP_FAILURES, {}))
        failures[target] = failures.get(target, 0) + 1
        self.write(keys.GRASP_FAILURES, failures)
        unusable = error.code == ErrorCode.INVALID_CANDIDATE
        if failures[target] >= self.max_per_candidate or unusable:
            excluded = frozenset(self.read(keys.EXCLUDED_CANDIDATES, frozenset())) | {target}
            self.write(keys.EXCLUDED_CANDIDATES, excluded)
            self._publish_verdict(target, failures[target], unusable, error)
            self.feedback_message = f"candidate {target} excluded after {failures[target]} failed grasp(s)"
        else:
            self.feedback_message = f"grasp of candidate {target} failed ({failures[target]}x): retrying"
        return Status.FAILURE

    def _publish_verdict(self, target: int | None, failures: int, unusable: bool, error: keys.TaskError) -> None:
        if target is None:  # the attempt failed before a target was chosen
            return
        if unusable:
            verdict, detail = error.verdict or str(ErrorCode.INVALID_CANDIDATE), error.message
            detail = detail.removeprefix(f"candidate {target}: ")
        else:
            verdict = f"gave_up_after_{failures}_failed_grasps"
            detail = f"the last: {error.code}: {error.message}"
        verdicts = dict(self.read(keys.CANDIDATE_VERDICTS, {}))
        verdicts[target] = keys.Verdict(verdict, detail, self.read(keys.OBSTRUCTION_ID), int(self.read(keys.TICK, 0)))
        self.write(keys.CANDIDATE_VERDICTS, verdicts)
