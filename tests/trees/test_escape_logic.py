"""The escape tree's branch and recovery logic, with its leaves replaced by scripted
children (``py_trees.behaviours.StatusQueue``): the real composites and decorators of
``trees/escape.py`` decide."""

from __future__ import annotations

import io

import py_trees
import pytest
from py_trees.behaviour import Behaviour
from py_trees.behaviours import StatusQueue
from py_trees.common import Status
from py_trees.composites import Composite
from py_trees.decorators import Decorator

from bt_envtool.app.run import behaviour_in_traceback
from bt_envtool.app.tree_loading import build_tree
from bt_envtool.app.views import TreeSnapshots, progress_line, render_tree
from bt_envtool.behaviours import keys
from bt_envtool.behaviours.base import RobotBehaviour
from bt_envtool.errors import ErrorCode, UserInputError
from bt_envtool.geometry import Pose2D
from trees.escape import create_root, navigate_subtree, sense_subtree

S, F, R = Status.SUCCESS, Status.FAILURE, Status.RUNNING


class Scripted(StatusQueue):
    """A StatusQueue that counts its ticks."""

    def __init__(self, name: str, queue: list[Status], eventually: Status | None) -> None:
        super().__init__(name=name, queue=queue, eventually=eventually)
        self.ticks = 0

    def update(self) -> Status:
        self.ticks += 1
        return super().update()


def find(root: Behaviour, name: str) -> Behaviour:
    for node in root.iterate():
        if node.name == name:
            return node
    raise KeyError(name)


def replace(root: Behaviour, name: str, new: Behaviour) -> Behaviour:
    old = find(root, name)
    parent = old.parent
    assert parent is not None
    if isinstance(parent, Composite):
        parent.replace_child(old, new)
    else:
        assert isinstance(parent, Decorator)
        parent.children[0] = new
        parent.decorated = new
        new.parent = parent
    return new


def script(root: Behaviour, name: str, *queue: Status, then: Status | None = None) -> Scripted:
    eventually = then if then is not None else queue[-1]
    new = Scripted(name, list(queue), eventually)
    replace(root, name, new)
    return new


def hook_name(root: Behaviour) -> str:
    """The manipulation hook: the child of UseObjectAsTool after FindCandidate."""
    use = find(root, "UseObjectAsTool")
    names = [c.name for c in use.children]
    return names[names.index("FindCandidate") + 1]


@pytest.fixture
def root() -> Behaviour:
    tree = create_root()
    replace(tree, "Sense", py_trees.behaviours.Success(name="Sense"))
    return tree


def test_while_navigation_runs_the_tool_use_branch_is_not_ticked(root: Behaviour) -> None:
    script(root, "AtGoal?", F)
    script(root, "Navigate", R)
    check = script(root, "ObstructionToResolve?", S)
    for _ in range(3):
        root.tick_once()
    assert root.status == R
    assert check.ticks == 0


def test_reaching_the_goal_ends_the_run_with_success(root: Behaviour) -> None:
    script(root, "AtGoal?", F, F, S)
    script(root, "Navigate", R)
    statuses = []
    for _ in range(3):
        root.tick_once()
        statuses.append(root.status)
    assert statuses == [R, R, S]


def test_an_unsound_plan_runs_one_tool_use_attempt_then_the_tree_chooses_again(root: Behaviour) -> None:
    script(root, "AtGoal?", F)
    script(root, "Navigate", F)
    check = script(root, "ObstructionToResolve?", S)
    affordance = script(root, "InverseAffordance", S)
    script(root, "FindCandidate", R, S, then=S)
    manipulate = script(root, hook_name(root), R, R, S, then=S)
    mark = script(root, "MarkTraversableAndReplan", S)
    for _ in range(4):
        root.tick_once()
        assert root.status == R  # a finished attempt does not end the run
    # Attempt 1: find (the first tick finds nothing), manipulate (3 ticks), mark: 4 ticks.
    assert (check.ticks, affordance.ticks, manipulate.ticks, mark.ticks) == (1, 1, 3, 1)
    root.tick_once()  # the loop: a new attempt starts from the top
    assert check.ticks == 2 and affordance.ticks == 2


def test_a_plan_that_turns_sound_preempts_the_tool_use_branch(root: Behaviour) -> None:
    script(root, "AtGoal?", F)
    script(root, "Navigate", F, F, R)
    script(root, "ObstructionToResolve?", S)
    script(root, "InverseAffordance", S)
    explore = script(root, "FindCandidate", R)
    root.tick_once()
    root.tick_once()
    assert explore.status == R
    root.tick_once()
    assert root.status == R
    assert explore.status == Status.INVALID  # stopped: a detour opened


def test_a_failed_tool_use_lands_in_declare_infeasible(root: Behaviour) -> None:
    script(root, "AtGoal?", F)
    script(root, "Navigate", F)
    script(root, "ObstructionToResolve?", S)
    script(root, "InverseAffordance", S)
    script(root, "FindCandidate", R, F)
    declare = script(root, "DeclareInfeasible", F)
    root.tick_once()
    assert root.status == R and declare.ticks == 0
    root.tick_once()
    assert root.status == F and declare.ticks == 1


class FailsWith(RobotBehaviour):
    """Fails with ``code`` on the blackboard, as a failing manipulation behaviour does."""

    def __init__(self, name: str, code: ErrorCode) -> None:
        super().__init__(name)
        self.code = code

    def update(self) -> Status:
        return self.fail(self.code, "scripted failure")


def _tick_numbered(root: Behaviour, tick: int) -> None:
    client = py_trees.blackboard.Client(name="ticker")
    client.register_key(key=keys.TICK, access=py_trees.common.Access.WRITE)
    client.set(keys.TICK, tick)
    root.tick_once()


def _into_an_attempt(root: Behaviour) -> Scripted:
    """Script the tree into a tool-use attempt (no goal, no sound plan, an obstruction to
    resolve, its affordance query); returns the obstruction check."""
    script(root, "AtGoal?", F)
    script(root, "Navigate", F)
    check = script(root, "ObstructionToResolve?", S)
    script(root, "InverseAffordance", S)
    return check


def _up_to_a_candidate(root: Behaviour) -> Scripted:
    """:func:`_into_an_attempt`, the drop stance seen and a candidate found."""
    check = _into_an_attempt(root)
    script(root, "SurveyDropStance", S)
    script(root, "FindCandidate", S)
    return check


@pytest.mark.parametrize(
    ("seen", "plan", "looked"),
    [(S, F, False), (F, S, True), (F, F, False)],
)
def test_the_drop_stance_is_surveyed_only_when_unseen_and_a_survey_that_fails_lets_the_attempt_go_on(
    root: Behaviour, seen: Status, plan: Status, looked: bool
) -> None:
    """Before the candidate is sought: the floor the base will drop from, seen already,
    needs nothing; unseen, the robot goes where it is seen from and looks; a survey that
    cannot be planned goes on to the candidate search all the same."""
    _into_an_attempt(root)
    script(root, "DropStanceSeen?", seen)
    planned = script(root, "PlanDropSurvey", plan)
    follow = script(root, "SurveyPathStillValid?", S)
    look = script(root, "LookAtDropStance", S)
    find_candidate = script(root, "FindCandidate", R)
    for _ in range(3):
        root.tick_once()
    assert planned.ticks == (0 if seen == S else 1)
    assert (follow.ticks, look.ticks) == ((1, 1) if looked else (0, 0))
    assert find_candidate.ticks >= 1  # the attempt went on


@pytest.mark.parametrize(
    ("code", "loops"),
    [
        (ErrorCode.OBJECT_SLIPPED, True),
        (ErrorCode.DROP_MISPLACED, True),
        (ErrorCode.NO_PATH_FOUND, False),
        (ErrorCode.EXPLORATION_EXHAUSTED, False),
    ],
)
def test_a_failed_attempt_loops_unless_the_failure_is_final(root: Behaviour, code: ErrorCode, loops: bool) -> None:
    check = _up_to_a_candidate(root)
    replace(root, hook_name(root), FailsWith("Manipulate", code))
    put_down = script(root, "PutDownIfHolding", S)
    tuck = script(root, "ArmsAwayAfterAttempt", S)
    declare = script(root, "DeclareInfeasible", F)
    _tick_numbered(root, 1)
    if loops:
        assert root.status == R and declare.ticks == 0
        assert put_down.ticks == 1 and tuck.ticks == 1  # the hands put down what they held, arms tucked
        _tick_numbered(root, 2)
        assert check.ticks == 2  # a new attempt on the world as it now is
    else:
        assert root.status == F and declare.ticks == 1
        assert put_down.ticks == 0


def _attempt_slips(root: Behaviour) -> None:
    """Script a tool-use attempt that fails with the object slipped (a recoverable code)."""
    _up_to_a_candidate(root)
    replace(root, hook_name(root), FailsWith("Manipulate", ErrorCode.OBJECT_SLIPPED))


@pytest.mark.parametrize("holding", [True, False])
def test_a_failed_attempt_puts_down_what_it_holds_and_backs_off_before_the_next(root: Behaviour, holding: bool) -> None:
    _attempt_slips(root)
    script(root, "HandsEmpty?", F if holding else S)
    put_down = script(root, "PutDown", S)
    back_off = script(root, "BackOffAfterPutDown", S)
    tuck = script(root, "ArmsTuckedAfterAttempt", S)
    _tick_numbered(root, 1)
    assert root.status == R and tuck.ticks == 1
    assert (put_down.ticks, back_off.ticks) == ((1, 1) if holding else (0, 0))


def test_a_recovery_whose_put_down_or_tuck_fails_lets_go_and_leaves_the_arms_ready(root: Behaviour) -> None:
    """A recovery that fails must not end the run: no IK for the put-down opens the hands
    where they are; no arm path to the tuck leaves the arms in the ready posture."""
    _attempt_slips(root)
    script(root, "HandsEmpty?", F)
    replace(root, "PutDown", FailsWith("PutDown", ErrorCode.IK_FAILED))
    let_go = script(root, "LetGo", S)
    back_off = script(root, "BackOffAfterLetGo", S)
    replace(root, "ArmsTuckedAfterAttempt", FailsWith("ArmsTuckedAfterAttempt", ErrorCode.ARM_PLANNING_FAILED))
    ready = script(root, "ArmsReadyAfterAttempt", S)
    declare = script(root, "DeclareInfeasible", F)
    _tick_numbered(root, 1)
    assert root.status == R and declare.ticks == 0
    assert (let_go.ticks, back_off.ticks, ready.ticks) == (1, 1, 1)


def test_a_known_candidate_stops_the_exploration(root: Behaviour) -> None:
    script(root, "AtGoal?", F)
    script(root, "Navigate", F)
    script(root, "ObstructionToResolve?", S)
    script(root, "InverseAffordance", S)
    script(root, "SuitableCandidateKnown?", F, F, S)
    step = script(root, "ExplorationStep", R)
    manipulate = script(root, hook_name(root), R)
    root.tick_once()
    root.tick_once()
    assert step.status == R and manipulate.ticks == 0
    root.tick_once()
    assert step.status == Status.INVALID
    assert manipulate.ticks == 1


def test_exploration_repeats_steps_until_one_fails(root: Behaviour) -> None:
    script(root, "AtGoal?", F)
    script(root, "Navigate", F)
    script(root, "ObstructionToResolve?", S)
    script(root, "InverseAffordance", S)
    script(root, "SuitableCandidateKnown?", F)
    step = script(root, "ExplorationStep", S, S, S, F)
    declare = script(root, "DeclareInfeasible", F)
    explore = find(root, "Explore")
    statuses = []
    for _ in range(4):
        root.tick_once()
        statuses.append(explore.status)
    assert statuses == [R, R, R, F]
    assert step.ticks == 4 and declare.ticks == 1
    assert root.status == F


def test_a_waypoint_that_cannot_be_reached_is_skipped_and_exploration_goes_on(root: Behaviour) -> None:
    script(root, "AtGoal?", F)
    script(root, "Navigate", F)
    script(root, "ObstructionToResolve?", S)
    script(root, "InverseAffordance", S)
    script(root, "SuitableCandidateKnown?", F)
    script(root, "NextExplorationWaypoint", S)
    script(root, "PlanPathToWaypoint", F)
    skip = script(root, "SkipWaypoint", S)
    look = script(root, "LookAround", S)
    root.tick_once()
    assert root.status == R
    assert skip.ticks == 1 and look.ticks == 0
    assert find(root, "Explore").status == R


def test_the_tree_builds_and_draws_without_a_simulator() -> None:
    text = render_tree(create_root(), "ascii")
    lines = [line.strip() for line in text.splitlines()]
    for name in (
        "Escape",
        "Sense",
        "Solve",
        "AtGoal?",
        "Navigate",
        "RelaxedPlan",
        "PathIsSound?",
        "FollowPath",
        "ToolUseLoop",
        "UseObjectAsTool",
        "ObstructionToResolve?",
        "InverseAffordance",
        "FindCandidate",
        "SuitableCandidateKnown?",
        "Explore",
        "LookAround",
        "MarkTraversableAndReplan",
        "DeclareInfeasible",
    ):
        assert any(line.endswith(" " + name) for line in lines), name
    solve = find(create_root(), "Solve")
    assert [c.name for c in solve.children] == ["AtGoal?", "Navigate", "ToolUseLoop", "DeclareInfeasible"]
    attempt = find(solve, "AttemptOrRecover")
    assert [c.name for c in attempt.children] == ["UseObjectAsTool", "RecoverFailedAttempt"]
    recover = find(solve, "RecoverFailedAttempt")
    assert [c.name for c in recover.children] == ["RecoverableFailure?", "PutDownIfHolding", "ArmsAwayAfterAttempt"]
    use = find(solve, "UseObject")
    assert [c.name for c in use.children] == [
        "GraspWithRecovery",
        "CarryWithReplans",
        "RefineDropPose",
        "DropObject",
        "BackOffToLook",
        "ArmsTucked",
        "VerifyPlacement",
    ]
    assert [c.name for c in find(solve, "Carry").children] == ["CarryOrRegrasp", "CarryToCrossing"]


def test_sense_and_navigate_draw_as_expected() -> None:
    from trees.escape import EscapeParams

    p = EscapeParams()
    assert render_tree(sense_subtree(p), "ascii") == (
        "[-] Sense\n"
        "    --> ReadOdometry\n"
        "    --> CaptureHeadFrame\n"
        "    --> TrackObstructions\n"
        "    --> UpdateScannedSpace\n"
        "    --> UpdateCandidates\n"
    )
    assert render_tree(navigate_subtree(p), "ascii") == (
        "[-] Navigate\n    --> RelaxedPlan\n    --> PathIsSound?\n    -^- PathStillValid?\n        --> FollowPath\n"
    )


def test_unknown_tree_parameters_and_bad_specs_are_user_errors() -> None:
    with pytest.raises(UserInputError, match="unknown escape tree parameter"):
        build_tree("trees.escape:create_root", {"no_such_knob": 1})
    with pytest.raises(UserInputError, match="MODULE:FUNCTION"):
        build_tree("trees.escape")
    with pytest.raises(UserInputError, match="no function"):
        build_tree("trees.escape:nope")


class _Broken(py_trees.behaviour.Behaviour):
    def update(self) -> Status:
        raise ZeroDivisionError("division by zero")


def test_an_exception_names_the_behaviour_that_raised_it() -> None:
    seq = py_trees.composites.Sequence("Outer", memory=False)
    seq.add_children([py_trees.behaviours.Success("Fine"), _Broken("Broken")])
    with pytest.raises(ZeroDivisionError) as info:
        seq.tick_once()
    culprit = behaviour_in_traceback(info.value)
    assert culprit is not None and culprit.name == "Broken"


def test_snapshots_are_printed_only_when_statuses_change() -> None:
    stream = io.StringIO()
    root = py_trees.composites.Sequence("Root", memory=False)
    root.add_child(Scripted("Leaf", [R, R, R, S], S))
    tree = py_trees.trees.BehaviourTree(root)
    snapshots = TreeSnapshots(stream, "ascii", lambda: 1.25)
    tree.add_visitor(snapshots.visitor)
    tree.add_post_tick_handler(snapshots)
    for _ in range(4):
        tree.tick()
    assert snapshots.printed == 2  # running, then success
    assert stream.getvalue().startswith("--- t = 1.25 s ---\n[-] Root [*]\n    --> Leaf [*]")


def test_progress_line() -> None:
    line = progress_line(12.3, 8.2, Pose2D(3.21, 4.05, 1.5708), "FollowPath: 6.2 m to go")
    assert line == "t   12.3 s | wall    8.2 s | RTF 1.50 | ( 3.21,  4.05,   90 deg) | FollowPath: 6.2 m to go"


def test_every_key_the_tree_registers_is_named_in_the_key_catalogue() -> None:
    from bt_envtool.behaviours.base import registered_keys
    from bt_envtool.behaviours.exploration import EXPLORE_COVERAGE

    catalogue = {v for k, v in vars(keys).items() if k.isupper() and isinstance(v, str) and v.startswith("/")}
    catalogue.add(EXPLORE_COVERAGE)
    used = registered_keys(create_root().iterate())
    assert set(used) <= catalogue, sorted(set(used) - catalogue)
    assert used[keys.PLAN]["write"] == ["RelaxedPlan"]
    assert "DeclareInfeasible" in used[keys.OUTCOME]["write"]


def test_a_carry_without_a_route_falls_back_on_a_regrasp() -> None:
    solve = find(create_root(), "Solve")
    carry = find(solve, "CarryOrRegrasp")
    assert [c.name for c in carry.children] == ["PlanCarry", "Regrasp"]
    assert [c.name for c in carry.children[1].children] == [
        "PlanRegrasp",
        "CarryToPutDown",
        "PutDownToRegrasp",
        "BackOffFromPutDown",
        "ArmsTuckedToRegrasp",
        "SeeObjectAgain",
        "GraspWithRecovery",
        "PlanCarryAfterRegrasp",
    ]


class CountedFailure(FailsWith):
    """FailsWith, counting its ticks."""

    def __init__(self, name: str, code: ErrorCode) -> None:
        super().__init__(name, code)
        self.ticks = 0

    def update(self) -> Status:
        self.ticks += 1
        return super().update()


@pytest.mark.parametrize(
    ("code", "holding", "tries"),
    [(ErrorCode.PATH_BLOCKED, True, 3), (ErrorCode.PATH_BLOCKED, False, 1), (ErrorCode.OBJECT_SLIPPED, True, 1)],
)
def test_a_carry_stopped_on_its_way_is_planned_again_while_the_object_is_held(
    root: Behaviour, code: ErrorCode, holding: bool, tries: int
) -> None:
    """A carry that ends path_blocked (floor it could not see, a base that got no further)
    with the object still in the hands is planned again from where it stands, twice, before
    the attempt fails and its recovery puts the object down; a slip, or empty hands, fails
    the attempt at once."""
    _up_to_a_candidate(root)
    script(root, "GraspWithRecovery", S)
    carry = CountedFailure("Carry", code)
    replace(root, "Carry", carry)
    put_down = script(root, "PutDownIfHolding", S)
    script(root, "ArmsAwayAfterAttempt", S)
    client = py_trees.blackboard.Client(name="hands")
    client.register_key(key=keys.HELD, access=py_trees.common.Access.WRITE)
    client.set(keys.HELD, object() if holding else None)
    for tick in range(1, tries + 1):
        assert put_down.ticks == 0
        _tick_numbered(root, tick)
    assert carry.ticks == tries and put_down.ticks == 1
