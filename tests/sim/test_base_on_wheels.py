"""The floor and the board carry the robot: the base stands on its wheels in the physics.

The planar x / y / yaw drives move the base; gravity presses its eight wheel spheres on
whatever is under them. These tests drive the PR2 in ``damaged_building``'s corridor
(the hole spans x 9.0 .. 9.5 across the whole corridor, y 5.0 .. 7.0) and check what a
robotics reader would: into an open hole the base tips and the run ends ``fell``; over a
board lying across the hole it rides on the board, which stays put.

How "the base's height stays within 1 cm of the floor's" is read: the base never sinks
more than 1 cm below the floor (the board bears its weight: nothing drops into the hole),
rides at most the board's 3 cm thickness + 1 cm above it, and is back within 1 cm of the
floor's height once it has driven off the board.
"""

from __future__ import annotations

import dataclasses
import io
import math
from pathlib import Path

import numpy as np
import pytest
import sapien

from bt_envtool.app.run import RunOptions, RunResult, run_episode
from bt_envtool.geometry import Pose2D
from bt_envtool.robot import JointGroup
from bt_envtool.robot_model import PR2_BASE
from bt_envtool.scenario import RobotStart, Scenario
from bt_envtool.scenario_loader import load_scenario, resolve_scenario
from bt_envtool.skills.perception.placement_check import check_placement, observe_placed_object
from sim_sapien.robot import SapienRobot
from sim_sapien.world import SapienWorld

HOLE = ((9.0, 5.0), (9.5, 5.0), (9.5, 7.0), (9.0, 7.0))
BOARD_THICKNESS = 0.03
# Where the escape tree leaves board_a (0.8 x 1.0 m) across the hole: its 1.0 m along x.
BOARD_ACROSS = (9.23, 6.02)


def _lay_board(world: SapienWorld, x: float, y: float) -> None:
    """Board_a flat on the floor, centred at (x, y), its 1.0 m length along world x."""
    q = [math.cos(-math.pi / 4), 0.0, 0.0, math.sin(-math.pi / 4)]
    world.objects["board_a"].set_pose(sapien.Pose([x, y, BOARD_THICKNESS / 2], q))


def _run_straight(scenario: Scenario, start: Pose2D, speed: float, limit_s: float, out: Path) -> RunResult:
    moved = dataclasses.replace(scenario, robot=RobotStart(start.x, start.y, start.yaw))
    options = RunOptions(
        tree="tests.sim.straight_drive:create_root",
        tree_params={"speed": speed},
        out_dir=out,
        view="none",
        progress=False,
        pictures=False,
        time_limit_s=limit_s,
    )
    return run_episode(moved, options, stdout=io.StringIO(), stderr=io.StringIO())


def test_driving_into_an_open_hole_tips_the_base_and_the_run_ends_fell(tmp_path: Path) -> None:
    scenario = load_scenario(resolve_scenario("damaged_building"))
    result = _run_straight(scenario, Pose2D(8.2, 6.0, 0.0), speed=0.3, limit_s=8.0, out=tmp_path)
    assert result.outcome == "fell", result.reason
    motion = result.report["ground_truth"]["base_motion"]
    # By physics: the front wheels dropped over the edge and the base tipped forward.
    assert motion["max_tilt_deg"] > 10.0 or motion["min_z_m"] < -0.05
    assert "tilted" in result.reason or "sank" in result.reason
    assert result.final_pose.x > 8.7  # it got to the hole's edge (x 9.0) before it fell
    # The caster ray-cast, the second opinion, agrees: a caster lost its ground.
    assert motion["caster_support_lost_s"] is not None
    assert not result.report["ground_truth"]["supported"]
    assert result.report_path is not None and result.report_path.exists()


@pytest.mark.parametrize("speed", [0.15, 0.45])
def test_a_board_across_the_hole_carries_the_robot_and_stays_put(world_factory, speed: float) -> None:
    world = world_factory("damaged_building")
    robot = SapienRobot(world)
    _lay_board(world, *BOARD_ACROSS)
    world.pr2.reset(Pose2D(8.0, 6.0, 0.0))
    robot.step(1.0)  # the board settles on the floor
    board_before = world.object_pose("board_a")[:3, 3].copy()
    heights, tilts = [], []
    robot.set_base_velocity(speed, 0.0, 0.0)
    t_end = robot.time + 2.6 / speed + 3.0
    while robot.base_pose().x < 10.5 and robot.time < t_end:
        robot.step(0.05)
        attitude = world.base_attitude()
        heights.append(attitude.z)
        tilts.append(attitude.tilt_deg)
        assert world.support().supported, f"the caster check lost support at x = {robot.base_pose().x:.2f}"
    robot.set_base_velocity(0.0, 0.0, 0.0)
    robot.step(0.5)
    assert robot.base_pose().x >= 10.5, "the robot did not get across"
    moved = world.object_pose("board_a")[:3, 3] - board_before
    assert math.hypot(moved[0], moved[1]) < 0.03
    assert min(heights) > -0.01  # the board bore the weight: nothing sank into the hole
    assert max(heights) < BOARD_THICKNESS + 0.01  # it rode on the board, it did not bounce
    assert max(heights) > BOARD_THICKNESS - 0.005  # ... and it really was up on the board
    assert abs(world.base_attitude().z) < 0.01  # back on the floor
    assert max(tilts) < 10.0


def test_a_board_resting_3_cm_on_one_edge_is_refused_by_the_placement_check(world_factory) -> None:
    """The robot refuses first: seen from where the tree looks after a drop, the board rests
    only 3 cm beyond the hole's near edge, under the 0.15 m bearing margin, so the placement
    check fails and the tree never drives onto it (the attempt counts as misplaced)."""
    world = world_factory("damaged_building")
    robot = SapienRobot(world)
    _lay_board(world, 9.0 - 0.03 + 0.5, 6.0)  # spans x 8.97 .. 9.97: 3 cm on the near floor
    world.pr2.reset(Pose2D(7.9, 6.0, 0.0))
    robot.set_joint_targets(JointGroup.HEAD, np.array([0.0, 0.6]))  # looking ~34 deg down
    robot.step(1.5)
    frames = [robot.capture_head()]
    placed = observe_placed_object(frames, HOLE)
    assert placed is not None, "the board must be seen"
    check = check_placement(placed, HOLE, crossing_yaw=0.0, min_width=PR2_BASE.wheel_track, bearing_margin=0.15)
    assert not check.ok
    assert check.margin_near == pytest.approx(0.03, abs=0.03)
    assert check.margin_far > 0.15
