"""Arm skills on a toy robot: two planar 3-link arms (revolute joints about z, the last one
continuous) on a box-shaped body; collision checking, IK within limits, straight-line
Cartesian paths, RRT-Connect planning and time parameterisation.
"""

from __future__ import annotations

import itertools
import math
import time

import numpy as np
import pytest
from scipy.spatial import ConvexHull

from bt_envtool.errors import ArmPlanningFailed, ErrorCode, IKFailed
from bt_envtool.robot import ArmKinematics, JointGroup
from bt_envtool.skills.manipulation.arm_collision import ArmCollisionChecker, arm_sphere_model, fit_hull_spheres
from bt_envtool.skills.manipulation.arm_planning import (
    ArmPlannerConfig,
    plan_arm_motion,
    sample_trajectory,
    segment_velocities,
    time_parameterize,
    waypoint_accelerations,
)
from bt_envtool.skills.manipulation.ik import cartesian_path, nearest_branch, solve_ik
from bt_envtool.skills.perception.types import OrientedBox

LEFT, RIGHT = JointGroup.LEFT_ARM, JointGroup.RIGHT_ARM
HEIGHT = 0.5  # [m] the plane the arms move in
LENGTHS = (0.4, 0.3, 0.2)  # [m]
HALF_WIDTH = 0.03  # [m] links are 6 cm square in section


def _rz(theta: float) -> np.ndarray:
    c, s = math.cos(theta), math.sin(theta)
    T = np.eye(4)
    T[:2, :2] = [[c, -s], [s, c]]
    return T


def _tx(x: float) -> np.ndarray:
    T = np.eye(4)
    T[0, 3] = x
    return T


def _box_vertices(lo: tuple[float, float, float], hi: tuple[float, float, float]) -> np.ndarray:
    return np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])], dtype=float)


class PlanarArms:
    """Implements the :class:`ArmKinematics` subset the arm skills use.

    Each arm is mounted at (0, +-0.3, 0.5) and moves in the plane z = 0.5: joint i turns
    link i about z. The body is a box x in [-0.4, 0.02], |y| <= 0.32, z in [0, 0.8], so the
    first link of each arm always overlaps it at its mount."""

    def __init__(self) -> None:
        self.inverse_calls = 0

    def _prefix(self, group: JointGroup) -> str:
        return "l_" if group is LEFT else "r_"

    def _mount(self, group: JointGroup) -> np.ndarray:
        T = np.eye(4)
        T[:3, 3] = (0.0, 0.3 if group is LEFT else -0.3, HEIGHT)
        return T

    def joint_limits(self, group: JointGroup) -> tuple[np.ndarray, np.ndarray]:
        return np.array([-2.0, -2.5, -np.inf]), np.array([2.0, 2.5, np.inf])

    def link_poses(self, group: JointGroup, arm_q: np.ndarray, torso: float) -> dict[str, np.ndarray]:
        T = self._mount(group)
        out = {}
        for i, (q, length) in enumerate(zip(arm_q, LENGTHS, strict=True)):
            T = T @ _rz(float(q))
            out[f"{self._prefix(group)}link{i}"] = T
            T = T @ _tx(length)
        return out

    def tool_pose(self, group: JointGroup, arm_q: np.ndarray, torso: float) -> np.ndarray:
        return self.link_poses(group, arm_q, torso)[f"{self._prefix(group)}link2"] @ _tx(LENGTHS[2])

    def link_hulls(self, group: JointGroup) -> dict[str, list[np.ndarray]]:
        h = HALF_WIDTH
        return {
            f"{self._prefix(group)}link{i}": [_box_vertices((0.0, -h, -h), (length, h, h))]
            for i, length in enumerate(LENGTHS)
        }

    def body_hulls(self, torso: float) -> list[np.ndarray]:
        return [_box_vertices((-0.4, -0.32, 0.0), (0.02, 0.32, 0.8))]

    def inverse(
        self, group: JointGroup, tool_pose: np.ndarray, torso: float, seed: np.ndarray, max_iterations: int = 200
    ) -> tuple[np.ndarray, bool, float]:
        """Damped least squares on (x, y, yaw); ignores limits like the real solver."""
        self.inverse_calls += 1
        target = np.array([tool_pose[0, 3], tool_pose[1, 3], math.atan2(tool_pose[1, 0], tool_pose[0, 0])])
        q = np.asarray(seed, dtype=float).copy()
        err = np.full(3, np.inf)
        for _ in range(max_iterations):
            T = self.tool_pose(group, q, torso)
            err = target - np.array([T[0, 3], T[1, 3], math.atan2(T[1, 0], T[0, 0])])
            err[2] = (err[2] + math.pi) % (2 * math.pi) - math.pi
            if np.linalg.norm(err) < 1e-9:
                break
            J = self._jacobian(group, q)
            q = q + J.T @ np.linalg.solve(J @ J.T + 1e-4 * np.eye(3), err)
        residual = float(np.linalg.norm(err)) + abs(float(tool_pose[2, 3]) - HEIGHT)
        return q, residual < 1e-6, residual

    def _jacobian(self, group: JointGroup, q: np.ndarray) -> np.ndarray:
        tip = self.tool_pose(group, q, 0.0)[:2, 3]
        poses = self.link_poses(group, q, 0.0)
        J = np.zeros((3, 3))
        for i in range(3):
            r = tip - poses[f"{self._prefix(group)}link{i}"][:2, 3]
            J[:, i] = (-r[1], r[0], 1.0)
        return J


def _planar_pose(x: float, y: float, yaw: float) -> np.ndarray:
    T = _rz(yaw)
    T[:3, 3] = (x, y, HEIGHT)
    return T


@pytest.fixture
def kin() -> PlanarArms:
    return PlanarArms()


def test_fake_satisfies_the_protocol(kin):
    assert isinstance(kin, ArmKinematics)


# --- collision checking -----------------------------------------------------------------
def test_fitted_spheres_cover_every_point_of_the_hull():
    rng = np.random.default_rng(0)
    vertices = rng.normal(size=(40, 3)) * (0.3, 0.06, 0.04)  # an elongated blob
    centers, radii = fit_hull_spheres(vertices)
    assert 1 <= len(radii) <= 4
    hull = vertices[ConvexHull(vertices).vertices]
    weights = rng.dirichlet(np.full(len(hull), 0.3), size=5000)  # points inside the hull
    points = np.vstack([weights @ hull, hull])
    dist = np.linalg.norm(points[:, None, :] - centers[None, :, :], axis=-1)
    assert np.all(np.any(dist <= radii[None, :] + 1e-9, axis=1))


def test_sphere_model_has_a_few_spheres_per_link(kin):
    model = arm_sphere_model(kin, LEFT)
    assert model.link_names == ("l_link0", "l_link1", "l_link2")
    counts = np.bincount(model.link_index)
    assert np.all((counts >= 1) & (counts <= 4))


def test_checker_rejects_an_arm_through_a_box_and_accepts_it_elsewhere(kin):
    box = OrientedBox((0.2, 0.3, HEIGHT), (0.1, 0.1, 0.3))  # straddles the straight arm's link0
    checker = ArmCollisionChecker(kin, LEFT, 0.0, [box])
    straight = np.zeros(3)
    assert not checker(straight)
    assert checker.colliding_links(straight) == ["l_link0"]
    assert checker.min_clearance(straight) <= 0.0
    swung = np.array([1.2, 0.0, 0.0])  # pointing up and to the left
    assert checker(swung)
    assert checker.colliding_links(swung) == []
    assert checker.min_clearance(swung) > checker.margin


def test_checker_margin_is_the_clearance_to_a_box(kin):
    # The straight arm's top face is at y = 0.33; a box whose bottom face is `gap` above it.
    def checker_for(gap: float) -> ArmCollisionChecker:
        box = OrientedBox((0.5, 0.33 + gap + 0.05, HEIGHT), (0.2, 0.1, 0.2))
        return ArmCollisionChecker(kin, LEFT, 0.0, [box], margin=0.01)

    straight = np.zeros(3)
    assert checker_for(0.015)(straight)
    assert not checker_for(0.005)(straight)
    assert checker_for(0.015).min_clearance(straight) == pytest.approx(0.015, abs=1e-6)


def test_ignored_links_may_touch_touchable_boxes_only(kin):
    board = OrientedBox((0.9, 0.3, HEIGHT), (0.05, 0.2, 0.02))  # at the tip of the straight arm
    straight = np.zeros(3)
    assert not ArmCollisionChecker(kin, LEFT, 0.0, [board])(straight)
    grasping = ArmCollisionChecker(kin, LEFT, 0.0, [], ignore_links=frozenset({"l_link2"}), touchable=[board])
    assert grasping(straight)
    # The same box as an ordinary obstacle still counts for the ignored link.
    assert not ArmCollisionChecker(kin, LEFT, 0.0, [board], ignore_links=frozenset({"l_link2"}))(straight)
    # ...and a link that is not ignored may not touch the touchable box.
    deep = OrientedBox((0.75, 0.3, HEIGHT), (0.05, 0.2, 0.02))  # over link1 (0.4-0.7 m) and link2
    reach_in = ArmCollisionChecker(kin, LEFT, 0.0, [], ignore_links=frozenset({"l_link2"}), touchable=[deep])
    assert reach_in(straight)
    deeper = OrientedBox((0.65, 0.3, HEIGHT), (0.05, 0.2, 0.02))
    assert not ArmCollisionChecker(kin, LEFT, 0.0, [], ignore_links=frozenset({"l_link2"}), touchable=[deeper])(
        straight
    )
    with pytest.raises(ValueError, match="ignore_links"):
        ArmCollisionChecker(kin, LEFT, 0.0, [], ignore_links=frozenset({"l_finger"}))


def test_checker_rejects_folding_into_the_body_but_not_the_mount(kin):
    checker = ArmCollisionChecker(kin, LEFT, 0.0, [], self_margin=0.0)
    assert checker(np.zeros(3))  # link0 overlaps the body at its mount in every posture
    assert checker(np.array([2.0, 0.0, 0.0]))
    folded = np.array([2.0, 2.0, 0.71])  # swung back over the body, the hand pointing down into it
    assert not checker(folded)
    assert checker.colliding_links(folded) == ["l_link2"]
    assert ArmCollisionChecker(kin, LEFT, 0.0, [], include_body=False)(folded)


def test_escaping_lets_an_arm_leave_a_start_inside_the_body_but_nothing_else(kin):
    strict = ArmCollisionChecker(kin, LEFT, 0.0, [OrientedBox((0.6, 0.0, HEIGHT), (0.1, 0.1, 0.2))], self_margin=0.0)
    folded, goal = np.array([2.0, 2.0, 0.71]), np.array([0.3, 0.2, 0.0])
    lower, upper = kin.joint_limits(LEFT)
    with pytest.raises(ArmPlanningFailed, match="start configuration"):
        plan_arm_motion(folded, goal, lower, upper, strict)
    escaping = strict.escaping(folded, radius=0.5)
    path = plan_arm_motion(folded, goal, lower, upper, escaping)
    far = np.max(np.abs(path - folded), axis=1) > 0.5
    assert far.any() and all(strict(q) for q in path[far])  # strict again away from the start
    assert not escaping(np.array([-0.4, 0.0, 0.0]))  # the obstacle box is never tolerated
    assert strict.escaping(goal) is strict  # nothing to tolerate at a free posture


def test_checker_tabulates_the_single_joint_link_exactly(kin):
    # link0 moves with joint 0 only: the checker tabulates it on a 1-degree grid.
    box = OrientedBox((0.0, 0.75, HEIGHT), (0.1, 0.1, 0.2))  # 0.4-0.5 m above the left mount
    checker = ArmCollisionChecker(kin, LEFT, 0.0, [box], include_body=False)
    assert not checker(np.array([math.pi / 2, 0.0, 0.0]))  # link0 points straight at it
    assert checker(np.array([0.8, -1.2, 0.0]))
    # Agrees with a checker that sees only the box, away from the grid's half-step slack.
    for q0 in np.linspace(-2.0, 2.0, 41):
        q = np.array([q0, -2.0, 0.0])
        clearance = checker.min_clearance(q)
        if abs(clearance - checker.margin) > 0.01:
            assert checker(q) == (clearance > checker.margin), q0


def test_checker_sees_the_other_arm(kin):
    right_reaching_over = np.array([1.2, 0.0, 0.0])  # right arm swings up across the left mount
    checker = ArmCollisionChecker(kin, LEFT, 0.0, [], include_body=False, other_arm_q=right_reaching_over)
    assert not checker(np.zeros(3))  # the straight left arm crosses it
    assert checker(np.array([1.5, 0.0, 0.0]))  # the left arm swung away above it
    parallel = ArmCollisionChecker(kin, LEFT, 0.0, [], include_body=False, other_arm_q=np.zeros(3))
    assert parallel(np.zeros(3))  # both straight ahead, 0.6 m apart


# --- inverse kinematics -----------------------------------------------------------------
def test_solve_ik_reaches_the_pose_within_limits(kin):
    target = _planar_pose(0.5, 0.55, 1.0)
    lower, upper = kin.joint_limits(LEFT)
    q = solve_ik(kin, LEFT, target, 0.0, seed=np.zeros(3), rng=np.random.default_rng(1))
    assert np.all((q >= lower) & (q <= upper))
    assert abs(q[2]) <= math.pi  # the continuous joint stays on the seed's branch
    reached = kin.tool_pose(LEFT, q, 0.0)
    assert np.linalg.norm(reached[:3, 3] - target[:3, 3]) < 0.005


def test_solve_ik_restarts_when_the_seed_solution_breaks_a_limit(kin):
    lower, upper = kin.joint_limits(LEFT)
    target = _planar_pose(0.3, 0.3, 2.5)
    seed = np.array([2.0, 2.4, 0.0])
    local, _, _ = kin.inverse(LEFT, target, 0.0, seed)
    assert local[1] > upper[1] and nearest_branch(local, seed, lower, upper) is None  # the elbow folds too far
    kin.inverse_calls = 0
    q = solve_ik(kin, LEFT, target, 0.0, seed=seed, rng=np.random.default_rng(3))
    assert kin.inverse_calls > 1
    assert np.all((q >= lower) & (q <= upper))
    assert np.linalg.norm(kin.tool_pose(LEFT, q, 0.0)[:3, 3] - target[:3, 3]) < 0.005


def test_solve_ik_is_deterministic_for_a_seeded_generator(kin):
    target = _planar_pose(0.4, 0.7, 0.3)
    seed = np.array([0.5, 0.5, 0.5])
    a = solve_ik(kin, LEFT, target, 0.0, seed=seed, rng=np.random.default_rng(7))
    b = solve_ik(kin, LEFT, target, 0.0, seed=seed, rng=np.random.default_rng(7))
    assert np.array_equal(a, b)


def test_solve_ik_respects_the_validity_function(kin):
    target = _planar_pose(0.55, 0.65, 0.5)
    free = solve_ik(kin, LEFT, target, 0.0, seed=np.zeros(3), rng=np.random.default_rng(0))
    # Forbid whatever elbow sign that solution used: IK must find the other one.
    sign = np.sign(free[1])
    q = solve_ik(
        kin, LEFT, target, 0.0, seed=np.zeros(3), rng=np.random.default_rng(0), is_valid=lambda q: np.sign(q[1]) != sign
    )
    assert np.sign(q[1]) == -sign
    assert np.linalg.norm(kin.tool_pose(LEFT, q, 0.0)[:3, 3] - target[:3, 3]) < 0.005


def test_solve_ik_raises_for_an_unreachable_target_with_its_coordinates(kin):
    with pytest.raises(IKFailed, match=r"\(2\.000, 0\.300, 0\.500\) m") as err:
        solve_ik(
            kin, LEFT, _planar_pose(2.0, 0.3, 0.0), 0.0, seed=np.zeros(3), rng=np.random.default_rng(0), restarts=5
        )
    assert err.value.code == ErrorCode.IK_FAILED
    assert err.value.details["target"] == pytest.approx([2.0, 0.3, 0.5])
    assert kin.inverse_calls == 6  # the seed and five restarts


def test_nearest_branch_moves_joints_by_whole_turns_into_the_limits():
    lower, upper = np.array([-2.0, -np.inf]), np.array([2.0, np.inf])
    q = nearest_branch(np.array([12.3 - 4 * math.pi, 12.3]), np.zeros(2), lower, upper)
    assert q is not None
    assert q == pytest.approx([12.3 - 4 * math.pi, 12.3 - 4 * math.pi])
    assert nearest_branch(np.array([3.0, 0.0]), np.zeros(2), lower, upper) is None  # 3 - 2 pi < -2


def test_cartesian_path_follows_a_straight_line(kin):
    start_q = solve_ik(
        kin, LEFT, _planar_pose(0.5, 0.4, 0.0), 0.0, seed=np.array([0.3, -0.6, 0.3]), rng=np.random.default_rng(0)
    )
    start = kin.tool_pose(LEFT, start_q, 0.0)
    end = _planar_pose(0.5, 0.55, 0.0)
    path = cartesian_path(kin, LEFT, start_q, start, end, 0.0, step=0.01)
    assert np.array_equal(path[0], start_q)
    assert len(path) == 16  # 15 cm in 1 cm steps
    assert np.max(np.abs(np.diff(path, axis=0))) <= 0.15
    tips = np.array([kin.tool_pose(LEFT, q, 0.0)[:3, 3] for q in path])
    assert np.allclose(tips[:, 0], 0.5, atol=0.005)  # on the line x = 0.5
    assert np.all(np.diff(tips[:, 1]) > 0.0)
    assert np.linalg.norm(tips[-1] - end[:3, 3]) < 0.005


def test_cartesian_path_refuses_a_target_out_of_reach(kin):
    start_q = np.array([0.0, 0.4, -0.4])
    start = kin.tool_pose(LEFT, start_q, 0.0)
    with pytest.raises(IKFailed, match="step"):
        cartesian_path(kin, LEFT, start_q, None, _planar_pose(1.2, start[1, 3], 0.0), 0.0)


def test_cartesian_path_refuses_a_joint_jump(kin):
    start_q = np.array([0.2, 0.3, 0.0])
    with pytest.raises(IKFailed, match="would jump"):
        cartesian_path(kin, LEFT, start_q, None, _planar_pose(0.7, 0.6, 0.5), 0.0, max_joint_step=0.01)


# --- planning -----------------------------------------------------------------------------
WALL_X = (0.45, 0.55)
GAP_Y = (0.75, 0.9)


def _wall_with_gap(q: np.ndarray) -> bool:
    """A 2-D space [0, 1]^2 with a wall x in WALL_X except a gap at y in GAP_Y."""
    x, y = q[0], q[1]
    return not (WALL_X[0] <= x <= WALL_X[1] and not (GAP_Y[0] <= y <= GAP_Y[1]))


def test_plan_arm_motion_goes_through_the_gap_and_every_sample_is_valid():
    start, goal = np.array([0.1, 0.1]), np.array([0.9, 0.1])
    path = plan_arm_motion(start, goal, [0.0, 0.0], [1.0, 1.0], _wall_with_gap, ArmPlannerConfig(waypoint_step=0.05))
    assert np.array_equal(path[0], start)
    assert path[-1] == pytest.approx(goal)
    assert np.max(np.abs(np.diff(path, axis=0))) <= 0.05 + 1e-9
    assert all(_wall_with_gap(q) for q in path)
    assert all(_wall_with_gap(0.5 * (a + b)) for a, b in itertools.pairwise(path))
    crossing = path[(path[:, 0] >= WALL_X[0]) & (path[:, 0] <= WALL_X[1])]
    assert len(crossing) and np.all((crossing[:, 1] >= GAP_Y[0]) & (crossing[:, 1] <= GAP_Y[1]))
    assert np.all((path >= 0.0) & (path <= 1.0))


def test_plan_arm_motion_takes_the_straight_line_when_it_is_free():
    path = plan_arm_motion([0.1, 0.1], [0.3, 0.2], [0.0, 0.0], [1.0, 1.0], lambda q: True)
    assert len(path) == 5  # 0.2 in steps of <= 0.05
    assert np.allclose(np.diff(path, axis=0), [0.05, 0.025])


def test_plan_arm_motion_is_deterministic_for_a_seed():
    config = ArmPlannerConfig(seed=11)
    a = plan_arm_motion([0.1, 0.1], [0.9, 0.1], [0.0, 0.0], [1.0, 1.0], _wall_with_gap, config)
    b = plan_arm_motion([0.1, 0.1], [0.9, 0.1], [0.0, 0.0], [1.0, 1.0], _wall_with_gap, config)
    assert np.array_equal(a, b)


def test_plan_arm_motion_names_an_invalid_start_or_goal():
    with pytest.raises(ArmPlanningFailed, match=r"start configuration .* is in collision") as err:
        plan_arm_motion([0.5, 0.1], [0.9, 0.1], [0.0, 0.0], [1.0, 1.0], _wall_with_gap)
    assert err.value.details["reason"] == "start_invalid"
    with pytest.raises(ArmPlanningFailed, match=r"goal configuration .* is in collision") as err:
        plan_arm_motion([0.1, 0.1], [0.5, 0.5], [0.0, 0.0], [1.0, 1.0], _wall_with_gap)
    assert err.value.details["reason"] == "goal_invalid"
    with pytest.raises(ArmPlanningFailed, match=r"goal configuration .* outside the joint limits at joints \[1\]"):
        plan_arm_motion([0.1, 0.1], [0.9, 1.5], [0.0, 0.0], [1.0, 1.0], _wall_with_gap)


def test_plan_arm_motion_gives_up_within_its_budget_when_there_is_no_path():
    def closed_wall(q: np.ndarray) -> bool:
        return not (WALL_X[0] <= q[0] <= WALL_X[1])

    t0 = time.perf_counter()
    with pytest.raises(ArmPlanningFailed, match=r"no path within 0\.20 s") as err:
        plan_arm_motion(
            [0.1, 0.1], [0.9, 0.1], [0.0, 0.0], [1.0, 1.0], closed_wall, ArmPlannerConfig(time_budget_s=0.2)
        )
    assert time.perf_counter() - t0 < 2.0
    assert err.value.details["reason"] == "no_path"


def test_plan_arm_motion_keeps_a_continuous_joint_on_the_start_branch():
    # Joint 1 is continuous: from 3.0 to -3.0 the short way is through pi (0.28 rad).
    lower, upper = [0.0, -np.inf], [1.0, np.inf]
    path = plan_arm_motion([0.5, 3.0], [0.5, -3.0], lower, upper, lambda q: True)
    assert path[-1][1] == pytest.approx(-3.0 + 2 * math.pi)
    assert np.all(np.abs(np.diff(path[:, 1])) <= 0.05 + 1e-9)
    assert np.ptp(path[:, 1]) == pytest.approx(2 * math.pi - 6.0)


def test_plan_arm_motion_reraises_errors_of_the_validity_function():
    def broken(q: np.ndarray) -> bool:
        if 0.2 < q[0] < 0.4 and q[1] > 0.5:  # only RRT-Connect's samples get here
            raise RuntimeError("checker broke")
        return _wall_with_gap(q)

    with pytest.raises(RuntimeError, match="checker broke"):
        plan_arm_motion([0.1, 0.1], [0.9, 0.1], [0.0, 0.0], [1.0, 1.0], broken)


def test_planner_config_rejects_bad_values():
    with pytest.raises(ValueError, match="time_budget_s"):
        ArmPlannerConfig(time_budget_s=0.0)
    with pytest.raises(ValueError, match="seed"):
        ArmPlannerConfig(seed=0)
    with pytest.raises(ValueError, match="waypoint_step"):
        ArmPlannerConfig(waypoint_step=-0.1)


# --- timing -------------------------------------------------------------------------------
def test_time_parameterize_respects_limits_and_starts_and_ends_at_rest():
    path = plan_arm_motion([0.1, 0.1], [0.9, 0.1], [0.0, 0.0], [1.0, 1.0], _wall_with_gap)
    vmax, amax = np.array([0.5, 0.25]), np.array([1.0, 2.0])
    times, positions = time_parameterize(path, vmax, amax)
    assert times[0] == 0.0 and np.all(np.diff(times) > 0.0)
    assert np.array_equal(positions[0], path[0]) and np.array_equal(positions[-1], path[-1])
    velocities = segment_velocities(times, positions)
    assert np.all(np.abs(velocities) <= vmax * (1 + 1e-6))
    assert np.all(velocities[0] == 0.0) and np.all(velocities[-1] == 0.0)
    assert np.all(np.abs(waypoint_accelerations(times, positions)) <= amax * (1 + 1e-6))
    # Not needlessly slow: within 2x of moving the slowest joint's distance at its top speed.
    lower_bound = float(np.max(np.sum(np.abs(np.diff(positions, axis=0)), axis=0) / vmax))
    assert times[-1] < 2.0 * lower_bound + 2.0


def test_sample_trajectory_interpolates_and_holds_the_ends():
    times = np.array([0.0, 1.0, 3.0])
    positions = np.array([[0.0, 0.0], [1.0, 2.0], [1.0, 4.0]])
    assert sample_trajectory(times, positions, -1.0) == pytest.approx([0.0, 0.0])
    assert sample_trajectory(times, positions, 0.5) == pytest.approx([0.5, 1.0])
    assert sample_trajectory(times, positions, 2.0) == pytest.approx([1.0, 3.0])
    assert sample_trajectory(times, positions, 10.0) == pytest.approx([1.0, 4.0])


def test_time_parameterize_handles_a_single_waypoint_and_repeats():
    times, positions = time_parameterize([[0.2, 0.3], [0.2, 0.3]], 1.0, 1.0)
    assert times == pytest.approx([0.0]) and positions.shape == (1, 2)
    with pytest.raises(ValueError, match="max_velocity"):
        time_parameterize([[0.0], [1.0]], 0.0, 1.0)
