"""The blackboard: every key the escape tree uses, by namespace, with its type and units.

Each behaviour registers the keys it reads (READ) and writes (WRITE) in ``__init__`` and
lists them in its docstring; this module is the one place that names them all, so that a
typo is an ``AttributeError`` at import, not a silent new key.

``/task``
    goal (tuple[float, float], [m], world xy of the base centre; written by the runner),
    goal_tolerance ([m], runner), tick (int, ticks so far), outcome (str | None: why the run
    ended when the tree says so: ``infeasible_no_object``, ``unreachable_goal``, ``error``),
    reason (str),
    error (:class:`TaskError` | None: the latest failure with its code), attempt_tick
    (int: the tick the current tool-use attempt began), attempts_per_obstruction
    (dict[int, int]: tool-use attempts per obstruction id), and counters
    (int): exploration_poses, grasp_attempts, slips, drops, tool_use_attempts, regrasps.
``/perception``
    base_pose (Pose2D, odometry this tick), base_velocity (ndarray (3,): vx, vy [m/s] base
    frame, wz [rad/s]), stamp ([s] simulated time of this tick), frame (CameraFrame | None,
    the latest head frame), frame_seq (int, frames captured), self_filter
    (list[OrientedBox], world boxes around the robot for that frame), frame_points
    (FramePoints, that frame's per-pixel cells and self-filter mask), observations
    (list[ObstructionObservation] in that frame), obstructions (list[TrackedObstruction],
    reported ones), obstructions_version (int, the tracker's version), candidates
    (list[Candidate], present ones), candidates_version (int), clusters
    (list[ObjectCluster], of the latest evaluated view).
``/map``
    costmap (LayeredCostmap, the shared mutable layers), version (int: rises when a layer
    the relaxed planner reads changed: obstacles, obstructions, traversable), scan_version
    (int: rises when cells were newly scanned), traversable_version (int).
``/plan``
    relaxed (RelaxedPath | None), path (tuple[Pose2D, ...], its poses), version (int: rises
    with every new plan), map_version (int: /map/version the plan was made for),
    obstructions_to_resolve (tuple[int, ...], obstruction ids the plan crosses),
    violations (tuple[Violation, ...]).
``/explore``
    waypoint (ExplorationWaypoint | None), path (tuple[Pose2D, ...] to it; the last pose
    carries the waypoint's yaw), path_version (int), visited (list[tuple[float, float]],
    [m], where the robot looked around or gave up on a waypoint), attempts (int,
    waypoints tried).
``/manipulation``
    query (AffordanceQuery | None), crossing_pose (Pose2D | None, where the object's centre
    should end up, yaw along the crossing), obstruction_id (int | None), violation
    (Violation | None), target_candidate_id (int | None), target (Candidate | None),
    excluded_candidates (frozenset[int]: ids manipulation gave up on), held_object_box
    (OrientedBox | None: world box of a carried object, for the self filter),
    traversable_polygon (ndarray (N, 2) | None: world xy [m] of the region a placed object
    made drivable, written when the placement is verified), object_used (int | None:
    the candidate id that was placed last), placements (tuple[Placement, ...]: every
    object placed so far, in order; each stays placed and drivable), candidate_verdicts
    (dict[int, Verdict]: per candidate id, the latest judgement of it: rejected by the
    query, chosen, or given up by manipulation).
"""

from __future__ import annotations

from dataclasses import dataclass

from bt_envtool.errors import ErrorCode

# --- /task ---------------------------------------------------------------------------
GOAL = "/task/goal"
GOAL_TOLERANCE = "/task/goal_tolerance"
TICK = "/task/tick"
OUTCOME = "/task/outcome"
REASON = "/task/reason"
ERROR = "/task/error"
EXPLORATION_POSES = "/task/exploration_poses"
GRASP_ATTEMPTS = "/task/grasp_attempts"
SLIPS = "/task/slips"
DROPS = "/task/drops"
TOOL_USE_ATTEMPTS = "/task/tool_use_attempts"
REGRASPS = "/task/regrasps"  # objects put down to be grasped again from another stance
ATTEMPT_TICK = "/task/attempt_tick"
ATTEMPTS_PER_OBSTRUCTION = "/task/attempts_per_obstruction"
COUNTERS = (EXPLORATION_POSES, GRASP_ATTEMPTS, SLIPS, DROPS, TOOL_USE_ATTEMPTS, REGRASPS)

# --- /perception ---------------------------------------------------------------------
BASE_POSE = "/perception/base_pose"
BASE_VELOCITY = "/perception/base_velocity"
STAMP = "/perception/stamp"
FRAME = "/perception/frame"
FRAME_SEQ = "/perception/frame_seq"
SELF_FILTER = "/perception/self_filter"
FRAME_POINTS = "/perception/frame_points"
OBSERVATIONS = "/perception/observations"
OBSTRUCTIONS = "/perception/obstructions"
OBSTRUCTIONS_VERSION = "/perception/obstructions_version"
CANDIDATES = "/perception/candidates"
CANDIDATES_VERSION = "/perception/candidates_version"
CLUSTERS = "/perception/clusters"

# --- /map ----------------------------------------------------------------------------
COSTMAP = "/map/costmap"
MAP_VERSION = "/map/version"
SCAN_VERSION = "/map/scan_version"
TRAVERSABLE_VERSION = "/map/traversable_version"

# --- /plan ---------------------------------------------------------------------------
PLAN = "/plan/relaxed"
PLAN_PATH = "/plan/path"
PLAN_VERSION = "/plan/version"
PLAN_MAP_VERSION = "/plan/map_version"
OBSTRUCTIONS_TO_RESOLVE = "/plan/obstructions_to_resolve"
VIOLATIONS = "/plan/violations"

# --- /explore ------------------------------------------------------------------------
WAYPOINT = "/explore/waypoint"
WAYPOINT_PATH = "/explore/path"
WAYPOINT_PATH_VERSION = "/explore/path_version"
VISITED = "/explore/visited"
EXPLORE_ATTEMPTS = "/explore/attempts"
SURVEY_PATH = "/explore/drop_survey_path"  # to where the drop stance's floor is seen from
SURVEY_PATH_VERSION = "/explore/drop_survey_path_version"

# --- /manipulation -------------------------------------------------------------------
QUERY = "/manipulation/query"
CROSSING_POSE = "/manipulation/crossing_pose"
OBSTRUCTION_ID = "/manipulation/obstruction_id"
VIOLATION = "/manipulation/violation"
TARGET_CANDIDATE_ID = "/manipulation/target_candidate_id"
TARGET = "/manipulation/target"
EXCLUDED_CANDIDATES = "/manipulation/excluded_candidates"
HELD_OBJECT_BOX = "/manipulation/held_object_box"
TRAVERSABLE_POLYGON = "/manipulation/traversable_polygon"
OBJECT_USED = "/manipulation/object_used"
PLACEMENTS = "/manipulation/placements"
CANDIDATE_VERDICTS = "/manipulation/candidate_verdicts"
# Manipulation internals (behaviours.grasp, .carry, .drop): stance (GraspStance: where
# the base stands to pinch the target), approach_path / approach_path_version (the base
# path to the stance's approach pose), held (GraspedObject | None: what the hands hold, its
# box in the base frame and the finger angles it settled at), grasp_failures (dict[int,
# int]: failed grasps per candidate), carry_route (CarryRoute: poses with the heading to
# hold, the loaded footprint), drop_pose (Pose2D),
# placed (PlacedObject | None: the dropped object as the camera saw it), regrasp
# (RegraspPlan | None: where the object is put down to be grasped again, and how).
STANCE = "/manipulation/stance"
APPROACH_PATH = "/manipulation/approach_path"
APPROACH_PATH_VERSION = "/manipulation/approach_path_version"
HELD = "/manipulation/held"
GRASP_FAILURES = "/manipulation/grasp_failures"
GRASP_ATTEMPT_TICK = "/manipulation/grasp_attempt_tick"  # int: the tick the current grasp attempt began
CARRY_ROUTE = "/manipulation/carry_route"
DROP_POSE = "/manipulation/drop_pose"
DROP_SLIDE = "/manipulation/drop_slide"  # [m] the crossing slid sideways (left +) so that the loaded robot fits
PLACED = "/manipulation/placed"
REGRASP = "/manipulation/regrasp"


def relevant_error(error: TaskError | None, tick: int, attempt_tick: int | None) -> TaskError | None:
    """The failure that explains what fails now: one of this tick, or one raised since the
    current tool-use attempt began (a recovery may have run between the failure and the
    give-up); None when the latest error is older."""
    if error is None:
        return None
    if error.tick == tick or (attempt_tick is not None and error.tick >= attempt_tick):
        return error
    return None


@dataclass(frozen=True)
class TaskError:
    """A behaviour's failure, for recovery branches and the run's outcome.

    Attributes:
        code: machine-readable cause (:class:`~bt_envtool.errors.ErrorCode`: a
            ``SkillError.code`` or a behaviour's own, e.g. ``exploration_exhausted``).
        message: one sentence for a person.
        source: the behaviour's name.
        tick: the tick it happened on (:data:`TICK`), so a later reader can tell a fresh
            failure from an old one.
        verdict: what the failure says about the target candidate, when it says
            something (a :class:`~bt_envtool.errors.SkillError`'s ``verdict`` detail, e.g.
            ``no_stance`` or ``on_the_floor`` for an ``invalid_candidate``), else None.
    """

    code: ErrorCode
    message: str
    source: str
    tick: int
    verdict: str | None = None


@dataclass(frozen=True)
class Placement:
    """An object placed across an obstruction and verified (MarkTraversableAndReplan).

    Attributes:
        candidate_id: the candidate that was placed.
        obstruction_id: the obstruction it resolves (a report id).
        polygon: the world xy [m] of the region it made drivable (convex, counter-clockwise).
        tick: when it was marked.
    """

    candidate_id: int | None
    obstruction_id: int | None
    polygon: tuple[tuple[float, float], ...]
    tick: int


@dataclass(frozen=True)
class Verdict:
    """A behaviour's judgement of one candidate, for the run report.

    Attributes:
        code: ``too_short``, ``too_heavy``, ... (candidate evaluation's rejection codes),
            ``not_chosen``, ``chosen``, ``no_stance``, ``on_the_floor``, ``unreachable``, ...
            (manipulation's), ``gave_up_after_N_failed_grasps``.
        detail: one sentence with the numbers, e.g. ``needs 0.80 m along the crossing,
            measures 0.60 m``.
        obstruction_id: the obstruction it was judged for, when there was one.
        tick: when.
    """

    code: str
    detail: str
    obstruction_id: int | None
    tick: int


# Outcomes the run report knows (the runner adds reached_goal, fell, timeout).
INFEASIBLE_NO_OBJECT = "infeasible_no_object"
UNREACHABLE_GOAL: str = ErrorCode.UNREACHABLE_GOAL.value  # the outcome bears its error code's name
OUTCOME_ERROR = "error"

# Error codes that mean "no object can resolve the obstruction": the task is infeasible.
INFEASIBLE_CODES: frozenset[ErrorCode] = frozenset(
    {ErrorCode.EXPLORATION_EXHAUSTED, ErrorCode.QUERY_UNSATISFIABLE, ErrorCode.TOOL_USE_ATTEMPTS_EXHAUSTED}
)
