"""RRT-Connect arm planning in a 2-D configuration space with a walled gap, and time
parameterisation of the planned paths."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from bt_envtool.errors import ArmPlanningFailed
from bt_envtool.skills.manipulation.arm_planning import (
    ArmPlannerConfig,
    plan_arm_motion,
    sample_trajectory,
    segment_velocities,
    time_parameterize,
    waypoint_accelerations,
)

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


def test_plan_arm_motion_gives_up_after_its_check_budget_when_there_is_no_path():
    calls = 0

    def closed_wall(q: np.ndarray) -> bool:
        nonlocal calls
        calls += 1
        return not (WALL_X[0] <= q[0] <= WALL_X[1])

    with pytest.raises(ArmPlanningFailed, match=r"no path in \d+ validity checks") as err:
        plan_arm_motion([0.1, 0.1], [0.9, 0.1], [0.0, 0.0], [1.0, 1.0], closed_wall, ArmPlannerConfig(max_checks=2000))
    assert err.value.details["reason"] == "no_path"
    # The budget ends the search (not the clock): a few checks past it at most (one extension).
    assert 2000 <= calls < 2200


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
    with pytest.raises(ValueError, match="max_checks"):
        ArmPlannerConfig(max_checks=0)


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
