"""Arm postures without an object in the hands: the joint goals of a posture of the tools
(the "ready" posture clear of walls and furniture) and the arms' collision-free motions to
them (RRT-Connect, one arm after the other).

Units: metres, radians; poses in the base frame.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence

import numpy as np

from bt_envtool.errors import IKFailed
from bt_envtool.geometry import FloatArray
from bt_envtool.robot import ARMS, ArmKinematics, JointGroup
from bt_envtool.skills.manipulation.arm_collision import ArmCollisionChecker
from bt_envtool.skills.manipulation.arm_planning import plan_arm_motion
from bt_envtool.skills.manipulation.grasp_geometry import GraspConfig, ready_poses
from bt_envtool.skills.manipulation.grasp_planning import GraspPlanningConfig
from bt_envtool.skills.manipulation.ik import solve_ik
from bt_envtool.skills.manipulation.map_obstacles import untouched_at
from bt_envtool.skills.manipulation.motion_scripts import Trajectory, timed
from bt_envtool.skills.perception.boxes import OrientedBox

_log = logging.getLogger(__name__)


def plan_posture(
    kinematics: ArmKinematics,
    targets: Mapping[JointGroup, FloatArray | Sequence[FloatArray]],
    current: Mapping[JointGroup, FloatArray],
    torso: float,
    obstacles: Sequence[OrientedBox] = (),
    config: GraspPlanningConfig | None = None,
) -> dict[JointGroup, FloatArray]:
    """Joint goals for tool ``targets`` (e.g. the ready posture), IK seeded at ``current``,
    clear of ``obstacles``. An arm's target may be a sequence of alternatives (4x4 tool
    poses), tried in order: the first with a solution is taken. Raises the last IKFailed
    of an arm none of whose targets has one."""
    c = config or GraspPlanningConfig()
    rng = np.random.default_rng(c.seed)
    out = {}
    for arm in ARMS:
        check = ArmCollisionChecker(kinematics, arm, torso, obstacles)
        options = targets[arm]
        last: IKFailed | None = None
        for target in [options] if isinstance(options, np.ndarray) else options:
            try:
                out[arm] = solve_ik(
                    kinematics, arm, target, torso, seed=current[arm], rng=rng, restarts=c.ik_restarts, is_valid=check
                )
                break
            except IKFailed as exc:
                last = exc
                _log.info("posture: no IK for %s's tool at %s: %s", arm.value, np.round(target[:3, 3], 2), exc)
        else:
            assert last is not None
            raise last
    return out


# The "ready" hands (x ahead, y out) [m], in order: where a wall or furniture beside the base
# leaves the arm no room 0.60 m out, further in and further forward (0.50 m and 0.45 m out
# 0.30 m ahead are outside the PR2's joint limits with the pads forward, 0.45 m out 0.40 m
# ahead is not: measured at gen_s1_0031's stance, all heights 0.75-0.95 m). The hands stay
# high (``ready_tool``'s height), above any board the arms can pinch.
READY_HANDS = ((0.30, 0.60), (0.30, 0.55), (0.40, 0.50), (0.45, 0.45))


def plan_ready_posture(
    kinematics: ArmKinematics,
    current: Mapping[JointGroup, FloatArray],
    torso: float,
    obstacles: Sequence[OrientedBox] = (),
) -> dict[JointGroup, FloatArray]:
    """Joint goals of the "ready" posture clear of ``obstacles``, each arm at the first of
    :data:`READY_HANDS` where it has a collision-free IK solution (seeded at ``current``).
    Raises the last IKFailed of an arm that fits none."""
    rz = GraspConfig().ready_tool[2]
    options = [ready_poses(GraspConfig(ready_tool=(ahead, side, rz))) for ahead, side in READY_HANDS]
    return plan_posture(kinematics, {arm: [o[arm] for o in options] for arm in ARMS}, current, torso, obstacles)


def plan_posture_motion(
    kinematics: ArmKinematics,
    goals: Mapping[JointGroup, FloatArray],
    current: Mapping[JointGroup, FloatArray],
    torso: float,
    obstacles: Sequence[OrientedBox] = (),
    config: GraspPlanningConfig | None = None,
) -> dict[JointGroup, Trajectory]:
    """Collision-free timed paths (RRT-Connect) of both arms to joint ``goals``, one arm
    after the other (the second planned around the first at its goal), in the order they
    must be executed (the returned dict's order).

    The PR2's tuck folds the arms close to each other and to the body: near its start an arm
    may touch the conservative hulls (``ArmCollisionChecker.escaping``), and when its goal
    (the tuck) overlaps the other arm's model it is planned without the arm-vs-arm check.
    """
    c = config or GraspPlanningConfig()
    out = {}
    placed = dict(current)
    # Right arm first: leaving the tuck, the left hand lies under the right shoulder.
    for arm in (JointGroup.RIGHT_ARM, JointGroup.LEFT_ARM):
        other = JointGroup.RIGHT_ARM if arm is JointGroup.LEFT_ARM else JointGroup.LEFT_ARM
        start = np.asarray(current[arm], dtype=float)
        mine = untouched_at(kinematics, arm, torso, obstacles, start)
        check = ArmCollisionChecker(kinematics, arm, torso, mine, other_arm_q=placed[other])
        # Near its start the arm may already touch the robot's (over-filling) hulls.
        valid = check.escaping(start)
        if not valid(np.asarray(goals[arm], dtype=float)):
            _log.debug("%s: goal overlaps the other arm's model; not checking arm vs arm", arm.value)
            valid = ArmCollisionChecker(kinematics, arm, torso, mine).escaping(start)
        lower, upper = kinematics.joint_limits(arm)
        out[arm] = timed(plan_arm_motion(start, goals[arm], lower, upper, valid, c.planner), c.reach_speed)
        placed[arm] = goals[arm]
    return out
