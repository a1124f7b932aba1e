"""Inverse kinematics on the toy planar arms: IK within joint limits, restarts, validity,
joint branches, and straight-line Cartesian paths."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bt_envtool.errors import ErrorCode, IKFailed
from bt_envtool.robot import ArmKinematics
from bt_envtool.skills.manipulation.ik import cartesian_path, nearest_branch, solve_ik
from tests.skills.manipulation.planar_arms import LEFT, planar_pose


def test_fake_satisfies_the_protocol(kin):
    assert isinstance(kin, ArmKinematics)


def test_solve_ik_reaches_the_pose_within_limits(kin):
    target = planar_pose(0.5, 0.55, 1.0)
    lower, upper = kin.joint_limits(LEFT)
    q = solve_ik(kin, LEFT, target, 0.0, seed=np.zeros(3), rng=np.random.default_rng(1))
    assert np.all((q >= lower) & (q <= upper))
    assert abs(q[2]) <= math.pi  # the continuous joint stays on the seed's branch
    reached = kin.tool_pose(LEFT, q, 0.0)
    assert np.linalg.norm(reached[:3, 3] - target[:3, 3]) < 0.005


def test_solve_ik_restarts_when_the_seed_solution_breaks_a_limit(kin):
    lower, upper = kin.joint_limits(LEFT)
    target = planar_pose(0.3, 0.3, 2.5)
    seed = np.array([2.0, 2.4, 0.0])
    local, _, _ = kin.inverse(LEFT, target, 0.0, seed)
    assert local[1] > upper[1] and nearest_branch(local, seed, lower, upper) is None  # the elbow folds too far
    kin.inverse_calls = 0
    q = solve_ik(kin, LEFT, target, 0.0, seed=seed, rng=np.random.default_rng(3))
    assert kin.inverse_calls > 1
    assert np.all((q >= lower) & (q <= upper))
    assert np.linalg.norm(kin.tool_pose(LEFT, q, 0.0)[:3, 3] - target[:3, 3]) < 0.005


def test_solve_ik_is_deterministic_for_a_seeded_generator(kin):
    target = planar_pose(0.4, 0.7, 0.3)
    seed = np.array([0.5, 0.5, 0.5])
    a = solve_ik(kin, LEFT, target, 0.0, seed=seed, rng=np.random.default_rng(7))
    b = solve_ik(kin, LEFT, target, 0.0, seed=seed, rng=np.random.default_rng(7))
    assert np.array_equal(a, b)


def test_solve_ik_respects_the_validity_function(kin):
    target = planar_pose(0.55, 0.65, 0.5)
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
        solve_ik(kin, LEFT, planar_pose(2.0, 0.3, 0.0), 0.0, seed=np.zeros(3), rng=np.random.default_rng(0), restarts=5)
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
        kin, LEFT, planar_pose(0.5, 0.4, 0.0), 0.0, seed=np.array([0.3, -0.6, 0.3]), rng=np.random.default_rng(0)
    )
    start = kin.tool_pose(LEFT, start_q, 0.0)
    end = planar_pose(0.5, 0.55, 0.0)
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
        cartesian_path(kin, LEFT, start_q, None, planar_pose(1.2, start[1, 3], 0.0), 0.0)


def test_cartesian_path_refuses_a_joint_jump(kin):
    start_q = np.array([0.2, 0.3, 0.0])
    with pytest.raises(IKFailed, match="would jump"):
        cartesian_path(kin, LEFT, start_q, None, planar_pose(0.7, 0.6, 0.5), 0.0, max_joint_step=0.01)
