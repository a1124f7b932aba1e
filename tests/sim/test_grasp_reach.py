"""The grasp stance's standoff with the real PR2 kinematics (SAPIEN's Pinocchio model, no
stepping): a board resting high is out of the elbow's reach from 0.38 m behind its near
edge, and the standoff :func:`choose_standoff` picks lets both arms pinch, lift and lower
every board the building generator draws, with the dock off its stance."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bt_envtool.errors import IKFailed
from bt_envtool.geometry import Pose2D
from bt_envtool.robot import ARMS, ArmKinematics, JointGroup
from bt_envtool.scenario_loader import load_scenario, resolve_scenario
from bt_envtool.skills.manipulation.grasp_geometry import BoxEstimate, GraspConfig, hand_poses, ready_poses
from bt_envtool.skills.manipulation.grasp_planning import PlannedGrasp, plan_drop, plan_grasp
from bt_envtool.skills.manipulation.grasp_reach import choose_standoff
from bt_envtool.skills.manipulation.grasp_stance import grasp_stance
from bt_envtool.skills.manipulation.posture_planning import plan_posture
from bt_envtool.skills.perception.boxes import OrientedBox
from sim_sapien.robot import SapienRobot
from sim_sapien.world import SapienWorld

# gen_s1_0001's board (seed 1 of the generated suite): 1.308 x 0.763 m on a 0.547 m pedestal.
HIGH_NARROW = BoxEstimate((4.782, 9.859), 0.6117, 1.308, 0.763, 0.03, 0.577)


@pytest.fixture(scope="module")
def kin() -> ArmKinematics:
    world = SapienWorld(load_scenario(resolve_scenario("damaged_building")))
    return SapienRobot(world).kinematics


@pytest.fixture(scope="module")
def ready(kin: ArmKinematics) -> dict[JointGroup, np.ndarray]:
    """The arms in the "ready" posture, as the tree holds them when it grasps."""
    tucked = {
        JointGroup.LEFT_ARM: np.array([0.06, 1.25, 1.79, -1.68, -1.73, -0.10, -0.09]),
        JointGroup.RIGHT_ARM: np.array([-0.023593, 1.1072800, -1.5566882, -2.124408, -1.4175, -1.8417, 0.21436]),
    }
    return plan_posture(kin, ready_poses(), tucked, 0.0)


def _grasp_from(
    kin: ArmKinematics, ready: dict[JointGroup, np.ndarray], box: BoxEstimate, base: Pose2D
) -> PlannedGrasp:
    """The grasp as GraspObject plans it for the base standing at ``base``."""
    hands = hand_poses(box, base)
    centre = base.to_local(box.center_xy)
    z = box.top_height - box.thickness / 2
    obj = OrientedBox((float(centre[0]), float(centre[1]), z), (box.length, box.width, 0.03), hands.held_box.yaw)
    return plan_grasp(kin, hands, ready, 0.0, obj)


def _board(width: float, pedestal: float, yaw: float = 2.0) -> BoxEstimate:
    return BoxEstimate((3.0, 4.0), yaw, 1.1, width, 0.03, pedestal + 0.03)


def test_from_0_38_m_behind_a_board_resting_high_the_lift_needs_more_elbow_than_the_pr2_has(
    kin: ArmKinematics, ready: dict[JointGroup, np.ndarray]
) -> None:
    stance = grasp_stance(HIGH_NARROW, HIGH_NARROW.yaw, GraspConfig(near_edge_ahead=0.38))
    with pytest.raises(IKFailed, match=r"straight (left|right)_arm move .* outside joint limits"):
        _grasp_from(kin, ready, HIGH_NARROW, stance.base_pose)


@pytest.mark.parametrize(
    ("box", "what"),
    [
        (HIGH_NARROW, "gen_s1_0001's board"),
        (_board(0.75, 0.55), "the narrowest board on the highest pedestal"),
        (_board(0.90, 0.40, yaw=-0.7), "the widest board on the lowest pedestal"),
    ],
)
def test_from_the_chosen_stance_both_arms_pinch_lift_and_lower_the_board_within_their_joint_limits(
    kin: ArmKinematics, ready: dict[JointGroup, np.ndarray], box: BoxEstimate, what: str
) -> None:
    config = choose_standoff(kin, box, ready, 0.0)
    stance = grasp_stance(box, box.yaw, config)
    b = stance.base_pose
    back = Pose2D(b.x - 0.02 * math.cos(b.yaw), b.y - 0.02 * math.sin(b.yaw), b.yaw + 0.03)
    forward = Pose2D(b.x + 0.02 * math.cos(b.yaw), b.y + 0.02 * math.sin(b.yaw), b.yaw - 0.03)
    for base in (b, back, forward):  # on the stance, and docked 2 cm and 2 degrees off it
        planned = _grasp_from(kin, ready, box, base)
        for arm in ARMS:
            lower, upper = kin.joint_limits(arm)
            for path in (planned.motion.move_in[arm], planned.motion.lift[arm]):
                assert np.all(path >= lower - 1e-6) and np.all(path <= upper + 1e-6), what
        drop = plan_drop(kin, {a: planned.motion.lift[a][-1] for a in ARMS}, 0.0)
        released = [float(kin.tool_pose(a, drop.lower[a][-1], 0.0)[2, 3]) for a in ARMS]
        assert released == pytest.approx([0.18, 0.18], abs=0.005), f"{what}: released at {released} m"


def test_of_the_pinch_branches_the_arms_carry_in_the_one_that_stands_out_least(
    kin: ArmKinematics, ready: dict[JointGroup, np.ndarray]
) -> None:
    """The arms carry in their posture at the lift's end: it sets the loaded robot's width
    (generated gen_s1_0012: 1.54 m with the elbows out, at a 1.54 m door)."""
    from bt_envtool.robot import arms_floor_points
    from bt_envtool.skills.manipulation.grasp_planning import GraspPlanningConfig, pinch_branch

    box = BoxEstimate((3.0, 4.0), 0.0, 1.0, 0.8, 0.03, 0.48)
    hands = hand_poses(box, grasp_stance(box, 0.0, GraspConfig()).base_pose)

    def out(choices: int) -> list[float]:
        config = GraspPlanningConfig(narrow_choices=choices, branch_tries=16)
        widths = []
        for arm in ARMS:
            b = pinch_branch(kin, arm, hands, 0.0, ready[arm], _free, _free, np.random.default_rng(0), config)
            assert b.lowers
            widths.append(float(np.abs(arms_floor_points(kin, {arm: b.lift[-1]}, 0.0)[:, 1]).max()))
        return widths

    first, chosen = out(1), out(8)  # (not the default yet: see GraspPlanningConfig.narrow_choices)
    assert all(c <= f + 1e-9 for c, f in zip(chosen, first, strict=True))
    assert max(first) > 0.7 and max(chosen) < 0.62, (first, chosen)


def _free(q: np.ndarray) -> bool:
    return True


def test_beside_a_wall_the_arms_take_a_ready_posture_and_a_reach_that_keep_clear_of_it(
    kin: ArmKinematics, ready: dict[JointGroup, np.ndarray]
) -> None:
    """Generated gen_s1_0031: its board lies 0.6 m from the room's west wall, and the base
    docked with the wall 0.75 m to its left. Planned against the object alone, the ready
    posture put the left elbow into the wall and the reach to the pre-grasp ran through it
    (in SAPIEN the arm stopped there and the grasp closed on nothing, twice). With the
    static map's walls as obstacles, both keep clear of it."""
    from bt_envtool.scenario import Wall
    from bt_envtool.skills.manipulation.arm_collision import ArmCollisionChecker
    from bt_envtool.skills.manipulation.map_obstacles import map_obstacles_near
    from bt_envtool.skills.manipulation.posture_planning import plan_ready_posture

    board = BoxEstimate((1.04, 12.3855), 1.3191, 1.305, 0.817, 0.035, 0.533)
    base = Pose2D(0.7729, 11.3469, 1.3191)
    walls = map_obstacles_near(base, [Wall((0.0, 0.0), (0.0, 14.0), 0.1)], [], 1.2)
    clear = {arm: ArmCollisionChecker(kin, arm, 0.0, walls) for arm in ARMS}
    assert not clear[JointGroup.LEFT_ARM](ready[JointGroup.LEFT_ARM])  # the old ready posture: in the wall
    tucked = {
        JointGroup.LEFT_ARM: np.array([0.06, 1.25, 1.79, -1.68, -1.73, -0.10, -0.09]),
        JointGroup.RIGHT_ARM: np.array([-0.023593, 1.1072800, -1.5566882, -2.124408, -1.4175, -1.8417, 0.21436]),
    }
    ready_here = plan_ready_posture(kin, tucked, 0.0, walls)  # as MoveArmsTo plans it
    assert all(clear[arm](ready_here[arm]) for arm in ARMS)
    hands = hand_poses(board, base)
    centre = base.to_local(board.center_xy)
    obj = OrientedBox((float(centre[0]), float(centre[1]), 0.5155), (1.305, 0.817, 0.03), hands.held_box.yaw)
    grasp = plan_grasp(kin, hands, ready_here, 0.0, obj, None, walls)
    for arm in ARMS:
        assert all(clear[arm](q) for q in np.asarray(grasp.motion.reach[arm].positions)), arm


def test_where_the_elbows_out_leave_no_carry_the_grasp_lifts_in_the_narrowest_posture_that_has_one(
    kin: ArmKinematics, ready: dict[JointGroup, np.ndarray]
) -> None:
    """plan_grasp's ``carries`` check (GraspObject passes the carry planner's answer for the
    loaded footprint those arms make): with the first branches' elbows out, a carry that
    needs the robot no wider than the narrowest branches make it gets those; a check no
    posture passes keeps the first plan; without a check nothing changes."""
    from bt_envtool.robot import arms_floor_points

    box = BoxEstimate((3.0, 4.0), 0.0, 1.0, 0.8, 0.03, 0.48)
    base = grasp_stance(box, 0.0, GraspConfig()).base_pose
    hands = hand_poses(box, base)
    obj = OrientedBox((float(base.to_local(box.center_xy)[0]), 0.0, 0.465), (1.0, 0.8, 0.03), hands.held_box.yaw)

    def half_width(planned: PlannedGrasp) -> float:
        lifted = {a: planned.motion.lift[a][-1] for a in ARMS}
        return float(np.abs(arms_floor_points(kin, lifted, 0.0)[:, 1]).max())

    first = half_width(plan_grasp(kin, hands, ready, 0.0, obj))
    asked: list[float] = []

    def fits(q: dict[JointGroup, np.ndarray]) -> bool:  # a door the loaded robot passes only this narrow
        asked.append(float(np.abs(arms_floor_points(kin, dict(q), 0.0)[:, 1]).max()))
        return asked[-1] < 0.62

    narrow = half_width(plan_grasp(kin, hands, ready, 0.0, obj, None, (), fits))
    assert first > 0.7 and narrow < 0.62, (first, narrow)
    assert len(asked) == 2  # the first plan, then the narrow one
    kept = half_width(plan_grasp(kin, hands, ready, 0.0, obj, None, (), lambda q: False))
    assert kept == pytest.approx(first)


def test_with_a_wall_0_6_m_beside_the_base_the_ready_hands_come_in_and_forward_clear_of_it(
    kin: ArmKinematics,
) -> None:
    """The hands 0.60 m and 0.55 m out (the ready posture and its first fallback) have no
    collision-free IK with the wall 0.60 m to the left; the left hand then stands further
    forward and in (``READY_HANDS``), the right one, away from the wall, where it always
    does."""
    from bt_envtool.scenario import Wall
    from bt_envtool.skills.manipulation.arm_collision import ArmCollisionChecker
    from bt_envtool.skills.manipulation.map_obstacles import map_obstacles_near
    from bt_envtool.skills.manipulation.posture_planning import plan_ready_posture

    base = Pose2D(0.6, 5.0, math.pi / 2)  # facing +y: the wall x = 0 on the left
    walls = map_obstacles_near(base, [Wall((0.0, 0.0), (0.0, 14.0), 0.1)], [], 1.2)
    tucked = {
        JointGroup.LEFT_ARM: np.array([0.06, 1.25, 1.79, -1.68, -1.73, -0.10, -0.09]),
        JointGroup.RIGHT_ARM: np.array([-0.023593, 1.1072800, -1.5566882, -2.124408, -1.4175, -1.8417, 0.21436]),
    }
    with pytest.raises(IKFailed):
        plan_posture(kin, ready_poses(GraspConfig(ready_tool=(0.30, 0.55, 0.85))), tucked, 0.0, walls)
    ready_here = plan_ready_posture(kin, tucked, 0.0, walls)
    left = kin.tool_pose(JointGroup.LEFT_ARM, ready_here[JointGroup.LEFT_ARM], 0.0)[:3, 3]
    right = kin.tool_pose(JointGroup.RIGHT_ARM, ready_here[JointGroup.RIGHT_ARM], 0.0)[:3, 3]
    assert left[1] < 0.55 and left[0] > 0.35, left
    assert right == pytest.approx([0.30, -0.60, 0.85], abs=0.01)
    assert all(ArmCollisionChecker(kin, arm, 0.0, walls)(ready_here[arm]) for arm in ARMS)
