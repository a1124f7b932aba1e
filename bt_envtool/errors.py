"""Typed failures and the error codes recovery branches choose on.

Skills raise :class:`SkillError` subclasses for expected, recoverable outcomes (a path
not found, an object slipped); behaviours turn them into an :class:`ErrorCode` on the
blackboard (``/task/error``) and FAILURE, and recovery branches choose on the code.
Behaviours that fail without a skill error (bad inputs, a timeout of their own) use a code
of their own from the same enum. Programming and setup errors still raise ordinary
exceptions. Bad user input raises :class:`UserInputError`, which the CLI reports as one
sentence with exit code 2.
"""

from __future__ import annotations

import enum
from typing import Any


class ErrorCode(enum.StrEnum):
    """Why a behaviour failed: the ``code`` of a ``TaskError`` on ``/task/error``.

    The values are the strings the run report and the logs show. Who reacts:
    *infeasible* codes (``bt_envtool.behaviours.keys.INFEASIBLE_CODES``) make
    DeclareInfeasible end the run with ``infeasible_no_object``, ``unreachable_goal`` ends
    it with ``unreachable_goal``, any other code with ``error``; *final* codes
    (``bt_envtool.behaviours.tool_use.FINAL_CODES``: the infeasible ones and those marked
    final below) make RecoverableFailure? refuse another tool-use attempt; every other
    code lets the tool-use loop try again. CountGraspFailure excludes a candidate at once
    on ``invalid_candidate``.

    Raised by skills (the ``code`` of a :class:`SkillError` subclass):

    ============================  =========================================================
    ``skill_error``               a skill failed (base class; never raised bare)
    ``planning_error``            base planning failure (never raised bare)
    ``start_occupied``            the start pose is blocked (final)
    ``goal_occupied``             the goal is blocked (final)
    ``no_path_found``             no path, not even across obstructions (final)
    ``obstacles_block_the_way``   no path, only because of obstacles the robot has seen (the
                                  map and the obstructions alone leave a way): may change
    ``planning_timeout``          the planner's time budget ran out
    ``manipulation_error``        base manipulation failure (never raised bare)
    ``invalid_candidate``         the object cannot be pinched (degenerate, out of reach) or
                                  no end of it can be docked at
    ``ik_failed``                 no arm configuration reaches a hand pose
    ``arm_planning_failed``       no collision-free arm motion
    ``grasp_failed``              a gripper closed on nothing or on too much, felt no contact,
                                  or the camera does not see the object in the hands
    ``object_slipped``            the object slid or pitched in the grip
    ``drop_misplaced``            the dropped object does not bridge / cover the obstruction
    ``unreachable_drop_pose``     the robot with its load does not fit at the drop pose
    ``manipulation_timeout``      a manipulation phase ran out of simulated time
    ============================  =========================================================

    Behaviours' own failures (no skill error behind them):

    ================================  =====================================================
    ``no_goal``                       RelaxedPlan: no goal or odometry on the blackboard
    ``no_path``                       FollowPath: nothing to follow
    ``path_blocked``                  FollowPath, CarryToCrossing: unscanned floor ahead
                                      stayed unseen too long
    ``exploration_exhausted``         NextExplorationWaypoint: nothing left worth a look,
                                      or the waypoint budget is spent (infeasible)
    ``no_waypoint``                   PlanPathToWaypoint: no waypoint to plan to
    ``waypoint_unreachable``          PlanPathToWaypoint: only reachable across an obstruction
    ``tool_use_attempts_exhausted``   ObstructionToResolve?: attempts spent (infeasible)
    ``no_obstruction``                InverseAffordance: the plan crosses none (final)
    ``unknown_obstruction``           InverseAffordance: perception lost it (final)
    ``affordance_failed``             InverseAffordance: the crossing cannot be measured (final)
    ``query_unsatisfiable``           InverseAffordance: no carriable object could do (infeasible)
    ``no_placement``                  MarkTraversableAndReplan: no verified placement
    ``no_suitable_candidate``         SuitableCandidateKnown?: no known candidate fits the
                                      query and can be pinched as seen (exploration may
                                      find one)
    ``no_target``                     PlanGraspApproach, GraspObject: no target candidate
    ``no_held_object``                PlanCarry, VerifyGrasp: nothing held
    ``unreachable_goal``              RelaxedPlan: no configuration within the goal's
                                      tolerance is free, or none can be reached even
                                      across obstructions (final; the run's outcome)
    ``no_carry_route``                PlanCarry: the robot with its load cannot get to the
                                      drop pose without crossing an obstruction
    ``obstruction_grew``              RefineDropPose: seen closer, the obstruction needs more
                                      than the held object (put down, choose again)
    ================================  =====================================================
    """

    # skills
    SKILL_ERROR = "skill_error"
    PLANNING_ERROR = "planning_error"
    START_OCCUPIED = "start_occupied"
    GOAL_OCCUPIED = "goal_occupied"
    NO_PATH_FOUND = "no_path_found"
    OBSTACLES_BLOCK_THE_WAY = "obstacles_block_the_way"
    PLANNING_TIMEOUT = "planning_timeout"
    MANIPULATION_ERROR = "manipulation_error"
    INVALID_CANDIDATE = "invalid_candidate"
    IK_FAILED = "ik_failed"
    ARM_PLANNING_FAILED = "arm_planning_failed"
    GRASP_FAILED = "grasp_failed"
    OBJECT_SLIPPED = "object_slipped"
    DROP_MISPLACED = "drop_misplaced"
    UNREACHABLE_DROP_POSE = "unreachable_drop_pose"
    MANIPULATION_TIMEOUT = "manipulation_timeout"
    # behaviours
    NO_GOAL = "no_goal"
    NO_PATH = "no_path"
    PATH_BLOCKED = "path_blocked"
    EXPLORATION_EXHAUSTED = "exploration_exhausted"
    NO_WAYPOINT = "no_waypoint"
    WAYPOINT_UNREACHABLE = "waypoint_unreachable"
    TOOL_USE_ATTEMPTS_EXHAUSTED = "tool_use_attempts_exhausted"
    NO_OBSTRUCTION = "no_obstruction"
    UNKNOWN_OBSTRUCTION = "unknown_obstruction"
    AFFORDANCE_FAILED = "affordance_failed"
    QUERY_UNSATISFIABLE = "query_unsatisfiable"
    NO_PLACEMENT = "no_placement"
    NO_SUITABLE_CANDIDATE = "no_suitable_candidate"
    NO_TARGET = "no_target"
    NO_HELD_OBJECT = "no_held_object"
    UNREACHABLE_GOAL = "unreachable_goal"
    NO_CARRY_ROUTE = "no_carry_route"
    OBSTRUCTION_GREW = "obstruction_grew"


class UserInputError(Exception):
    """Bad input from the user (a scenario file, a CLI flag): one clear sentence."""


class ScenarioError(UserInputError):
    """A scenario file breaks ``scenario-format.md``.

    Attributes:
        source: the file.
        field: the field path, e.g. ``unknown.objects[2].size``.
        problem: what is wrong.
    """

    def __init__(self, source: str, field: str, problem: str) -> None:
        self.source = source
        self.field = field
        self.problem = problem
        where = f"{source}: {field}" if field else source
        super().__init__(f"{where}: {problem}")


class RenderingUnavailable(UserInputError):
    """No usable Vulkan driver: SAPIEN cannot render."""


class SkillError(Exception):
    """An expected failure of a skill; ``code`` names it for recovery branches."""

    code: ErrorCode = ErrorCode.SKILL_ERROR

    def __init__(self, message: str, **details: Any) -> None:
        super().__init__(message)
        self.details = details


# --- planning -----------------------------------------------------------------------
class PlanningError(SkillError):
    code = ErrorCode.PLANNING_ERROR


class StartOccupied(PlanningError):
    code = ErrorCode.START_OCCUPIED


class GoalOccupied(PlanningError):
    code = ErrorCode.GOAL_OCCUPIED


class NoPathFound(PlanningError):
    code = ErrorCode.NO_PATH_FOUND


class ObstaclesBlockTheWay(NoPathFound):
    """No path, but only because of obstacles the robot has seen (the static map and the
    obstructions alone leave a way): they may move, or be seen again for what they are.
    ``details["look_xy"]``: the first of them along the way the map leaves [m]."""

    code = ErrorCode.OBSTACLES_BLOCK_THE_WAY


class PlanningTimeout(PlanningError):
    code = ErrorCode.PLANNING_TIMEOUT


# --- manipulation -------------------------------------------------------------------
class ManipulationError(SkillError):
    code = ErrorCode.MANIPULATION_ERROR


class InvalidCandidate(ManipulationError):
    code = ErrorCode.INVALID_CANDIDATE


class IKFailed(ManipulationError):
    code = ErrorCode.IK_FAILED


class ArmPlanningFailed(ManipulationError):
    code = ErrorCode.ARM_PLANNING_FAILED


class GraspFailed(ManipulationError):
    code = ErrorCode.GRASP_FAILED


class ObjectSlipped(ManipulationError):
    code = ErrorCode.OBJECT_SLIPPED


class DropMisplaced(ManipulationError):
    code = ErrorCode.DROP_MISPLACED


class UnreachableDropPose(ManipulationError):
    code = ErrorCode.UNREACHABLE_DROP_POSE


class ManipulationTimeout(ManipulationError):
    code = ErrorCode.MANIPULATION_TIMEOUT
