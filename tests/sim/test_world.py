"""The SAPIEN world and the PR2, against real physics and rendering."""

from __future__ import annotations

import math

import numpy as np
import pytest
from lxml import etree

from bt_envtool.geometry import Pose2D, wrap_angle
from bt_envtool.robot import ARMS, JointGroup
from sim_sapien.pr2_description import upstream_urdf
from sim_sapien.robot import SapienRobot

CONTROL_DT = 0.05


def _drive_to(robot: SapienRobot, target: Pose2D, timeout_s: float = 20.0) -> None:
    """A plain proportional pose controller (the drive layer under test, not the path follower)."""
    t_end = robot.time + timeout_s
    while robot.time < t_end:
        pose = robot.base_pose()
        ex, ey = target.x - pose.x, target.y - pose.y
        eyaw = wrap_angle(target.yaw - pose.yaw)
        if math.hypot(ex, ey) < 0.002 and abs(eyaw) < 0.002:
            break
        c, s = math.cos(pose.yaw), math.sin(pose.yaw)
        vx, vy = 1.5 * (c * ex + s * ey), 1.5 * (-s * ex + c * ey)
        speed = math.hypot(vx, vy)
        if speed > 0.5:
            vx, vy = vx * 0.5 / speed, vy * 0.5 / speed
        robot.set_base_velocity(vx, vy, float(np.clip(2.0 * eyaw, -1.0, 1.0)))
        robot.step(CONTROL_DT)
    robot.set_base_velocity(0.0, 0.0, 0.0)
    robot.step(0.5)


def test_pr2_drives_to_three_base_targets_and_stops(world_factory):
    robot = SapienRobot(world_factory("damaged_building"))
    for target in (Pose2D(2.5, 2.0, 0.0), Pose2D(3.0, 3.2, 1.2), Pose2D(1.8, 2.6, -2.5)):
        _drive_to(robot, target)
        pose = robot.base_pose()
        assert math.hypot(pose.x - target.x, pose.y - target.y) < 0.02
        assert abs(wrap_angle(pose.yaw - target.yaw)) < math.radians(2.0)
        assert np.linalg.norm(robot.base_velocity()[:2]) < 0.01  # it has stopped


def test_arm_joints_hold_still_for_ten_seconds(world_factory):
    robot = SapienRobot(world_factory("damaged_building"))
    before = {g: robot.joint_positions(g) for g in ARMS}
    for _ in range(int(10.0 / CONTROL_DT)):
        robot.step(CONTROL_DT)
    for g in ARMS:
        assert np.max(np.abs(robot.joint_positions(g) - before[g])) < 0.02


def test_head_camera_is_kinect_like(world_factory):
    robot = SapienRobot(world_factory("damaged_building"))
    frame = robot.capture_head()
    k = frame.intrinsics
    assert (k.width, k.height) == (640, 480)
    assert 2 * math.degrees(math.atan(k.width / 2 / k.fx)) == pytest.approx(57.0, abs=0.1)
    assert frame.rgb.shape == (480, 640, 3) and frame.depth.shape == (480, 640)


def test_floor_pixel_back_projects_onto_the_floor(world_factory):
    robot = SapienRobot(world_factory("damaged_building"))
    frame = robot.capture_head()
    # Back-project a bottom-centre pixel with the intrinsics/extrinsics and its depth.
    k = frame.intrinsics
    u, v = k.width // 2, int(k.height * 0.9)
    d = float(frame.depth[v, u])
    ray = np.array([(u + 0.5 - k.cx) / k.fx, (v + 0.5 - k.cy) / k.fy, 1.0]) * d
    p = frame.camera_to_world[:3, :3] @ ray + frame.camera_to_world[:3, 3]
    assert abs(p[2]) < 0.01
    assert np.linalg.norm(p - frame.points_world[v, u]) < 0.01


def test_known_box_corner_appears_at_its_world_position(world_factory):
    world = world_factory("damaged_building")
    robot = SapienRobot(world)
    # Face the desk (map box centred at (5.0, 1.0), 1.2 x 0.6 x 0.75): its top corner (4.4, 1.3, 0.75).
    corner = np.array([4.4, 1.3, 0.75])
    world.pr2.reset(Pose2D(2.6, 1.6, math.atan2(1.0 - 1.6, 5.0 - 2.6)))
    robot.set_joint_targets(JointGroup.HEAD, np.array([0.0, 0.45]))
    robot.step(1.5)
    frame = robot.capture_head()
    world_to_cam = np.linalg.inv(frame.camera_to_world)
    pc = world_to_cam[:3, :3] @ corner + world_to_cam[:3, 3]
    k = frame.intrinsics
    u, v = int(k.fx * pc[0] / pc[2] + k.cx), int(k.fy * pc[1] / pc[2] + k.cy)
    assert 5 <= u < k.width - 5 and 5 <= v < k.height - 5, "corner must be in view"
    window = frame.points_world[v - 3 : v + 4, u - 3 : u + 4].reshape(-1, 3)
    window = window[np.isfinite(window[:, 0])]
    assert np.min(np.linalg.norm(window - corner, axis=1)) < 0.02


def test_fall_check_floor_open_hole_and_bridged_hole(world_factory):
    world = world_factory("damaged_building")
    assert world.support().supported  # at the start, on the floor
    hole_center = Pose2D(9.25, 6.0, 0.0)  # the corridor hole spans x 9.0..9.5, y 5.0..7.0
    world.pr2.reset(hole_center)
    world.step(0.2)
    state = world.support()
    assert not state.supported
    # A board bridging the hole (placed by the test, not by the robot): the robot stands on it.
    board = world.objects["board_a"]
    import sapien

    board.set_pose(sapien.Pose([9.25, 6.0, 0.015]))
    world.pr2.reset(Pose2D(9.25, 6.0, 0.0), height=0.03)  # the wheels on the board's top
    world.step(0.2)
    state = world.support()
    assert state.supported and all(state.casters_supported)
    assert "board_a" in state.hit_names


def test_the_base_turns_through_full_turns_smoothly(world_factory):
    """PhysX wraps a continuous joint's position at +-2 pi; the yaw drive must not notice."""
    robot = SapienRobot(world_factory("open_corridor"))
    robot.set_base_velocity(0.0, 0.0, 1.0)
    rates = []
    for _ in range(int(15.0 / CONTROL_DT)):  # 15 rad: past 2 pi twice
        robot.step(CONTROL_DT)
        rates.append(robot.base_velocity()[2])
    robot.set_base_velocity(0.0, 0.0, 0.0)
    assert max(abs(r - 1.0) for r in rates[20:]) < 0.1


def test_the_arm_motors_are_no_stronger_than_the_real_pr2s(world_factory):
    # The PR2 URDF's rated efforts (30 N m at the shoulder, upper arm, elbow and forearm,
    # 10 at the wrist): what the real motors' current limits allow. Stronger simulated arms
    # pressing on a board levered the 140 kg base past 10 degrees.
    urdf = etree.parse(str(upstream_urdf()))
    rated = {
        j.get("name"): float(j.find("limit").get("effort")) for j in urdf.iter("joint") if j.find("limit") is not None
    }
    world = world_factory("damaged_building")
    names = (
        "shoulder_pan",
        "shoulder_lift",
        "upper_arm_roll",
        "elbow_flex",
        "forearm_roll",
        "wrist_flex",
        "wrist_roll",
    )
    joints = [f"{side}_{name}_joint" for side in ("l", "r") for name in names]
    for joint in joints:
        assert 0.0 < world.pr2.joints[joint].get_force_limit() <= rated[joint] + 1e-6, joint
    assert rated["l_shoulder_lift_joint"] == 30.0 and rated["l_wrist_flex_joint"] == 10.0
