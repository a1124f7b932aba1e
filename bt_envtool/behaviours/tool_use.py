"""Using an object as a tool (paper III-B, IV-C): which obstruction to resolve, what an
object must be like to resolve it (inverse affordance), whether a known candidate fits,
marking a placed object's footprint drivable, and declaring the task infeasible.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence

import numpy as np
from py_trees.common import Status

from bt_envtool.behaviours import keys
from bt_envtool.behaviours.base import RobotBehaviour
from bt_envtool.behaviours.motion import box_estimate
from bt_envtool.errors import ErrorCode, InvalidCandidate
from bt_envtool.geometry import Pose2D, counter_clockwise, points_in_convex_polygon
from bt_envtool.skills.affordance.inverse_affordance import (
    AffordanceConfig,
    AffordanceQuery,
    ObstructionInfo,
    inverse_affordance_query,
    with_direction,
)
from bt_envtool.skills.manipulation.grasp_geometry import GraspConfig, check_graspable
from bt_envtool.skills.navigation.relaxed_planner import RelaxedPath, Violation
from bt_envtool.skills.perception.candidate_evaluation import (
    CandidateEvaluation,
    EvaluationConfig,
    evaluate_candidates,
)
from bt_envtool.skills.perception.observations import Candidate
from bt_envtool.skills.perception.obstruction_tracking import TrackedObstruction
from bt_envtool.skills.perception.placement_check import mark_traversable

_log = logging.getLogger(__name__)


def query_for(
    reported: list[TrackedObstruction], violation: Violation, config: AffordanceConfig
) -> tuple[AffordanceQuery | None, TrackedObstruction | None]:
    """The affordance query for ``violation``'s obstruction as ``reported`` now (None, and
    the track, when perception no longer reports it); raises ValueError when the crossing
    cannot be measured."""
    track = next((t for t in reported if t.report_id == violation.obstruction_id), None)
    if track is None:
        return None, None
    info = ObstructionInfo(violation.obstruction_id, track.kind, tuple(map(tuple, track.polygon.tolist())))
    return inverse_affordance_query(info, violation, config), track


class ObstructionToResolve(RobotBehaviour):
    """SUCCESS when the relaxed plan crosses an obstruction (so one must be resolved) and
    tool-use attempts are left: for that obstruction (the first the plan crosses; each
    obstruction on the way gets its own budget, so a spill resolved after two tries leaves
    the hole beyond it its full share) and in all.

    Inputs: /plan/relaxed (RelaxedPath | None), /task/tool_use_attempts (int),
        /task/attempts_per_obstruction (dict[int, int]).
    Failure codes: ``tool_use_attempts_exhausted`` after ``max_attempts`` attempts at this
        obstruction or ``max_total_attempts`` in all.
    """

    def __init__(
        self, name: str = "ObstructionToResolve?", max_attempts: int = 3, max_total_attempts: int | None = None
    ) -> None:
        super().__init__(name)
        self.max_attempts = max_attempts
        self.max_total_attempts = max_total_attempts
        self.reads(keys.PLAN, keys.TOOL_USE_ATTEMPTS, keys.ATTEMPTS_PER_OBSTRUCTION)

    def update(self) -> Status:
        plan: RelaxedPath | None = self.read(keys.PLAN)
        if plan is None or plan.is_sound:
            self.feedback_message = "no plan" if plan is None else "the path is sound: nothing to resolve"
            return Status.FAILURE
        obstruction = plan.obstruction_ids[0]
        here = int(dict(self.read(keys.ATTEMPTS_PER_OBSTRUCTION, {})).get(obstruction, 0))
        total = int(self.read(keys.TOOL_USE_ATTEMPTS, 0))
        if here >= self.max_attempts:
            return self.fail(
                ErrorCode.TOOL_USE_ATTEMPTS_EXHAUSTED,
                f"{here} attempts to resolve obstruction {obstruction} did not clear the way",
            )
        if self.max_total_attempts is not None and total >= self.max_total_attempts:
            return self.fail(
                ErrorCode.TOOL_USE_ATTEMPTS_EXHAUSTED,
                f"{total} tool-use attempts in all did not clear the way (obstruction {obstruction} still blocks it)",
            )
        self.feedback_message = (
            f"obstruction {obstruction} blocks every path (attempt {here + 1} at it, {total + 1} in all)"
        )
        return Status.SUCCESS


class InverseAffordance(RobotBehaviour):
    """Map the first obstruction the plan crosses to the properties a helpful object must
    have (paper IV-C): at least the crossing length plus margins, at least the wheel track
    wide, thin, light and small enough to carry. Counts a tool-use attempt.

    Inputs: /plan/relaxed (RelaxedPath), /perception/obstructions (list[TrackedObstruction]).
    Outputs:
        /manipulation/query (AffordanceQuery), /manipulation/crossing_pose (Pose2D: where
        the object's centre should go, yaw along the crossing), /manipulation/obstruction_id
        (int), /manipulation/violation (Violation), /task/tool_use_attempts (int, +1),
        /task/attempt_tick (int: this tick, when the attempt began).
    Failure codes: ``query_unsatisfiable`` (no carriable object could be long or wide
        enough), ``unknown_obstruction`` (the plan names an obstruction perception lost),
        ``affordance_failed`` (the crossing cannot be measured, e.g. a degenerate polygon).
    """

    def __init__(self, name: str = "InverseAffordance", config: AffordanceConfig | None = None) -> None:
        super().__init__(name)
        self.config = config or AffordanceConfig()
        self.reads(keys.PLAN, keys.OBSTRUCTIONS)
        self.writes(
            keys.QUERY,
            keys.CROSSING_POSE,
            keys.OBSTRUCTION_ID,
            keys.VIOLATION,
            keys.TOOL_USE_ATTEMPTS,
            keys.ATTEMPTS_PER_OBSTRUCTION,
            keys.ATTEMPT_TICK,
        )

    def update(self) -> Status:
        plan: RelaxedPath | None = self.read(keys.PLAN)
        if plan is None or not plan.violations:
            return self.fail(ErrorCode.NO_OBSTRUCTION, "the plan crosses no obstruction")
        violation = with_direction(plan.violations[0], plan.poses)  # a graze has no direction of its own
        reported: list[TrackedObstruction] = list(self.read(keys.OBSTRUCTIONS, []))
        try:
            query, track = query_for(reported, violation, self.config)
        except ValueError as exc:
            return self.fail(
                ErrorCode.AFFORDANCE_FAILED,
                f"the crossing of obstruction {violation.obstruction_id} cannot be measured: {exc}",
            )
        if query is None or track is None:
            return self.fail(
                ErrorCode.UNKNOWN_OBSTRUCTION, f"obstruction {violation.obstruction_id} is not among the reported"
            )
        attempt = self.increment(keys.TOOL_USE_ATTEMPTS)
        per_obstruction = dict(self.read(keys.ATTEMPTS_PER_OBSTRUCTION, {}))
        per_obstruction[query.obstruction_id] = per_obstruction.get(query.obstruction_id, 0) + 1
        self.write(keys.ATTEMPTS_PER_OBSTRUCTION, per_obstruction)
        self.write(keys.ATTEMPT_TICK, int(self.read(keys.TICK, 0)))
        self.write(keys.QUERY, query)
        self.write(keys.CROSSING_POSE, query.crossing_pose)
        self.write(keys.OBSTRUCTION_ID, query.obstruction_id)
        self.write(keys.VIOLATION, violation)
        ok, why = query.satisfiable()
        if not ok:
            return self.fail(ErrorCode.QUERY_UNSATISFIABLE, f"{track.kind} {query.obstruction_id} needs {why}")
        role = "bridge" if track.kind == "hole" else "cover"
        self.feedback_message = (
            f"attempt {attempt}: need a {track.kind} {role} >= {query.min_length:.2f} m long, "
            f">= {query.min_width:.2f} m wide"
        )
        return Status.SUCCESS


# [m]: a candidate centred this close to a placed object's drivable region is that object.
PLACED_MARGIN = 0.15


def is_placed(candidate: Candidate, placements: Sequence[keys.Placement]) -> bool:
    """Whether ``candidate`` is an object already placed across an obstruction: its id was
    placed, or it is centred on a placed object's region (re-perceived there under a new id)."""
    centre = np.asarray(candidate.center_xy, dtype=float)
    for placement in placements:
        if placement.candidate_id == candidate.candidate_id:
            return True
        polygon = np.asarray(placement.polygon, dtype=float)
        if len(polygon) >= 3 and bool(points_in_convex_polygon(centre, polygon, margin=PLACED_MARGIN)[0]):
            return True
    return False


class SuitableCandidateKnown(RobotBehaviour):
    """SUCCESS when a known candidate object satisfies the query; the best (paper IV-C
    cost: smooth, not wider than needed, near, not lying on the floor) becomes the target.
    Candidates the arms cannot pinch as seen (:func:`check_graspable`: lying on the floor,
    too thick for the jaws, ...) get that verdict and are not chosen: an attempt on them
    would fail at once and use up one of the obstruction's tool-use attempts.
    Candidates manipulation gave up on and objects already placed (they stay where they
    lie: :func:`is_placed`) are never considered. Every candidate judged gets its verdict
    published: the rejection with its numbers (``too_short: needs 0.80 m along the
    crossing, measures 0.60 m``), ``chosen``, or ``not_chosen`` (it fits, another ranks first).

    Inputs:
        /manipulation/query (AffordanceQuery), /perception/candidates (list[Candidate]),
        /perception/base_pose (Pose2D), /manipulation/excluded_candidates (frozenset[int]),
        /manipulation/placements (tuple[Placement, ...]), /manipulation/obstruction_id.
    Outputs: /manipulation/target_candidate_id (int | None), /manipulation/target (Candidate | None),
        /manipulation/candidate_verdicts (dict[int, Verdict]).
    """

    def __init__(
        self,
        name: str = "SuitableCandidateKnown?",
        config: EvaluationConfig | None = None,
        grasp: GraspConfig | None = None,
    ) -> None:
        super().__init__(name)
        self.config = config or EvaluationConfig()
        self.grasp = grasp or GraspConfig()
        self._said = ""
        self.reads(
            keys.QUERY, keys.CANDIDATES, keys.BASE_POSE, keys.EXCLUDED_CANDIDATES, keys.PLACEMENTS, keys.OBSTRUCTION_ID
        )
        self.writes(keys.TARGET_CANDIDATE_ID, keys.TARGET, keys.CANDIDATE_VERDICTS)

    def update(self) -> Status:
        query: AffordanceQuery | None = self.read(keys.QUERY)
        if query is None:
            self.feedback_message = "no query"
            return Status.FAILURE
        excluded = frozenset(self.read(keys.EXCLUDED_CANDIDATES, frozenset()))
        placements: tuple[keys.Placement, ...] = tuple(self.read(keys.PLACEMENTS, ()))
        candidates: list[Candidate] = [
            c for c in self.read(keys.CANDIDATES, []) if c.candidate_id not in excluded and not is_placed(c, placements)
        ]
        candidates, out_of_reach = self._graspable(candidates)
        pose: Pose2D | None = self.read(keys.BASE_POSE)
        robot_xy = None if pose is None else (pose.x, pose.y)
        evaluation = evaluate_candidates(candidates, query, robot_xy, self.config)
        self._publish_verdicts(evaluation, out_of_reach)
        best = evaluation.best
        self.write(keys.TARGET, best)
        self.write(keys.TARGET_CANDIDATE_ID, None if best is None else best.candidate_id)
        if best is None:
            why = "; ".join(
                [f"#{r.item.candidate_id} {','.join(r.codes)}" for r in evaluation.rejected]
                + [f"#{i} {v.code}" for i, v in out_of_reach.items()]
            )
            # A code, so that a failure here inside a grasp retry (the target re-measured
            # and now unusable) is a retryable attempt, not a failure nobody explained.
            message = f"{len(candidates) + len(out_of_reach)} candidate(s), none fits" + (f" ({why})" if why else "")
            said, self._said = self._said, message  # ticked every tick while exploring: log changes only
            return self.fail(ErrorCode.NO_SUITABLE_CANDIDATE, message, log=message != said)
        self.feedback_message = (
            f"candidate {best.candidate_id}: {best.length:.2f} x {best.width:.2f} x "
            f"{best.thickness:.3f} m at ({best.center_xy[0]:.2f}, {best.center_xy[1]:.2f})"
        )
        return Status.SUCCESS

    def _graspable(self, candidates: list[Candidate]) -> tuple[list[Candidate], dict[int, keys.Verdict]]:
        """The candidates the arms can pinch as seen (:func:`check_graspable`: not lying
        on the floor, not too thick for the jaws, ...), and a verdict for each of the others:
        an attempt on one would fail before the arms move and use up a tool-use attempt."""
        obstruction = self.read(keys.OBSTRUCTION_ID)
        tick = int(self.read(keys.TICK, 0))
        ok: list[Candidate] = []
        out: dict[int, keys.Verdict] = {}
        for c in candidates:
            try:
                check_graspable(box_estimate(c), self.grasp)
            except InvalidCandidate as exc:
                out[c.candidate_id] = keys.Verdict(
                    str(exc.details.get("verdict", exc.code)), str(exc), obstruction, tick
                )
                continue
            ok.append(c)
        return ok, out

    def _publish_verdicts(
        self, evaluation: CandidateEvaluation[Candidate], out_of_reach: dict[int, keys.Verdict]
    ) -> None:
        obstruction = self.read(keys.OBSTRUCTION_ID)
        tick = int(self.read(keys.TICK, 0))
        verdicts = dict(self.read(keys.CANDIDATE_VERDICTS, {}))
        verdicts.update(out_of_reach)
        for r in evaluation.rejected:
            first, *more = r.reasons
            detail = first.message + "".join(f"; also {m.code}: {m.message}" for m in more)
            verdicts[r.item.candidate_id] = keys.Verdict(first.code, detail, obstruction, tick)
        for rank, scored in enumerate(evaluation.accepted):
            if rank == 0:
                verdict = keys.Verdict("chosen", f"the best fit (cost {scored.cost:.2f})", obstruction, tick)
            else:
                best = evaluation.accepted[0]
                verdict = keys.Verdict(
                    "not_chosen",
                    f"fits, but candidate {best.item.candidate_id} ranks first "
                    f"(cost {scored.cost:.2f} vs {best.cost:.2f})",
                    obstruction,
                    tick,
                )
            verdicts[scored.item.candidate_id] = verdict
        self.write(keys.CANDIDATE_VERDICTS, verdicts)


class MarkTraversableAndReplan(RobotBehaviour):
    """Make the obstruction cells under a placed object drivable (paper IV-D: "marks the new
    location of the object as traversable space and re-starts the constraint relaxed
    planning"); the traversable version change makes RelaxedPlan replan on the next tick.
    Obstacle marks under it are cleared too: they are the object itself, seen while it was
    carried or falling, and a scan never clears them (a board's top is not bare floor).
    The placement is added to the placed objects: it stays placed and drivable (the layer
    only ever gains), and is never taken again for a later obstruction.

    Inputs:
        /manipulation/traversable_polygon (ndarray (N, 2) [m] | None): the region the
        placed object made drivable (convex; already shrunk by the writer's margin).
        /manipulation/target_candidate_id (int | None), /manipulation/obstruction_id
        (int | None), /manipulation/placements (tuple[Placement, ...]).
    Outputs:
        /map/costmap (traversable layer), /map/traversable_version (int, +1),
        /map/version (int, +1), /manipulation/object_used (int | None),
        /manipulation/placements (+ this one).
    Failure codes: ``no_placement``.
    """

    def __init__(self, name: str = "MarkTraversableAndReplan") -> None:
        super().__init__(name)
        self.reads(keys.TRAVERSABLE_POLYGON, keys.TARGET_CANDIDATE_ID, keys.OBSTRUCTION_ID)
        self.writes(
            keys.COSTMAP,
            keys.TRAVERSABLE_VERSION,
            keys.MAP_VERSION,
            keys.OBJECT_USED,
            keys.PLACEMENTS,
        )

    def update(self) -> Status:
        polygon = self.read(keys.TRAVERSABLE_POLYGON)
        if polygon is None or len(polygon) < 3:
            return self.fail(ErrorCode.NO_PLACEMENT, "no verified placement to mark traversable")
        costmap = self.services.costmap
        region = np.asarray(polygon, dtype=float)
        newly = mark_traversable(costmap, region)
        self.write(keys.COSTMAP, costmap)
        self.increment(keys.TRAVERSABLE_VERSION)
        self.increment(keys.MAP_VERSION)
        used = self.read(keys.TARGET_CANDIDATE_ID)
        self.write(keys.OBJECT_USED, used)
        placement = keys.Placement(
            used,
            self.read(keys.OBSTRUCTION_ID),
            tuple((float(x), float(y)) for x, y in counter_clockwise(region)),
            int(self.read(keys.TICK, 0)),
        )
        self.write(keys.PLACEMENTS, (*tuple(self.read(keys.PLACEMENTS, ())), placement))
        self.feedback_message = f"{newly} obstruction cells made drivable; replanning"
        return Status.SUCCESS


# Failures after which another tool-use attempt cannot help: nothing can resolve the
# obstruction, the obstruction cannot be measured, or the goal cannot be reached even across
# obstructions (e.g. a dropped object now blocks the way: the paper's task-level failure).
FINAL_CODES: frozenset[ErrorCode] = keys.INFEASIBLE_CODES | {
    ErrorCode.UNREACHABLE_GOAL,
    ErrorCode.AFFORDANCE_FAILED,
    ErrorCode.UNKNOWN_OBSTRUCTION,
    ErrorCode.NO_OBSTRUCTION,
    ErrorCode.NO_PATH_FOUND,
    ErrorCode.START_OCCUPIED,
    ErrorCode.GOAL_OCCUPIED,
}


class RecoverableFailure(RobotBehaviour):
    """After a failed tool-use attempt: SUCCESS when the failure of this tick may be
    retried, so the loop starts a new attempt on the world as it now is (paper III-B: the
    framework loops whether the use of the object succeeded or not): the object that
    slipped is re-perceived where it fell and grasped again, a candidate manipulation gave
    up on is skipped for the next, or exploration goes on. FAILURE when the failure is
    final (:data:`FINAL_CODES`: nothing can resolve the obstruction, or the goal cannot
    be reached even across obstructions) or nobody said why; attempts are bounded by ObstructionToResolve?.

    Inputs: /task/error (TaskError | None), /task/tick (int), /task/attempt_tick (int).
    """

    def __init__(self, name: str = "RecoverableFailure?") -> None:
        super().__init__(name)
        self.reads(keys.ERROR, keys.ATTEMPT_TICK)

    def update(self) -> Status:
        error = keys.relevant_error(self.read(keys.ERROR), int(self.read(keys.TICK, 0)), self.read(keys.ATTEMPT_TICK))
        if error is None:
            self.feedback_message = "the attempt failed without an error code"
            return Status.FAILURE
        if error.code in FINAL_CODES:
            self.feedback_message = f"final: {error.code}"
            return Status.FAILURE
        self.feedback_message = f"{error.code} in {error.source}: trying again"
        return Status.SUCCESS


class DeclareInfeasible(RobotBehaviour):
    """The last resort of Solve: turn the failure that brought the tree here into the run's
    outcome and return FAILURE (the run ends). ``infeasible_no_object`` when the failure
    means no object can resolve the obstruction (exploration exhausted, nothing carriable
    fits, attempts spent), ``unreachable_goal`` when no configuration within the goal's
    tolerance can be reached even across obstructions (RelaxedPlan's
    ``unreachable_goal``), ``error`` for anything else (e.g. ``start_occupied``,
    ``unknown_obstruction``).

    Inputs: /task/error (TaskError | None), /task/tick (int), /task/attempt_tick (int),
        /task/exploration_poses (int).
    Outputs: /task/outcome (str), /task/reason (str).
    """

    def __init__(self, name: str = "DeclareInfeasible") -> None:
        super().__init__(name)
        self.reads(keys.ERROR, keys.EXPLORATION_POSES, keys.ATTEMPT_TICK)
        self.writes(keys.OUTCOME, keys.REASON)

    def update(self) -> Status:
        error = keys.relevant_error(self.read(keys.ERROR), int(self.read(keys.TICK, 0)), self.read(keys.ATTEMPT_TICK))
        if error is None:
            outcome, reason = keys.OUTCOME_ERROR, "no branch of Solve could make progress and none said why"
        elif error.code in keys.INFEASIBLE_CODES:
            poses = int(self.read(keys.EXPLORATION_POSES, 0))
            outcome = keys.INFEASIBLE_NO_OBJECT
            reason = f"no object can resolve the obstruction ({error.code}: {error.message}; {poses} exploration poses)"
        elif error.code == ErrorCode.UNREACHABLE_GOAL:
            outcome, reason = keys.UNREACHABLE_GOAL, error.message
        else:
            outcome, reason = keys.OUTCOME_ERROR, f"{error.source} failed with {error.code}: {error.message}"
        self.write(keys.OUTCOME, outcome)
        self.write(keys.REASON, reason)
        self.feedback_message = f"{outcome}: {reason}"
        return Status.FAILURE
