"""The holonomic path follower on a simulated base: it stops at the end within 2 cm and
2 deg, keeps to its speed and acceleration bounds, and stops before unscanned space.

The simulated base holds each base-frame twist for the whole control tick (as the SAPIEN
base does) and follows it with a first-order lag; the tick's velocity is integrated in
small sub-steps while the base turns.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np
import pytest

from bt_envtool.geometry import Pose2D, wrap_angle
from bt_envtool.robot_model import PR2_BASE
from bt_envtool.skills.map.costmap import LayeredCostmap
from bt_envtool.skills.map.grid import GridSpec
from bt_envtool.skills.navigation.path_clearance import free_distance_ahead
from bt_envtool.skills.navigation.path_following import (
    FollowCommand,
    FollowerConfig,
    PathFollower,
)
from tests.skills.navigation.kinematic_base import DT, SUBSTEPS, SimBase, footprint_touches, grid_path


@dataclass
class Run:
    commands: list[FollowCommand]
    base: SimBase
    mean_velocities: list[np.ndarray]


def _follow(
    path: list[Pose2D],
    start: Pose2D,
    final_yaw: float | None = None,
    config: FollowerConfig | None = None,
    max_time: float = 60.0,
) -> Run:
    follower = PathFollower(config)
    follower.start(path, final_yaw)
    base = SimBase(start)
    commands, means = [], []
    for _ in range(int(max_time / DT)):
        cmd = follower.command(base.pose, base.velocity.copy(), DT)
        commands.append(cmd)
        if cmd.done:
            break
        means.append(base.step(cmd))
    return Run(commands, base, means)


def _distance_to_polyline(path: list[Pose2D], x: float, y: float) -> float:
    p = np.array([(q.x, q.y) for q in path])
    a, b = p[:-1], p[1:]
    ab = b - a
    t = np.clip(((np.array([x, y]) - a) * ab).sum(1) / np.maximum((ab * ab).sum(1), 1e-12), 0, 1)
    return float(np.min(np.hypot(*(a + t[:, None] * ab - np.array([x, y])).T)))


PATHS = {
    "straight": ([(0.0, 0.0), (3.0, 0.0)], 0.0, None),
    "straight_starting_backwards": ([(0.0, 0.0), (3.0, 0.0)], math.pi, None),
    "L": ([(0.0, 0.0), (2.0, 0.0), (2.0, 2.0)], 0.0, math.pi / 2),
    "U_turn": ([(0.0, 0.0), (2.0, 0.0), (2.0, 1.0), (0.0, 1.0)], 0.0, -math.pi / 2),
    "diagonal_staircase": ([(0.0, 0.0), (1.0, 0.0), (2.0, 1.0), (3.0, 1.0)], 0.5, None),
}


@pytest.mark.parametrize("name", list(PATHS))
def test_reaches_the_end_within_2cm_and_2deg(name: str) -> None:
    corners, yaw0, final_yaw = PATHS[name]
    path = grid_path(corners)
    run = _follow(path, Pose2D(*corners[0], yaw0), final_yaw)
    last = run.commands[-1]
    assert last.done, f"not done after {len(run.commands) * DT:.1f} s"
    goal_yaw = path[-1].yaw if final_yaw is None else final_yaw
    assert math.dist((run.base.pose.x, run.base.pose.y), corners[-1]) <= 0.02
    assert abs(wrap_angle(run.base.pose.yaw - goal_yaw)) <= math.radians(2.0)
    assert last.progress == 1.0 and last.distance_remaining <= 0.02
    # It stays near the path on the way (corner cutting included).
    worst = max(_distance_to_polyline(path, p.x, p.y) for p in run.base.trace)
    assert worst < 0.05, f"strayed {worst:.3f} m from the path"


@pytest.mark.parametrize("name", list(PATHS))
def test_keeps_to_speed_and_acceleration_bounds(name: str) -> None:
    corners, yaw0, final_yaw = PATHS[name]
    config = FollowerConfig()
    run = _follow(grid_path(corners), Pose2D(*corners[0], yaw0), final_yaw, config)
    for cmd in run.commands:
        assert math.hypot(cmd.vx, cmd.vy) <= config.max_speed + 1e-9
        assert abs(cmd.wz) <= config.max_yaw_rate + 1e-9
    means = np.array(run.mean_velocities)
    accel = np.hypot(*np.diff(means[:, :2], axis=0).T) / DT
    yaw_accel = np.abs(np.diff(means[:, 2])) / DT
    assert accel.max() <= config.max_accel * 1.05
    assert yaw_accel.max() <= config.max_yaw_accel * 1.05
    assert np.hypot(means[:, 0], means[:, 1]).max() > 0.9 * config.max_speed or name == "U_turn"


def test_progress_is_monotonic_and_remaining_distance_shrinks() -> None:
    path = grid_path([(0.0, 0.0), (2.0, 0.0), (2.0, 1.0), (0.0, 1.0)])
    run = _follow(path, Pose2D(0.0, 0.0, 0.0), -math.pi / 2)
    progress = [c.progress for c in run.commands]
    assert all(b >= a - 1e-9 for a, b in itertools.pairwise(progress))
    assert all(0.0 <= p <= 1.0 for p in progress)
    # The projection never jumps across the U to the return leg.
    assert run.commands[len(run.commands) // 4].path_index < len(path) // 2
    assert run.commands[0].distance_remaining == pytest.approx(5.0, abs=0.01)
    indices = [c.path_index for c in run.commands]
    assert indices == sorted(indices)


def test_explicit_final_yaw_overrides_the_path_and_a_single_pose_turns_on_the_spot() -> None:
    run = _follow(grid_path([(0.0, 0.0), (1.0, 0.0)]), Pose2D(0.0, 0.0, 0.0), final_yaw=2.5)
    assert run.commands[-1].done
    assert abs(wrap_angle(run.base.pose.yaw - 2.5)) <= math.radians(2.0)
    run = _follow([Pose2D(1.0, 1.0, -2.0)], Pose2D(1.0, 1.0, 1.0))
    assert run.commands[-1].done
    assert abs(wrap_angle(run.base.pose.yaw + 2.0)) <= math.radians(2.0)
    assert math.dist((run.base.pose.x, run.base.pose.y), (1.0, 1.0)) <= 0.02


def test_is_deterministic() -> None:
    path = grid_path([(0.0, 0.0), (2.0, 0.0), (2.0, 2.0)])
    a = _follow(path, Pose2D(0.0, 0.0, 0.3), math.pi / 2)
    b = _follow(path, Pose2D(0.0, 0.0, 0.3), math.pi / 2)
    assert a.commands == b.commands


# --- stopping before unscanned space ---------------------------------------------------------------------
SCANNED_UP_TO = 3.0  # [m]: cells with centre x below this are scanned


def _half_scanned() -> LayeredCostmap:
    grid = GridSpec.covering(6.0, 2.0, 0.05)
    costmap = LayeredCostmap(grid, np.zeros(grid.shape, dtype=bool))
    gx, _ = grid.cell_centers()
    costmap.scanned[gx < SCANNED_UP_TO] = True
    return costmap


@pytest.mark.parametrize("smooth", [False, True], ids=["brake", "clear_distance"])
def test_stops_before_unscanned_space_and_resumes_once_it_is_scanned(smooth: bool) -> None:
    costmap = _half_scanned()
    half = PR2_BASE.body_length / 2
    path = grid_path([(0.8, 1.0), (5.2, 1.0)])
    follower = PathFollower()
    follower.start(path)
    base = SimBase(Pose2D(0.8, 1.0, 0.0))
    index, blocked_since, looked_at = 0, None, None
    for tick in range(int(60.0 / DT)):
        free, first = free_distance_ahead(costmap, path, index, follower.check_distance, robot_pose=base.pose)
        clear = first is None
        cmd = follower.command(
            base.pose, base.velocity.copy(), DT, clear_ahead=clear, clear_distance=free if smooth else None
        )
        index = cmd.path_index
        assert cmd.blocked == (not clear)
        if cmd.done:
            break
        base.step(cmd)
        assert not any(footprint_touches(~costmap.scanned, costmap.grid, p) for p in base.trace[-SUBSTEPS:]), (
            f"the body entered unscanned space at {base.pose}"
        )
        if not clear and blocked_since is None:
            blocked_since, looked_at = tick, first
        if blocked_since is not None and tick - blocked_since == int(4.0 / DT):
            # Standing still before the boundary, not done: the behaviour looks there...
            assert np.hypot(*base.velocity[:2]) < 1e-3 and not cmd.done
            assert base.pose.x + half < SCANNED_UP_TO
            assert base.pose.x + half > SCANNED_UP_TO - follower.check_distance - 0.1, "stopped far too early"
            costmap.scanned[:] = True  # ... and the camera scans it
    else:
        pytest.fail("never finished")
    assert looked_at is not None and looked_at[0] > SCANNED_UP_TO
    assert math.dist((base.pose.x, base.pose.y), (5.2, 1.0)) <= 0.02


# --- holding the planned heading (footprint paths) ---------------------------------------------------
TRACK = FollowerConfig(track_heading=True)


def _heading_path(corners: list[tuple[float, float]], yaws: list[float]) -> list[Pose2D]:
    """A footprint planner's path: each leg at its own fixed heading, turns in place
    (poses every 22.5 degrees at the corner) between legs."""
    out: list[Pose2D] = []
    for i, (a, b) in enumerate(itertools.pairwise(corners)):
        leg = [Pose2D(p.x, p.y, yaws[i]) for p in grid_path([a, b])]
        if out:
            steps = max(1, round(abs(wrap_angle(yaws[i] - yaws[i - 1])) / math.radians(22.5)))
            turn = wrap_angle(yaws[i] - yaws[i - 1])
            out += [Pose2D(a[0], a[1], yaws[i - 1] + turn * k / steps) for k in range(1, steps)]
            leg = leg if out[-1] != leg[0] else leg[1:]
        out += leg
    return out


def test_track_mode_holds_each_legs_heading_and_turns_standing_on_the_corner() -> None:
    # East at heading 0, then north still facing east (sideways), then a turn in place to
    # face north at (2, 1), then north again.
    path = _heading_path([(0.0, 0.0), (2.0, 0.0), (2.0, 1.0), (2.0, 2.0)], [0.0, 0.0, math.pi / 2])
    run = _follow(path, Pose2D(0.0, 0.0, 0.0), config=TRACK)
    assert run.commands[-1].done
    assert math.dist((run.base.pose.x, run.base.pose.y), (2.0, 2.0)) <= 0.02
    assert abs(wrap_angle(run.base.pose.yaw - math.pi / 2)) <= math.radians(2.0)
    for p in run.base.trace:
        if p.y < 0.97:  # the first two legs: heading 0 held (no turn to the travel direction)
            assert abs(wrap_angle(p.yaw)) <= math.radians(6.0), p
        elif p.y > 1.03:
            assert abs(wrap_angle(p.yaw - math.pi / 2)) <= math.radians(6.0), p
        else:  # turning: standing on the corner
            assert math.dist((p.x, p.y), (2.0, 1.0)) <= 0.04, p
    for cmd in run.commands:
        assert math.hypot(cmd.vx, cmd.vy) <= TRACK.max_speed + 1e-9 and abs(cmd.wz) <= TRACK.max_yaw_rate + 1e-9


def test_track_mode_follows_a_yaw_ramp_within_the_yaw_rate_bound() -> None:
    straight = grid_path([(0.0, 0.0), (3.0, 0.0)])
    for shape, tolerance in (("smooth", 3.0), ("linear", 6.0)):  # the planner's, and abrupt ends

        def ramp(x: float, shape: str = shape) -> float:  # 90 degrees over 0.8 m from x = 1
            t = min(max(x - 1.0, 0.0), 0.8) / 0.8
            return (t * t * (3.0 - 2.0 * t) if shape == "smooth" else t) * math.pi / 2

        path = [Pose2D(p.x, p.y, ramp(p.x)) for p in straight]
        run = _follow(path, Pose2D(0.0, 0.0, 0.0), config=TRACK)
        assert run.commands[-1].done
        worst = max(abs(wrap_angle(p.yaw - ramp(p.x))) for p in run.base.trace)
        assert worst <= math.radians(tolerance), f"{shape}: {math.degrees(worst):.1f} deg off the planned heading"
    means = np.array(run.mean_velocities)
    assert np.abs(means[:, 2]).max() <= TRACK.max_yaw_rate + 1e-6
    assert np.hypot(means[:, 0], means[:, 1]).max() > 0.9 * TRACK.max_speed  # full speed off the ramp
    assert math.dist((run.base.pose.x, run.base.pose.y), (3.0, 0.0)) <= 0.02


# --- validation ------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "bad",
    [
        {"max_speed": 0.0},
        {"max_accel": -1.0},
        {"max_yaw_rate": math.inf},
        {"brake_fraction": 1.5},
        {"settle_fraction": 0.0},
        {"min_lookahead": 1.0},
        {"heading_stop": 0.1},
        {"position_tolerance": math.nan},
    ],
)
def test_config_rejects_bad_values(bad: dict[str, float]) -> None:
    with pytest.raises(ValueError, match=next(iter(bad))):
        FollowerConfig(**bad)  # type: ignore[arg-type]


def test_misuse_raises() -> None:
    follower = PathFollower()
    with pytest.raises(RuntimeError):
        follower.command(Pose2D(0, 0, 0), np.zeros(3), DT)
    with pytest.raises(ValueError):
        follower.start([])
    follower.start([Pose2D(0, 0, 0), Pose2D(1, 0, 0)])
    with pytest.raises(ValueError):
        follower.command(Pose2D(0, 0, 0), np.zeros(3), 0.0)
