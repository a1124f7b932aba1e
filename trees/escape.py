"""The paper's Figure 2 as a behaviour tree: escape to the goal, using an object as a tool
when an obstruction leaves no other way.

Draw it with ``bt-envtool tree`` (``--format unicode``: ``[-]`` sequence, ``[o]`` selector,
braces with memory, ``-^-`` decorator, ``-->`` behaviour); that drawing is kept in
``tests/trees/golden/escape_tree.txt``, which a test checks against this module. In words:

* ``Sense`` (:func:`sense_subtree`) runs first on every tick, so every decision of a tick
  sees the same odometry, frame, obstructions, scanned floor and candidates.
* ``Solve`` chooses, in order: ``AtGoal?``; ``Navigate`` (:func:`navigate_subtree`: keep a
  constraint-relaxed plan, follow it while it is sound and still valid); ``ToolUseLoop``
  (:func:`use_object_subtree`: find an object the obstruction needs, exploring if none is
  known, then grasp, carry, drop and verify it with :func:`tool_use_subtree`, and mark it
  drivable; a failed attempt is closed and retried unless its code is final);
  ``DeclareInfeasible``, which turns the failure that got there into the run's outcome.

The paper's loop is the tree being ticked again: after a drop, success or not, the next
tick senses, replans on the changed world and chooses again. Every retry is bounded
(tool-use attempts, exploration waypoints, blocked time) and the runner has a time limit.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

from py_trees.behaviour import Behaviour
from py_trees.behaviours import Success
from py_trees.composites import Selector, Sequence
from py_trees.decorators import EternalGuard, Inverter, Repeat, Retry, SuccessIsRunning

from bt_envtool.behaviours import keys
from bt_envtool.behaviours.carry import CarryToCrossing, PlanCarry
from bt_envtool.behaviours.drop import BackOff, DropObject, IsHolding, VerifyPlacement
from bt_envtool.behaviours.drop_refinement import RefineDropPose
from bt_envtool.behaviours.drop_survey import DropStanceSeen, LookAtDropStance, PlanDropSurvey
from bt_envtool.behaviours.exploration import (
    LookAround,
    NextExplorationWaypoint,
    PlanPathToWaypoint,
    SkipWaypoint,
)
from bt_envtool.behaviours.following import FollowPath, PathStillValid
from bt_envtool.behaviours.grasp import (
    Dock,
    GraspObject,
    PlanGraspApproach,
    ReleaseObject,
    VerifyGrasp,
)
from bt_envtool.behaviours.grasp_failures import CountGraspFailure
from bt_envtool.behaviours.motion import MoveArmsTo
from bt_envtool.behaviours.navigation import DEFAULT_PLANNER, AtGoal, PathIsSound, RelaxedPlan
from bt_envtool.behaviours.regrasp import PlanRegrasp, PutDownToRegrasp, SeeObjectAgain
from bt_envtool.behaviours.retry import RetryWhileHolding
from bt_envtool.behaviours.sensing import (
    CaptureHeadFrame,
    ReadOdometry,
    TrackObstructions,
    UpdateCandidates,
    UpdateScannedSpace,
)
from bt_envtool.behaviours.tool_use import (
    DeclareInfeasible,
    InverseAffordance,
    MarkTraversableAndReplan,
    ObstructionToResolve,
    RecoverableFailure,
    SuitableCandidateKnown,
)
from bt_envtool.errors import ErrorCode
from bt_envtool.skills.manipulation.motion_scripts import ExecutionConfig


@dataclass(frozen=True)
class EscapeParams:
    """Parameters of :func:`create_root` (all optional).

    Attributes:
        frame_every_n_ticks: capture a head frame every n-th tick.
        max_tool_use_attempts: tool-use attempts in all before the task is declared infeasible.
        max_attempts_per_obstruction: tool-use attempts at any one obstruction before the
            task is declared infeasible (each obstruction on the way is resolved in turn,
            with its own budget).
        max_exploration_waypoints: exploration waypoints tried before giving up.
        blocked_timeout_s: simulated time [s] a follower may wait at unscanned floor.
        look_around_settle_s: time [s] the head gets at each look-around pose.
    """

    frame_every_n_ticks: int = 4
    max_tool_use_attempts: int = 6
    max_attempts_per_obstruction: int = 3
    max_exploration_waypoints: int = 40
    blocked_timeout_s: float = 20.0
    look_around_settle_s: float = 0.5

    @classmethod
    def split(cls, params: dict[str, object]) -> tuple[EscapeParams, dict[str, object]]:
        """These parameters, and the rest (for :func:`tool_use_subtree`)."""
        known = {f.name for f in fields(cls)}
        mine = {k: v for k, v in params.items() if k in known}
        return cls(**mine), {k: v for k, v in params.items() if k not in known}  # type: ignore[arg-type]


def sense_subtree(p: EscapeParams) -> Behaviour:
    sense = Sequence("Sense", memory=False)
    sense.add_children(
        [
            ReadOdometry(),
            CaptureHeadFrame(every_n_ticks=p.frame_every_n_ticks),
            TrackObstructions(),
            UpdateScannedSpace(),
            UpdateCandidates(),
        ]
    )
    return sense


def guarded_follow(
    name: str, guard_name: str, path_key: str, version_key: str, allowed_key: str | None, p: EscapeParams
) -> Behaviour:
    """A FollowPath under an eternal guard that fails as soon as the path ahead is invalid."""
    condition = PathStillValid(path_key, version_key, allowed_key)
    follow = FollowPath(name, path_key=path_key, version_key=version_key, blocked_timeout_s=p.blocked_timeout_s)
    return EternalGuard(name=guard_name, child=follow, condition=condition, blackboard_keys=condition.keys)


def navigate_subtree(p: EscapeParams) -> Behaviour:
    navigate = Sequence("Navigate", memory=False)
    navigate.add_children(
        [
            RelaxedPlan(config=DEFAULT_PLANNER),
            PathIsSound(),
            guarded_follow(
                "FollowPath", "PathStillValid?", keys.PLAN_PATH, keys.PLAN_VERSION, keys.OBSTRUCTIONS_TO_RESOLVE, p
            ),
        ]
    )
    return navigate


def explore_subtree(p: EscapeParams) -> Behaviour:
    drive_and_look = Sequence("DriveAndLook", memory=True)
    drive_and_look.add_children(
        [
            PlanPathToWaypoint(),
            guarded_follow(
                "FollowWaypointPath", "WaypointPathStillValid?", keys.WAYPOINT_PATH, keys.WAYPOINT_PATH_VERSION, None, p
            ),
            LookAround(settle_s=p.look_around_settle_s),
        ]
    )
    visit = Selector("VisitWaypoint", memory=False)
    visit.add_children([drive_and_look, SkipWaypoint()])
    step = Sequence("ExplorationStep", memory=True)
    step.add_children([NextExplorationWaypoint(max_attempts=p.max_exploration_waypoints), visit])
    return Repeat(name="Explore", child=step, num_success=-1)


@dataclass(frozen=True)
class ToolUseParams:
    """Parameters of the manipulation subtree (:func:`tool_use_subtree`).

    Attributes:
        grip_effort: finger force limit while holding [N m] (lower it to provoke slips).
        grasp_retries: grasp attempts (with recovery between them) per tool use.
        max_grasps_per_candidate: failed grasps before a candidate is given up.
        carry_speed: base speed while carrying [m/s].
        carry_replans: times a carry stopped on its way (``path_blocked``: floor it could
            not see, a base that got no further) is planned again from where it stands.
        nudge_speed: base speed toward the obstruction while dropping [m/s].
        drop_offset: moves the drop pose along the crossing [m] (an experiment's knob, e.g.
            a deliberately misplaced drop; 0 in normal runs).
    """

    grip_effort: float = ExecutionConfig().grip_effort
    grasp_retries: int = 3
    max_grasps_per_candidate: int = 2
    carry_speed: float = 0.3
    carry_replans: int = 2
    nudge_speed: float = ExecutionConfig().nudge_speed
    drop_offset: float = 0.0


def grasp_subtree(p: EscapeParams, t: ToolUseParams) -> Behaviour:
    """Approach the target and pinch it; on failure let go, back off, tuck, book it, retry."""
    execution = ExecutionConfig(grip_effort=t.grip_effort, nudge_speed=t.nudge_speed)
    attempt = Sequence("GraspAttempt", memory=True)
    attempt.add_children(
        [
            SuitableCandidateKnown(),
            PlanGraspApproach(),
            guarded_follow(
                "FollowApproachPath", "ApproachPathStillValid?", keys.APPROACH_PATH, keys.APPROACH_PATH_VERSION, None, p
            ),
            MoveArmsTo("ready", execution=execution),
            Dock(),
            GraspObject(execution=execution),
            VerifyGrasp(),
        ]
    )
    recover = Sequence("RecoverFromFailedGrasp", memory=True)
    recover.add_children(
        [
            ReleaseObject(execution=execution),
            BackOff(name="BackOffAfterFailure", distance=0.4, only_if_docked=True),
            MoveArmsTo("tucked", name="ArmsTuckedAfterFailure", execution=execution),
            CountGraspFailure(max_per_candidate=t.max_grasps_per_candidate),
        ]
    )
    grasp_or_recover = Selector("GraspOrRecover", memory=True)
    grasp_or_recover.add_children([attempt, recover])
    return Retry(name="GraspWithRecovery", child=grasp_or_recover, num_failures=t.grasp_retries)


def carry_or_regrasp_subtree(p: EscapeParams, t: ToolUseParams) -> Behaviour:
    """Plan the carry from the grasp held; where no carry route reaches the drop pose at
    the crossing's heading, regrasp (issue 12): carry the object to the put-down place
    PlanRegrasp found, put it down, back off, tuck, see it there again, grasp it from the
    stance that leads on, and plan the carry from there."""
    execution = ExecutionConfig(grip_effort=t.grip_effort, nudge_speed=t.nudge_speed)
    put_down = ExecutionConfig(grip_effort=t.grip_effort, nudge_speed=0.0)
    regrasp = Sequence("Regrasp", memory=True)
    regrasp.add_children(
        [
            PlanRegrasp(drop_offset=t.drop_offset),
            CarryToCrossing(name="CarryToPutDown", speed=t.carry_speed),
            PutDownToRegrasp(execution=put_down),
            BackOff(name="BackOffFromPutDown", distance=0.6),
            MoveArmsTo("tucked", name="ArmsTuckedToRegrasp", execution=execution),
            SeeObjectAgain(),
            grasp_subtree(p, t),
            PlanCarry(name="PlanCarryAfterRegrasp", drop_offset=t.drop_offset),
        ]
    )
    carry = Selector("CarryOrRegrasp", memory=True)
    carry.add_children([PlanCarry(drop_offset=t.drop_offset), regrasp])
    return carry


def tool_use_subtree(p: EscapeParams | None = None, **params: object) -> Behaviour:
    """The manipulation of paper IV-D: grasp the target (with recovery), carry it to the
    crossing with the load's footprint while watching for slips (regrasping it first where
    the grasp held leads to no carry route: :func:`carry_or_regrasp_subtree`), drop it, back off, tuck,
    and verify from the camera that it bridges (writing /manipulation/traversable_polygon).
    Keyword parameters are :class:`ToolUseParams` fields."""
    known = {f.name for f in fields(ToolUseParams)}
    unknown = set(params) - known
    if unknown:
        raise TypeError(f"unknown escape tree parameter(s): {', '.join(sorted(unknown))}")
    t = ToolUseParams(**params)  # type: ignore[arg-type]
    p = p or EscapeParams()
    execution = ExecutionConfig(grip_effort=t.grip_effort, nudge_speed=t.nudge_speed)
    carry = Sequence("Carry", memory=True)
    carry.add_children([carry_or_regrasp_subtree(p, t), CarryToCrossing(speed=t.carry_speed)])
    use = Sequence("UseObject", memory=True)
    use.add_children(
        [
            grasp_subtree(p, t),
            # A carry stopped on its way is planned again from there while the object is held.
            RetryWhileHolding("CarryWithReplans", carry, t.carry_replans + 1, (ErrorCode.PATH_BLOCKED,)),
            RefineDropPose(),
            DropObject(execution=execution),
            BackOff(name="BackOffToLook", distance=0.6),
            MoveArmsTo("tucked", execution=execution),
            VerifyPlacement(),
        ]
    )
    return use


def survey_subtree(p: EscapeParams) -> Behaviour:
    """Before the hands hold the object that will hide it, see the floor the base will
    stand on to drop it: go where it is seen from and look (a survey that cannot be made
    lets the attempt go on)."""
    look = Sequence("LookAtDropStanceFloor", memory=True)
    look.add_children(
        [
            PlanDropSurvey(),
            guarded_follow(
                "FollowSurveyPath", "SurveyPathStillValid?", keys.SURVEY_PATH, keys.SURVEY_PATH_VERSION, None, p
            ),
            LookAtDropStance(),
        ]
    )
    survey = Selector("SurveyDropStance", memory=True)
    survey.add_children([DropStanceSeen(), look, Success(name="GoOnUnsurveyed")])
    return survey


def use_object_subtree(p: EscapeParams, **params: object) -> Behaviour:
    """One attempt at using an object (paper Fig. 2's right branch), looped: an attempt that
    fails for a reason that may pass (a slip, a misplaced drop, a grasp that did not work
    out) is closed (the hands put down what they hold, the arms tucked) and the next tick
    starts over on the world as it now is; a final failure ends in DeclareInfeasible. The
    attempt counter and exploration bound the loop."""
    find = Selector("FindCandidate", memory=False)
    find.add_children([SuitableCandidateKnown(), explore_subtree(p)])
    use = Sequence("UseObjectAsTool", memory=True)
    use.add_children(
        [
            ObstructionToResolve(
                max_attempts=p.max_attempts_per_obstruction, max_total_attempts=p.max_tool_use_attempts
            ),
            InverseAffordance(),
            survey_subtree(p),
            find,
            tool_use_subtree(p, **params),
            MarkTraversableAndReplan(),
        ]
    )
    put_down_and_leave = Sequence("PutDownAndBackOff", memory=True)
    put_down_and_leave.add_children(
        [DropObject(name="PutDown"), BackOff(name="BackOffAfterPutDown", distance=0.4)]
    )  # the next plan starts clear of what was put down
    # When the arms cannot lower it (no IK, no arm path), the hands open where they are.
    let_go_and_leave = Sequence("LetGoAndBackOff", memory=True)
    let_go_and_leave.add_children([ReleaseObject(name="LetGo"), BackOff(name="BackOffAfterLetGo", distance=0.4)])
    put_down = Selector("PutDownIfHolding", memory=True)
    put_down.add_children([Inverter(name="HandsEmpty?", child=IsHolding()), put_down_and_leave, let_go_and_leave])
    # A recovery that cannot tuck leaves the arms ready (high and out) rather than end the run.
    tuck = Selector("ArmsAwayAfterAttempt", memory=True)
    tuck.add_children(
        [MoveArmsTo("tucked", name="ArmsTuckedAfterAttempt"), MoveArmsTo("ready", name="ArmsReadyAfterAttempt")]
    )
    recover = Sequence("RecoverFailedAttempt", memory=True)
    recover.add_children([RecoverableFailure(), put_down, tuck])
    attempt = Selector("AttemptOrRecover", memory=True)
    attempt.add_children([use, recover])
    return SuccessIsRunning(name="ToolUseLoop", child=attempt)


def create_root(**params: object) -> Behaviour:
    """The escape tree; keyword parameters are :class:`EscapeParams` fields, the rest go to
    :func:`tool_use_subtree` (unknown ones raise TypeError)."""
    p, rest = EscapeParams.split(params)
    solve = Selector("Solve", memory=False)
    solve.add_children([AtGoal(), navigate_subtree(p), use_object_subtree(p, **rest), DeclareInfeasible()])
    root = Sequence("Escape", memory=False)
    root.add_children([sense_subtree(p), solve])
    return root


__all__ = ["EscapeParams", "create_root", "tool_use_subtree"]
