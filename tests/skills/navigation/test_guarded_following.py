"""The guarded follower on a simulated base: it never lets the body enter unscanned floor,
looks at the floor that stops it, gives up after its timeout of standing there, turns a
standing base towards unscanned floor far off its heading, and arrives once it is seen."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bt_envtool.geometry import Pose2D, wrap_angle
from bt_envtool.robot_model import PR2_BASE
from bt_envtool.skills.map.costmap import LayeredCostmap
from bt_envtool.skills.map.grid import GridSpec
from bt_envtool.skills.navigation.guarded_following import GuardConfig, GuardedCommand, GuardedFollower, point_along
from tests.skills.navigation.kinematic_base import DT, SUBSTEPS, SimBase, footprint_touches, grid_path

SCANNED_UP_TO = 3.0  # [m] floor with x below this is scanned


def _half_scanned() -> LayeredCostmap:
    grid = GridSpec.covering(6.0, 3.0, 0.05)
    costmap = LayeredCostmap(grid, np.zeros(grid.shape, dtype=bool))
    gx, _ = grid.cell_centers()
    costmap.scanned[gx < SCANNED_UP_TO] = True
    return costmap


def _drive(
    follower: GuardedFollower, costmap: LayeredCostmap, base: SimBase, seconds: float, t0: float = 0.0
) -> list[GuardedCommand]:
    out = []
    for k in range(int(seconds / DT)):
        cmd = follower.step(costmap, base.pose, base.velocity.copy(), DT, t0 + k * DT)
        out.append(cmd)
        if cmd.done or cmd.timed_out:
            break
        base.step(cmd)
        assert not any(
            footprint_touches(~costmap.scanned, costmap.grid, p, follower.guard.footprint)
            for p in base.trace[-SUBSTEPS:]
        ), f"the body entered unscanned floor at {base.pose}"
    return out


def test_stops_short_of_unscanned_floor_looks_there_and_arrives_once_it_is_seen() -> None:
    costmap = _half_scanned()
    follower = GuardedFollower(guard=GuardConfig(blocked_timeout_s=20.0))
    follower.start(grid_path([(0.8, 1.5), (5.2, 1.5)]))
    base = SimBase(Pose2D(0.8, 1.5, 0.0))
    cmds = _drive(follower, costmap, base, 15.0)
    last = cmds[-1]
    assert not last.done and not last.timed_out
    assert last.blocking_xy is not None and last.blocking_xy[0] > SCANNED_UP_TO
    assert last.look_xy == last.blocking_xy, "the head must look at the floor that stops the base"
    assert np.hypot(*base.velocity[:2]) < 1e-3 and last.standing_s > 5.0
    assert base.pose.x + PR2_BASE.body_length / 2 < SCANNED_UP_TO
    costmap.scanned[:] = True  # the camera saw it
    cmds = _drive(follower, costmap, base, 30.0, t0=15.0)
    assert cmds[-1].done
    assert math.dist((base.pose.x, base.pose.y), (5.2, 1.5)) <= 0.02


def test_gives_up_after_standing_at_unseen_floor_for_its_timeout() -> None:
    costmap = _half_scanned()
    follower = GuardedFollower(guard=GuardConfig(blocked_timeout_s=3.0))
    follower.start(grid_path([(0.8, 1.5), (5.2, 1.5)]))
    base = SimBase(Pose2D(0.8, 1.5, 0.0))
    cmds = _drive(follower, costmap, base, 60.0)
    assert cmds[-1].timed_out and not cmds[-1].done
    standing = [c.standing_s for c in cmds if c.standing_s > 0.0]
    assert standing and 3.0 < standing[-1] <= 3.0 + 2 * DT


def test_a_standing_base_turns_towards_unscanned_floor_far_off_its_heading_only_when_asked() -> None:
    costmap = _half_scanned()
    path = grid_path([(2.6, 1.5), (4.0, 1.5)])  # ahead is +x, unscanned 6 cm past the body; it faces +y
    for turn, expect_turn in ((0.6, True), (None, False)):
        follower = GuardedFollower(guard=GuardConfig(turn_to_look=turn))
        follower.start(path, final_yaw=math.pi / 2)
        base = SimBase(Pose2D(2.6, 1.5, math.pi / 2))
        cmd = follower.step(costmap, base.pose, np.zeros(3), DT, 0.0)
        assert cmd.blocking_xy is not None
        assert (cmd.wz < -0.1) == expect_turn, f"turn_to_look={turn}: wz {cmd.wz:.2f}"


def test_a_standing_base_turns_until_a_near_blocking_cell_is_where_the_camera_sees_that_near() -> None:
    """The camera sees floor from 0.38 m straight ahead but only from ~0.83 m beside the
    base; a cell 0.45 m away 0.5 rad off the heading is unseen though within turn_to_look
    (generated gen_s1_0022 waited so until its time limit). The base turns until it is
    nearly straight ahead."""
    grid = GridSpec.covering(6.0, 4.0, 0.05)
    costmap = LayeredCostmap(grid, np.zeros(grid.shape, dtype=bool))
    costmap.scanned[:] = True
    cell = (2.0 + 0.39, 2.0 - 0.22)  # 0.45 m away, 0.51 rad right of the heading
    costmap.scanned[costmap.grid.world_to_cell(*cell)] = False
    follower = GuardedFollower(guard=GuardConfig(turn_to_look=0.6))
    follower.start(grid_path([(2.0, 2.0), (4.0, 2.0)]))
    base = SimBase(Pose2D(2.0, 2.0, 0.0))
    cmds = _drive(follower, costmap, base, 6.0)
    assert cmds[-1].blocking_xy is not None
    off = abs(wrap_angle(math.atan2(cell[1] - base.pose.y, cell[0] - base.pose.x) - base.pose.yaw))
    assert off < 0.25, off


@pytest.mark.parametrize("look_ahead", [1.0, None])
def test_when_clear_the_head_looks_along_the_path_or_is_left_to_the_caller(look_ahead: float | None) -> None:
    grid = GridSpec.covering(6.0, 3.0, 0.05)
    costmap = LayeredCostmap(grid, np.zeros(grid.shape, dtype=bool))
    costmap.scanned[:] = True
    path = grid_path([(0.8, 1.5), (5.0, 1.5)])
    follower = GuardedFollower(guard=GuardConfig(look_ahead=look_ahead))
    follower.start(path)
    cmd = follower.step(costmap, Pose2D(0.8, 1.5, 0.0), np.zeros(3), DT, 0.0)
    assert cmd.blocking_xy is None
    assert cmd.look_xy == (None if look_ahead is None else pytest.approx((1.8, 1.5), abs=1e-6))


def test_point_along_clamps_to_the_ends() -> None:
    path = [Pose2D(0.0, 0.0), Pose2D(1.0, 0.0), Pose2D(1.0, 1.0)]
    assert point_along(path, -1.0) == (0.0, 0.0)
    assert point_along(path, 1.5) == pytest.approx((1.0, 0.5))
    assert point_along(path, 9.0) == (1.0, 1.0)


def test_misuse_raises() -> None:
    with pytest.raises(RuntimeError, match="before start"):
        GuardedFollower().step(_half_scanned(), Pose2D(0.0, 0.0), np.zeros(3), DT, 0.0)
    with pytest.raises(ValueError, match="blocked_timeout_s"):
        GuardConfig(blocked_timeout_s=-1.0)


BOARD_X = (3.0, 3.8)  # [m] a placed board (traversable override) across the path


def _with_board() -> LayeredCostmap:
    costmap = _half_scanned()
    costmap.scanned[:] = True
    gx, _ = costmap.grid.cell_centers()
    costmap.traversable[(gx > BOARD_X[0]) & (gx < BOARD_X[1])] = True
    return costmap


def _support_front(pose: Pose2D) -> float:
    return pose.x + PR2_BASE.support_half_extents[0]


def test_the_base_crawls_onto_a_placed_board_and_over_it_then_speeds_up_again() -> None:
    costmap = _with_board()
    follower = GuardedFollower()
    follower.start(grid_path([(0.6, 1.5), (5.6, 1.5)]))
    base = SimBase(Pose2D(0.6, 1.5, 0.0))
    cmds = _drive(follower, costmap, base, 40.0)
    assert cmds[-1].done
    crawl = follower.guard.crawl_speed
    assert crawl is not None
    speeds = [(p.x, float(np.hypot(c.vx, c.vy))) for p, c in zip(base.trace[::SUBSTEPS], cmds, strict=False)]
    on_board = [
        v
        for x, v in speeds
        if BOARD_X[0] <= _support_front(Pose2D(x, 1.5, 0.0)) and x - PR2_BASE.support_half_extents[0] <= BOARD_X[1]
    ]
    assert on_board and max(on_board) <= crawl + 0.02, "the wheels must meet and ride the board at crawl speed"
    assert max(v for x, v in speeds if x < 1.8) > 0.4, "far from the board the base drives at full speed"
    assert max(v for x, v in speeds if x > 4.6) > 0.25, "past the board the base speeds up again"


def test_without_a_crawl_speed_the_board_does_not_slow_the_base() -> None:
    costmap = _with_board()
    follower = GuardedFollower(guard=GuardConfig(crawl_speed=None))
    follower.start(grid_path([(0.6, 1.5), (5.6, 1.5)]))
    base = SimBase(Pose2D(0.6, 1.5, 0.0))
    cmds = _drive(follower, costmap, base, 40.0)
    assert cmds[-1].done
    assert max(float(np.hypot(c.vx, c.vy)) for c in cmds) > 0.4
    at_board = [
        float(np.hypot(c.vx, c.vy)) for p, c in zip(base.trace[::SUBSTEPS], cmds, strict=False) if 3.0 < p.x < 3.5
    ]
    assert at_board and max(at_board) > 0.3


def test_driven_backwards_it_looks_at_the_unscanned_floor_it_will_need_before_it_stops_for_it() -> None:
    """Carrying, the base can drive backwards (a corridor too narrow to turn with the load):
    the floor where it goes is behind the camera and, unscanned, stopped it for good once the
    load hid it (the regrasp e2e run). The head looks at the first unscanned floor the
    base will reach along the path while the way to it is still clear."""
    costmap = _half_scanned()  # scanned for x < 3
    path = tuple(Pose2D(p.x, p.y, math.pi) for p in grid_path([(0.8, 1.5), (5.0, 1.5)]))  # facing back
    follower = GuardedFollower(guard=GuardConfig(look_ahead=None, preview=3.0))
    follower.start(path)
    cmd = follower.step(costmap, Pose2D(0.8, 1.5, math.pi), np.zeros(3), DT, 0.0)
    assert cmd.blocking_xy is None and cmd.look_xy is not None
    assert cmd.look_xy[0] > SCANNED_UP_TO and cmd.look_xy[0] < 0.8 + 3.0 + PR2_BASE.body_length
    assert cmd.preview_xy == cmd.look_xy
    costmap.scanned[:] = True
    cmd = follower.step(costmap, Pose2D(0.8, 1.5, math.pi), np.zeros(3), DT, DT)
    assert cmd.look_xy is None and cmd.preview_xy is None


def test_a_base_that_gets_no_further_along_the_path_is_reported_stalled() -> None:
    """Something the map does not show holds the base (or the follower cannot settle on a
    move): commanded, it gets no further. After ``stall_timeout_s`` the step says so
    (generated gen_s1_0012 jittered in place with a board for 800 s); a base that drives
    on never is."""
    grid = GridSpec.covering(6.0, 3.0, 0.05)
    costmap = LayeredCostmap(grid, np.zeros(grid.shape, dtype=bool))
    costmap.scanned[:] = True
    path = grid_path([(0.8, 1.5), (5.0, 1.5)])
    held = GuardedFollower(guard=GuardConfig(stall_timeout_s=5.0))
    held.start(path)
    pose = Pose2D(0.8, 1.5, 0.0)
    stalled = [held.step(costmap, pose, np.zeros(3), DT, k * DT).stalled for k in range(int(8.0 / DT))]
    first = stalled.index(True)
    assert 5.0 <= first * DT <= 5.5 and all(stalled[first:])
    free = GuardedFollower(guard=GuardConfig(stall_timeout_s=5.0))
    free.start(path)
    cmds = _drive(free, costmap, SimBase(pose), 40.0)
    assert cmds[-1].done and not any(c.stalled for c in cmds)
