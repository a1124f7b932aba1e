"""Arm skills with the real PR2 kinematics (SAPIEN's Pinocchio model, no stepping): IK,
the arm collision checker (checked against python-fcl's exact hull distances), RRT-Connect
reaches around a board on a pedestal, and straight-line lifts.
"""

from __future__ import annotations

import math

import fcl
import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from bt_envtool.errors import IKFailed
from bt_envtool.robot import ArmKinematics, JointGroup
from bt_envtool.scenario_loader import load_scenario, resolve_scenario
from bt_envtool.skills.manipulation.arm_collision import ArmCollisionChecker
from bt_envtool.skills.manipulation.arm_planning import ArmPlannerConfig, densify, plan_arm_motion
from bt_envtool.skills.manipulation.ik import cartesian_path, pose_error, solve_ik
from bt_envtool.skills.perception.boxes import OrientedBox
from sim_sapien.robot import SapienRobot
from sim_sapien.world import SapienWorld

LEFT, RIGHT = JointGroup.LEFT_ARM, JointGroup.RIGHT_ARM
BOARD = OrientedBox((0.85, 0.0, 0.465), (0.8, 1.0, 0.03))  # base frame
PEDESTAL = OrientedBox((0.85, 0.0, 0.225), (0.4, 0.4, 0.45))
# The real PR2's tuck (pr2_tuck_arms_action); the left one is PR2Config.arm_tucked.
LEFT_TUCKED = np.array([0.06, 1.25, 1.79, -1.68, -1.73, -0.10, -0.09])
RIGHT_TUCKED = np.array([-0.023593, 1.1072800, -1.5566882, -2.124408, -1.4175, -1.8417, 0.21436])


@pytest.fixture(scope="module")
def kin() -> ArmKinematics:
    world = SapienWorld(load_scenario(resolve_scenario("damaged_building")))
    return SapienRobot(world).kinematics


def _pose(xyz: tuple[float, float, float], fingers_vertical: bool = False) -> np.ndarray:
    """Tool pose pointing forward (+x); fingers opening vertically when asked."""
    T = np.eye(4)
    if fingers_vertical:
        T[:3, :3] = Rotation.from_euler("x", 90.0, degrees=True).as_matrix()
    T[:3, 3] = xyz
    return T


def _ready(kin: ArmKinematics, group: JointGroup, checker: ArmCollisionChecker | None = None) -> np.ndarray:
    side = 1.0 if group is LEFT else -1.0
    seed = LEFT_TUCKED if group is LEFT else RIGHT_TUCKED
    return solve_ik(
        kin, group, _pose((0.35, side * 0.55, 0.85)), 0.0, seed=seed, rng=np.random.default_rng(0), is_valid=checker
    )


def _fcl_hull(vertices: np.ndarray) -> fcl.Convex:
    hull = trimesh.convex.convex_hull(vertices)
    faces = np.c_[np.full(len(hull.faces), 3), hull.faces].ravel()
    return fcl.Convex(np.asarray(hull.vertices), len(hull.faces), faces)


def _fcl_box(box: OrientedBox) -> fcl.CollisionObject:
    c, s = math.cos(box.yaw), math.sin(box.yaw)
    R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return fcl.CollisionObject(fcl.Box(*box.size), fcl.Transform(R, np.array(box.center)))


class ExactBoxDistance:
    """Smallest distance [m] between the arm's link hulls and boxes, by python-fcl."""

    def __init__(self, kin: ArmKinematics, group: JointGroup, boxes: list[OrientedBox]) -> None:
        self.kin, self.group = kin, group
        self.links = {name: [_fcl_hull(h) for h in hulls] for name, hulls in kin.link_hulls(group).items()}
        self.boxes = [_fcl_box(b) for b in boxes]

    def __call__(self, q: np.ndarray) -> float:
        poses = self.kin.link_poses(self.group, q, 0.0)
        best = math.inf
        for name, geoms in self.links.items():
            T = poses[name]
            for geom in geoms:
                link = fcl.CollisionObject(geom, fcl.Transform(T[:3, :3], T[:3, 3]))
                for box in self.boxes:
                    best = min(best, fcl.distance(link, box, fcl.DistanceRequest(), fcl.DistanceResult()))
        return best


def test_ik_reaches_a_pose_within_limits(kin):
    lower, upper = kin.joint_limits(LEFT)
    target = _pose((0.35, 0.55, 0.85))
    q = solve_ik(kin, LEFT, target, 0.0, seed=LEFT_TUCKED, rng=np.random.default_rng(0))
    assert np.all((q >= lower) & (q <= upper))
    dp, dr = pose_error(kin.tool_pose(LEFT, q, 0.0), target)
    assert dp < 0.005 and dr < math.radians(2.0)


def test_ik_raises_for_a_pose_two_metres_away(kin):
    with pytest.raises(IKFailed, match=r"\(2\.000, -0\.500, 0\.800\) m"):
        solve_ik(kin, RIGHT, _pose((2.0, -0.5, 0.8)), 0.0, seed=RIGHT_TUCKED, rng=np.random.default_rng(0), restarts=10)


def test_checker_accepts_the_tucked_posture_and_flags_a_box_around_the_forearm(kin):
    assert ArmCollisionChecker(kin, LEFT, 0.0, [])(LEFT_TUCKED)
    assert ArmCollisionChecker(kin, LEFT, 0.0, [], other_arm_q=RIGHT_TUCKED)(LEFT_TUCKED)
    assert ArmCollisionChecker(kin, RIGHT, 0.0, [], other_arm_q=LEFT_TUCKED)(RIGHT_TUCKED)
    ready = _ready(kin, LEFT)
    assert ArmCollisionChecker(kin, LEFT, 0.0, [], other_arm_q=RIGHT_TUCKED)(ready)
    forearm = kin.link_poses(LEFT, ready, 0.0)["l_forearm_link"]
    middle = forearm[:3, :3] @ np.array([0.2, 0.0, 0.0]) + forearm[:3, 3]  # 20 cm along the forearm
    box = OrientedBox(tuple(middle), (0.08, 0.08, 0.08))
    checker = ArmCollisionChecker(kin, LEFT, 0.0, [box], other_arm_q=RIGHT_TUCKED)
    assert not checker(ready)
    assert "l_forearm_link" in checker.colliding_links(ready)


def test_escaping_plans_out_of_arms_tucked_through_each_other(kin):
    mirrored = LEFT_TUCKED * np.array([-1.0, 1.0, -1.0, 1.0, -1.0, 1.0, -1.0])  # right arm as the left's mirror
    strict = ArmCollisionChecker(kin, LEFT, 0.0, [BOARD, PEDESTAL], other_arm_q=mirrored)
    assert not strict(LEFT_TUCKED)  # the forearms cross: a real interpenetration
    ready = _ready(kin, LEFT, strict)
    lower, upper = kin.joint_limits(LEFT)
    path = plan_arm_motion(LEFT_TUCKED, ready, lower, upper, strict.escaping(LEFT_TUCKED))
    far = np.max(np.abs(path - LEFT_TUCKED), axis=1) > 1.0
    assert far.any() and all(strict(q) for q in path[far])


def test_checker_never_accepts_a_configuration_that_fcl_sees_within_the_margin(kin):
    boxes = [OrientedBox((0.55, 0.35, 0.75), (0.3, 0.2, 0.3), 0.4), BOARD, PEDESTAL]
    checker = ArmCollisionChecker(kin, LEFT, 0.0, boxes, include_body=False, margin=0.01)
    exact = ExactBoxDistance(kin, LEFT, boxes)
    lower, upper = kin.joint_limits(LEFT)
    lo, hi = np.where(np.isfinite(lower), lower, -math.pi), np.where(np.isfinite(upper), upper, math.pi)
    accepted = rejected_far = 0
    for q in np.random.default_rng(5).uniform(lo, hi, size=(150, 7)):
        distance = exact(q)
        if checker(q):
            accepted += 1
            assert distance > 0.01, q
            assert checker.min_clearance(q) <= distance + 1e-6
        elif distance > 0.05:
            rejected_far += 1
    assert accepted > 40
    assert rejected_far <= 3  # conservative, but not much


@pytest.mark.parametrize("group", [LEFT, RIGHT])
def test_planned_reach_to_a_pregrasp_beside_the_board_is_collision_free(kin, group):
    side = 1.0 if group is LEFT else -1.0
    other = RIGHT_TUCKED if group is LEFT else LEFT_TUCKED
    checker = ArmCollisionChecker(kin, group, 0.0, [BOARD, PEDESTAL], other_arm_q=other)
    ready = _ready(kin, group, checker)
    pregrasp = _pose((0.40, side * 0.30, 0.465), fingers_vertical=True)  # 5 cm before the near edge
    goal = solve_ik(kin, group, pregrasp, 0.0, seed=ready, rng=np.random.default_rng(1), is_valid=checker)
    lower, upper = kin.joint_limits(group)
    path = plan_arm_motion(ready, goal, lower, upper, checker, ArmPlannerConfig(seed=3))
    assert np.array_equal(path[0], ready) and path[-1] == pytest.approx(goal)
    assert np.max(np.abs(np.diff(path, axis=0))) <= 0.05 + 1e-9
    fine = densify(path, 0.0125)
    assert all(checker(q) for q in fine)
    exact = ExactBoxDistance(kin, group, [BOARD, PEDESTAL])
    assert min(exact(q) for q in fine[::4]) > 0.01
    dp, _ = pose_error(kin.tool_pose(group, path[-1], 0.0), pregrasp)
    assert dp < 0.005


def test_cartesian_lift_of_a_hand_at_a_grasp_pose(kin):
    grasp = _pose((0.47, 0.30, 0.465), fingers_vertical=True)  # fingers straddle the near edge
    ready = _ready(kin, LEFT)
    q_grasp = solve_ik(kin, LEFT, grasp, 0.0, seed=ready, rng=np.random.default_rng(2))
    lifted = grasp.copy()
    lifted[2, 3] += 0.15
    path = cartesian_path(kin, LEFT, q_grasp, grasp, lifted, 0.0)
    assert len(path) == 16
    assert np.max(np.abs(np.diff(path, axis=0))) <= 0.15
    tips = np.array([kin.tool_pose(LEFT, q, 0.0)[:3, 3] for q in path])
    assert np.allclose(tips[:, :2], grasp[:2, 3], atol=0.005)  # straight up
    assert tips[-1, 2] == pytest.approx(0.615, abs=0.005)
    _, dr = pose_error(kin.tool_pose(LEFT, path[-1], 0.0), lifted)
    assert dr < math.radians(2.0)


def test_a_continuous_joint_commanded_a_whole_turn_away_does_not_swing_the_hand(world_factory) -> None:
    """A plan may give a roll joint's angle wrapped differently from where the joint stands
    (-4.3 rad there, +1.98 rad in the plan: the same angle). The joint takes the short way,
    so the hand stays put instead of sweeping a circle through whatever is beside it."""
    world = world_factory("damaged_building")
    robot = SapienRobot(world)
    ready = np.array([-1.38, 0.46, -2.22, -1.75, -4.30, -0.81, 0.69])  # measured in a grasp
    robot.set_joint_targets(RIGHT, ready)
    robot.step(4.0)
    start = world.pr2.link_poses()["r_gripper_tool_frame"][:3, 3]
    roll = robot.joint_positions(RIGHT)[4]
    assert roll < -math.pi  # the joint really stands beyond -pi, so that the test can fail
    wrapped = ready.copy()
    wrapped[4] += 2.0 * math.pi
    robot.set_joint_targets(RIGHT, wrapped)
    travel = 0.0
    for _ in range(20):
        robot.step(0.05)
        here = world.pr2.link_poses()["r_gripper_tool_frame"][:3, 3]
        travel = max(travel, float(np.linalg.norm(here - start)))
    # Holding still, the hand wanders about 2 cm as the arm settles; a whole turn of the
    # forearm sweeps it through a circle some 0.3 m across.
    assert travel < 0.05, f"the hand swung {travel:.3f} m"
