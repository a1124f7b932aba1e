"""Planning the arm motions of a grasp and of a drop (paper IV-D).

Given the hand poses of the pinch (:mod:`bt_envtool.skills.manipulation.grasp_geometry`) and the arms' current joint
positions, this computes everything the execution scripts stream:

* pre-grasp joint goals by IK within joint limits (random restarts), collision-free
  against the perceived object and its support (as boxes) and the robot's own body;
* an RRT-Connect path with smoothing per arm to its pre-grasp (OMPL), the left arm first,
  then the right arm planned around the left one at its pre-grasp;
* straight-line joint paths for moving in (the fingers straddle the object's edge, so the
  object itself is not an obstacle there, its support still is) and for lifting.

A drop reverses it: lower the hands to the drop height (or as near it as both arms reach),
retract them backwards off the object's near corners, raise them clear.

Planning reads only the robot's kinematic model and the perceived boxes; it never touches
the simulation. Units: metres, radians, seconds.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from bt_envtool.errors import SkillError
from bt_envtool.geometry import FloatArray, Validity
from bt_envtool.robot import ARMS, ArmKinematics, JointGroup, arms_floor_points
from bt_envtool.skills.manipulation.arm_collision import ArmCollisionChecker
from bt_envtool.skills.manipulation.arm_planning import ArmPlannerConfig, plan_arm_motion
from bt_envtool.skills.manipulation.grasp_geometry import HandPoses, tool_pose
from bt_envtool.skills.manipulation.ik import cartesian_path, solve_ik
from bt_envtool.skills.manipulation.map_obstacles import untouched_at
from bt_envtool.skills.manipulation.motion_scripts import DropMotion, GraspMotion, ReleaseMotion, timed
from bt_envtool.skills.perception.boxes import OrientedBox

_log = logging.getLogger(__name__)


@dataclass(frozen=True)
class GraspPlanningConfig:
    """Parameters of grasp and drop planning.

    Attributes:
        reach_speed: joint speed of the reach motions [rad/s] (fastest joint).
        ik_restarts: random IK restarts per pose.
        branch_tries: IK branches tried for a pre-grasp that can move in and lift.
        narrow_choices: of the branches that also lower the object, this many are compared
            and the one whose arm stands out least beside the base at the lift's end is
            kept (the arms carry in that posture: the loaded robot's width). 1 (the first)
            by default: with 8 (and ``branch_tries`` 16) the loaded robot is ~0.25 m
            narrower, but the regrasp e2e run (tests/e2e/data/regrasp_corridor.yaml) then
            chose a put-down place whose carry ends path_blocked before floor it never
            sees, and did not reach the goal (measured 2026-12-15; cause not traced).
        narrow_fallback: ``(narrow_choices, branch_tries)`` of the second plan
            :func:`plan_grasp` makes when the first one's arms leave the loaded robot no
            carry (its ``carries`` check).
        cartesian_step: resolution of straight-line hand paths [m].
        obstacle_margin: the object and support boxes grow by this for reaching [m].
        drop_height: tool height the hands lower the object to before releasing [m].
        release_step: where they cannot reach it, the next release heights tried [m].
        retract_distance: how far the hands pull back off the object [m].
        clear_height: tool height the hands rise to after the drop [m].
        planner: OMPL settings (seeded: runs are deterministic).
        seed: IK restarts' random seed.
    """

    reach_speed: float = 0.8
    ik_restarts: int = 30
    branch_tries: int = 8
    narrow_choices: int = 1
    narrow_fallback: tuple[int, int] = (8, 16)
    cartesian_step: float = 0.01
    obstacle_margin: float = 0.02
    drop_height: float = 0.18
    release_step: float = 0.05
    retract_distance: float = 0.12
    clear_height: float = 0.55
    planner: ArmPlannerConfig = field(default_factory=ArmPlannerConfig)
    seed: int = 0


@dataclass(frozen=True)
class PlannedGrasp:
    motion: GraspMotion
    planning_s: float  # wall-clock time of IK + RRT-Connect + Cartesian paths, both arms


def object_obstacles(
    object_box_base: OrientedBox, margin: float, support_inset: float = 0.10, jaw_clearance: float = 0.06
) -> tuple[OrientedBox, OrientedBox]:
    """The object and what holds it up, as boxes in the base frame.

    The support's shape is not perceived (the object hides it), so it is taken as a column
    under the object, ``support_inset`` [m] inside the object's edges and reaching up to
    ``jaw_clearance`` [m] below its bottom: anything wider or higher would leave the lower
    jaw no room under the edge, and the pinch could not work anyway.
    """
    (x, y, z), (sx, sy, sz), yaw = object_box_base.center, object_box_base.size, object_box_base.yaw
    obj = OrientedBox((x, y, z), (sx + 2 * margin, sy + 2 * margin, sz + 2 * margin), yaw)
    top = max(z - sz / 2 - jaw_clearance, 2e-3)
    support = OrientedBox(
        (x, y, top / 2), (max(sx - 2 * support_inset, 0.01), max(sy - 2 * support_inset, 0.01), top), yaw
    )
    return obj, support


def plan_grasp(
    kinematics: ArmKinematics,
    hands: HandPoses,
    current: Mapping[JointGroup, FloatArray],
    torso: float,
    object_box_base: OrientedBox,
    config: GraspPlanningConfig | None = None,
    extra_obstacles: Sequence[OrientedBox] = (),
    carries: Callable[[Mapping[JointGroup, FloatArray]], bool] | None = None,
) -> PlannedGrasp:
    """Plan the grasp motions from the arms' ``current`` joint positions to the tool poses
    of ``hands``; the object (and the column under it) as boxes in the base frame.

    ``carries`` (the arms' joint positions at the lift's end -> whether the loaded robot
    holding the object so has a carry route): where the first plan's arms leave none, the
    pinches are planned again keeping the narrowest of several branches
    (``narrow_fallback``), and that plan is taken if its arms have one. The arms carry in
    their lift posture, so it sets the loaded robot's width: 1.45 m with the elbows of the
    first branch out, about 0.25 m less with the narrowest (a 0.87 m board in gen_s1_0012,
    whose side room's door is 1.54 m).

    Raises IKFailed or ArmPlanningFailed (typed, with a message) when the grasp is not
    feasible from here.
    """
    c = config or GraspPlanningConfig()
    t0 = time.perf_counter()
    pinches = plan_pinches(kinematics, hands, current, torso, object_box_base, c, extra_obstacles)
    if carries is not None and not carries(_lifted(pinches)):
        pinches = _narrower_if_it_carries(
            pinches, carries, (kinematics, hands, current, torso, object_box_base), c, extra_obstacles
        )
    reach, move_in, lift = {}, {}, {}
    for arm, (branch, check) in pinches.items():
        move_in[arm], lift[arm] = branch.move_in, branch.lift
        lower, upper = kinematics.joint_limits(arm)
        path = plan_arm_motion(current[arm], branch.pregrasp, lower, upper, check, c.planner)
        reach[arm] = timed(path, c.reach_speed)
    elapsed = time.perf_counter() - t0
    _log.info("grasp planned in %.0f ms (IK, RRT-Connect, straight lines; both arms)", 1e3 * elapsed)
    return PlannedGrasp(GraspMotion(reach, ARMS, move_in, lift), elapsed)


def _lifted(pinches: Mapping[JointGroup, tuple[PinchBranch, object]]) -> dict[JointGroup, FloatArray]:
    return {arm: branch.lift[-1] for arm, (branch, _) in pinches.items()}


def _narrower_if_it_carries(
    pinches: dict[JointGroup, tuple[PinchBranch, ArmCollisionChecker]],
    carries: Callable[[Mapping[JointGroup, FloatArray]], bool],
    problem: tuple[ArmKinematics, HandPoses, Mapping[JointGroup, FloatArray], float, OrientedBox],
    c: GraspPlanningConfig,
    extra_obstacles: Sequence[OrientedBox],
) -> dict[JointGroup, tuple[PinchBranch, ArmCollisionChecker]]:
    """:func:`plan_grasp`'s second plan (the narrowest branches), if its arms carry; else ``pinches``."""
    choices, tries = c.narrow_fallback
    narrow = replace(c, narrow_choices=choices, branch_tries=max(tries, c.branch_tries))
    try:
        other = plan_pinches(*problem, narrow, extra_obstacles)
    except SkillError as exc:
        _log.info("no carry with the first arm posture, and no narrower one: %s", exc)
        return pinches
    if not carries(_lifted(other)):
        _log.info("no carry with the first arm posture, nor with the narrowest of %d branches", choices)
        return pinches
    _log.info("no carry with the first arm posture: the arms take the narrowest of %d branches", choices)
    return other


def plan_pinches(
    kinematics: ArmKinematics,
    hands: HandPoses,
    current: Mapping[JointGroup, FloatArray],
    torso: float,
    object_box_base: OrientedBox,
    config: GraspPlanningConfig | None = None,
    extra_obstacles: Sequence[OrientedBox] = (),
) -> dict[JointGroup, tuple[PinchBranch, ArmCollisionChecker]]:
    """Each arm's pinch (:func:`pinch_branch`), the left arm first, then the right arm with
    the left one at its pre-grasp; with the collision checker its reach to the pre-grasp
    must satisfy (the object and its support as obstacles, the other arm where it will be).
    Raises IKFailed when an arm has no branch that moves in and lifts."""
    c = config or GraspPlanningConfig()
    rng = np.random.default_rng(c.seed)
    obj, support = object_obstacles(object_box_base, c.obstacle_margin)
    out = {}
    placed = dict(current)
    for arm in ARMS:
        other = JointGroup.RIGHT_ARM if arm is JointGroup.LEFT_ARM else JointGroup.LEFT_ARM
        extra = untouched_at(kinematics, arm, torso, extra_obstacles, current[arm])
        check = ArmCollisionChecker(kinematics, arm, torso, (obj, support, *extra), other_arm_q=placed[other])
        touch = ArmCollisionChecker(kinematics, arm, torso, (support, *extra), other_arm_q=placed[other])
        branch = pinch_branch(kinematics, arm, hands, torso, current[arm], check, touch, rng, c)
        out[arm] = (branch, check)
        placed[arm] = branch.pregrasp
    return out


@dataclass(frozen=True)
class PinchBranch:
    """One arm's pinch on one IK branch: the pre-grasp configuration [rad], the straight
    move-in and lift (joint waypoints, N x n_joints [rad]), and whether from the lift's end
    the drop's lowering to ``drop_height`` and retract exist too."""

    pregrasp: FloatArray
    move_in: FloatArray
    lift: FloatArray
    lowers: bool


def pinch_branch(
    kinematics: ArmKinematics,
    arm: JointGroup,
    hands: HandPoses,
    torso: float,
    current: FloatArray,
    check: Validity,
    touch: Validity,
    rng: np.random.Generator,
    c: GraspPlanningConfig,
) -> PinchBranch:
    """A pre-grasp configuration from which the straight move in, the lift and, from the
    lift's end, the drop's lowering to ``drop_height`` and retract all exist. An IK branch
    near a joint limit can reach the pre-grasp and then not move in; and the arm carries
    and drops with its posture at the lift's end, so a branch that lifts with a joint near
    a limit may not lower the object later. The solution nearest the arm's current posture
    first, then ones near random postures; of the first ``narrow_choices`` that also drop
    that low, the one whose arm stands out least beside the base at the lift's end (the
    arms carry in that posture, so it sets the loaded robot's width: for a 1.0 x 0.8 m
    board the elbows stand 0.59 m from the base's axis in the narrowest of eight branches
    and 0.71-0.74 m in the first; 1.54 m wide with them out, the loaded robot met a 1.54 m
    door in generated gen_s1_0012); when no branch can also drop that low, the first that
    can move in and lift (``lowers`` False: :func:`plan_drop` then releases as low as it
    can). ``check`` validates the pre-grasp (collision-free against the object), ``touch``
    the move-in (the object's own edge exempt). Raises the last branch's IKFailed when
    none moves in and lifts."""
    lower, upper = kinematics.joint_limits(arm)
    last: SkillError | None = None
    fallback: PinchBranch | None = None
    lowering: list[tuple[float, PinchBranch]] = []
    for attempt in range(c.branch_tries):
        if len(lowering) >= c.narrow_choices:
            break
        seed = np.asarray(current, dtype=float)
        if attempt:
            lo, hi = np.where(np.isfinite(lower), lower, -np.pi), np.where(np.isfinite(upper), upper, np.pi)
            seed = rng.uniform(lo, hi)
        try:
            pre, move_in, lift = _pinch_motion(kinematics, arm, hands, torso, seed, check, touch, rng, c)
        except SkillError as exc:
            last = exc
            _log.debug("%s: pinch branch %d rejected: %s", arm.value, attempt, exc)
            continue
        try:
            _lower_and_retract(kinematics, arm, lift[-1], hands.lift[arm], c.drop_height, torso, c)
        except SkillError as exc:
            _log.debug("%s: pinch branch %d cannot lower the object to the drop height: %s", arm.value, attempt, exc)
            fallback = fallback or PinchBranch(pre, move_in, lift, False)
            continue
        out = float(np.abs(arms_floor_points(kinematics, {arm: lift[-1]}, torso)[:, 1]).max())
        lowering.append((out, PinchBranch(pre, move_in, lift, True)))
    if lowering:
        out, best = min(lowering, key=lambda t: t[0])  # the first of equals: deterministic
        _log.debug("%s: of %d pinch branches the arm stands out %.2f m at the narrowest", arm.value, len(lowering), out)
        return best
    if fallback is not None:
        _log.info("%s: no pinch branch lowers the object to %.2f m; keeping one that lifts", arm.value, c.drop_height)
        return fallback
    assert last is not None
    raise last


def _pinch_motion(
    kinematics: ArmKinematics,
    arm: JointGroup,
    hands: HandPoses,
    torso: float,
    seed: FloatArray,
    check: Validity,
    touch: Validity,
    rng: np.random.Generator,
    c: GraspPlanningConfig,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """One IK branch of :func:`pinch_branch`: the pre-grasp near ``seed``, the straight move
    in and the lift (SkillError when one of them does not exist)."""
    pre = solve_ik(
        kinematics,
        arm,
        hands.pregrasp[arm],
        torso,
        seed=seed,
        rng=rng,
        restarts=c.ik_restarts,
        is_valid=check,
        prefer_near=seed,
    )
    move_in = cartesian_path(
        kinematics, arm, pre, hands.pregrasp[arm], hands.grasp[arm], torso, step=c.cartesian_step, is_valid=touch
    )
    lift = cartesian_path(kinematics, arm, move_in[-1], hands.grasp[arm], hands.lift[arm], torso, step=c.cartesian_step)
    return pre, move_in, lift


def plan_drop(
    kinematics: ArmKinematics,
    current: Mapping[JointGroup, FloatArray],
    torso: float,
    config: GraspPlanningConfig | None = None,
) -> DropMotion:
    """Plan the drop from the hands' current poses: down to the release height, back by
    ``retract_distance``, then up as far as a straight line goes (at most to
    ``clear_height``; with the hands close to the body a joint limit stops it earlier; the
    object lies on the floor by then, and the tuck that follows is planned). Straight
    lines, IK seeded along them.

    The release height is ``drop_height`` where both arms can lower and retract there, else
    the lowest height on a ``release_step`` grid above it where they can: the posture an
    arm lifted and carried with can meet a joint limit on the way down (the PR2's straight
    wrist when the hands hold a wide board high), and a release a little higher still lays
    the object down, where refusing to release leaves it in the hands. Raises IKFailed
    when the hands can neither lower nor retract from where they are."""
    c = config or GraspPlanningConfig()
    starts = {arm: kinematics.tool_pose(arm, current[arm], torso) for arm in ARMS}
    top = min(float(p[2, 3]) for p in starts.values())
    heights = [*np.arange(c.drop_height, top - 1e-9, c.release_step), top]
    lower, retract, raise_clear = {}, {}, {}
    last: SkillError | None = None
    for height in heights:
        try:
            for arm in ARMS:
                lower[arm], retract[arm] = _lower_and_retract(
                    kinematics, arm, current[arm], starts[arm], height, torso, c
                )
        except SkillError as exc:
            last = exc
            continue
        if height > c.drop_height:
            _log.info("drop: releasing at %.2f m, the lowest the arms reach (not %.2f m)", height, c.drop_height)
        break
    else:
        assert last is not None
        raise last
    for arm in ARMS:
        x, y = starts[arm][0, 3] - c.retract_distance, starts[arm][1, 3]
        back = tool_pose((x, y, height), starts[arm][:3, :3])
        raise_clear[arm] = retract[arm][-1:]
        for up in np.arange(c.clear_height, height + 0.05, -0.05):
            high = tool_pose((x, y, up), starts[arm][:3, :3])
            try:
                raise_clear[arm] = cartesian_path(
                    kinematics, arm, retract[arm][-1], back, high, torso, step=c.cartesian_step
                )
                break
            except SkillError:
                continue
    return DropMotion(lower, retract, raise_clear)


def _lower_and_retract(
    kinematics: ArmKinematics,
    arm: JointGroup,
    q: FloatArray,
    start: FloatArray,
    height: float,
    torso: float,
    c: GraspPlanningConfig,
) -> tuple[FloatArray, FloatArray]:
    """From the arm at ``q`` (tool pose ``start``): the straight line down to tool height
    ``height`` [m] and, from its end, the line ``retract_distance`` back, at the start's
    orientation. Raises IKFailed when either does not exist."""
    x, y, _ = start[:3, 3]
    low = tool_pose((x, y, height), start[:3, :3])
    back = tool_pose((x - c.retract_distance, y, height), start[:3, :3])
    down = cartesian_path(kinematics, arm, q, start, low, torso, step=c.cartesian_step)
    return down, cartesian_path(kinematics, arm, down[-1], low, back, torso, step=c.cartesian_step)


def plan_release(
    kinematics: ArmKinematics,
    current: Mapping[JointGroup, FloatArray],
    torso: float,
    back: float = 0.10,
    up: float = 0.12,
    config: GraspPlanningConfig | None = None,
) -> ReleaseMotion:
    """Straight back by ``back`` and up by ``up`` [m] from each hand's current pose (the
    object is let go first, so it is not an obstacle); an arm whose line fails keeps still."""
    c = config or GraspPlanningConfig()
    retract = {}
    for arm in ARMS:
        start = kinematics.tool_pose(arm, current[arm], torso)
        end = start.copy()
        end[:3, 3] += start[:3, :3] @ np.array([-back, 0.0, 0.0]) + np.array([0.0, 0.0, up])
        try:
            retract[arm] = cartesian_path(kinematics, arm, current[arm], start, end, torso, step=c.cartesian_step)
        except SkillError as exc:
            _log.info("release: %s stays where it is (%s)", arm.value, exc)
            retract[arm] = np.asarray(current[arm], dtype=float)[None, :]
    return ReleaseMotion(retract)
