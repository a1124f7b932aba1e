"""Typed failures.

Skills raise :class:`SkillError` subclasses for expected, recoverable outcomes (a path
not found, an object slipped); behaviours turn them into an error code on the blackboard
and FAILURE, and recovery branches choose on the code. Programming and setup errors still
raise ordinary exceptions. Bad user input raises :class:`UserInputError`, which the CLI
reports as one sentence with exit code 2.
"""

from __future__ import annotations

from typing import Any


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

    code: str = "skill_error"

    def __init__(self, message: str, **details: Any) -> None:
        super().__init__(message)
        self.details = details


# --- planning -----------------------------------------------------------------------
class PlanningError(SkillError):
    code = "planning_error"


class StartOccupied(PlanningError):
    code = "start_occupied"


class GoalOccupied(PlanningError):
    code = "goal_occupied"


class NoPathFound(PlanningError):
    code = "no_path_found"


class PlanningTimeout(PlanningError):
    code = "planning_timeout"


# --- perception / search ------------------------------------------------------------
class NoCandidateFound(SkillError):
    code = "no_candidate_found"


class ExplorationExhausted(SkillError):
    code = "exploration_exhausted"


# --- manipulation -------------------------------------------------------------------
class ManipulationError(SkillError):
    code = "manipulation_error"


class InvalidCandidate(ManipulationError):
    code = "invalid_candidate"


class IKFailed(ManipulationError):
    code = "ik_failed"


class ArmPlanningFailed(ManipulationError):
    code = "arm_planning_failed"


class GraspFailed(ManipulationError):
    code = "grasp_failed"


class ObjectSlipped(ManipulationError):
    code = "object_slipped"


class DropMisplaced(ManipulationError):
    code = "drop_misplaced"


class UnreachableDropPose(ManipulationError):
    code = "unreachable_drop_pose"


class ManipulationTimeout(ManipulationError):
    code = "manipulation_timeout"
