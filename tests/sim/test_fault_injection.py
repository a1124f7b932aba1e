"""The world injects faults in SAPIEN when what it observes says so: frames go missing,
the camera goes dark, a box appears ahead of the driving base, the drive stalls while the
base docks at an object, a load put down by an obstruction is pushed. The robot is
driven through ``SapienRobot`` as the executive drives it; a carry is played by posing
the board in front of the moving base (the grasp itself is not under test here)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import sapien

from bt_envtool.faults import parse_fault
from bt_envtool.geometry import Pose2D
from bt_envtool.robot import JointGroup
from bt_envtool.scenario_loader import load_scenario, resolve_scenario
from bt_envtool.skills.navigation.head_scan import head_angles_to_look_at
from sim_sapien.fault_crate import AHEAD_M, CRATE_SIZE_M
from sim_sapien.robot import SapienRobot
from sim_sapien.world import SapienWorld

DT = 0.05


_ALIVE: list[SapienWorld] = []  # a world freed frees the renderer's shaders: the next one compiles them again


def _world(name: str, *faults: str, seed: int = 0) -> SapienWorld:
    world = SapienWorld(load_scenario(resolve_scenario(name)), seed=seed, faults=[parse_fault(f) for f in faults])
    _ALIVE.append(world)
    return world


def _record(world: SapienWorld) -> dict[str, object]:
    (record,) = world.faults.records()
    return record


def test_frames_1_gives_no_frames_and_a_share_is_lost_the_same_way_after_reset() -> None:
    world = _world("open_corridor", "frames:1", "frames:0.3")
    robot = SapienRobot(world)
    assert not world.faults.records()[0]["injected"]
    assert all(robot.capture_head() is None for _ in range(3))
    all_lost, _ = world.faults.records()
    assert all_lost["injected"] and all_lost["frames_lost"] == 3 and all_lost["at_s"] == 0.0

    world = _world("open_corridor", "frames:0.3")
    pattern = [world.faults.deliver_frame(0.0) for _ in range(400)]  # what each capture asks
    assert 0.25 <= pattern.count(False) / len(pattern) <= 0.35
    assert _record(world)["frames_lost"] == pattern.count(False)
    world.reset()
    assert [world.faults.deliver_frame(0.0) for _ in range(400)] == pattern  # seeded: the same frames


def test_a_blackout_gives_nothing_from_t_for_d_seconds() -> None:
    world = _world("open_corridor", "blackout@1:2")
    robot = SapienRobot(world)
    seen = {}
    for t in np.arange(0.0, 4.5, 0.5).round(2).tolist():
        robot.step(t - robot.time) if t > robot.time else None
        seen[t] = robot.capture_head() is not None if t in (0.5, 1.0, 2.5, 3.0) else world.faults.deliver_frame(t)
    assert seen == {t: not 1.0 <= t < 3.0 for t in seen}
    record = _record(world)
    assert record["injected"] and record["at_s"] == 1.0 and record["until_s"] == 3.0 and record["frames_lost"] == 4


def test_crate_at_path_puts_a_box_ahead_of_the_driving_base_where_the_camera_sees_it() -> None:
    world = _world("open_corridor", "crate@path")
    robot = SapienRobot(world)
    start = robot.base_pose()
    robot.set_base_velocity(0.4, 0.0, 0.0)
    pose_at: dict[float, Pose2D] = {}
    while not _record(world)["injected"] and robot.time < 10.0:
        pose_at[round(robot.time, 2)] = robot.base_pose()
        robot.step(DT)
    record = _record(world)
    assert record["injected"] and float(record["at_s"]) >= 5.0  # type: ignore[arg-type]
    robot.set_base_velocity(0.0, 0.0, 0.0)
    base = pose_at[round(float(record["at_s"]), 2)]  # type: ignore[arg-type]
    crate = next(e for e in world.scene.entities if e.name == "fault_crate")
    robot.step(1.0)
    center = np.asarray(crate.pose.p)
    expected = np.asarray(base.to_world((AHEAD_M, 0.0)))
    assert math.dist(center[:2], expected) < 0.05 and abs(base.y - start.y) < 0.01
    assert center[2] == pytest.approx(CRATE_SIZE_M / 2, abs=0.01)  # standing on the floor
    now = robot.base_pose()
    robot.set_joint_targets(JointGroup.HEAD, np.array(head_angles_to_look_at(now, (center[0], center[1], 0.2))))
    robot.step(1.0)
    frame = robot.capture_head()
    assert frame is not None
    pts = frame.points_world.reshape(-1, 3)
    on_box = (np.abs(pts[:, 0] - center[0]) < 0.25) & (np.abs(pts[:, 1] - center[1]) < 0.25) & (pts[:, 2] > 0.1)
    assert on_box.sum() > 500


def test_no_crate_lands_where_the_robot_must_stand_to_grasp_the_board() -> None:
    world = _world("damaged_building", "crate@path")
    heading = math.atan2(5.5 - 2.0, 3.5 - 1.5)  # straight at the board on its pedestal
    world.pr2.reset(Pose2D(1.5, 2.0, heading))
    robot = SapienRobot(world)
    robot.set_base_velocity(0.4, 0.0, 0.0)
    while robot.time < 7.5:  # 3 m of 4 m: 1.6 m ahead is the board's end, where it is grasped
        robot.step(DT)
    assert not _record(world)["injected"]


def test_stall_at_dock_blocks_the_drive_for_3_s_while_the_base_approaches_an_object() -> None:
    world = _world("damaged_building", "stall@dock")
    world.pr2.reset(Pose2D(2.2, 5.5, 0.0))  # the board on its pedestal is 1.3 m ahead
    robot = SapienRobot(world)
    robot.set_base_velocity(0.1, 0.0, 0.0)
    xs: list[tuple[float, float]] = []
    for _ in range(120):
        xs.append((robot.time, robot.base_pose().x))
        robot.step(DT)
    record = _record(world)
    assert record["injected"] and record["until_s"] == pytest.approx(float(record["at_s"]) + 3.0)  # type: ignore[arg-type]
    t0, t1 = float(record["at_s"]), float(record["until_s"])  # type: ignore[arg-type]
    during = [x for t, x in xs if t0 + 0.3 <= t <= t1]
    after = [x for t, x in xs if t >= t1 + 0.5]
    assert max(during) - min(during) < 0.01  # commanded, but it does not move
    assert after and after[-1] - during[-1] > 0.03  # and then it does, with no new command
    x0 = next(x for t, x in xs if t >= t0)
    assert 3.5 - x0 <= 1.2 + 1e-6  # it blocked near the board (at x = 3.5), while docking


def _carry_board_to(world: SapienWorld, robot: SapienRobot, drop_xy: tuple[float, float], drop_yaw: float) -> None:
    """Play a carry: 1.5 s driving with the board held 0.3 m up in front; then it lies at ``drop_xy``."""
    board = world.objects["board_a"]
    body = board.find_component_by_type(sapien.physx.PhysxRigidDynamicComponent)
    robot.set_base_velocity(0.2, 0.0, 0.0)
    for _ in range(30):
        pose = robot.base_pose()
        held = pose.to_world((0.8, 0.0))
        board.set_pose(sapien.Pose([float(held[0]), float(held[1]), 0.3], [1.0, 0.0, 0.0, 0.0]))
        body.set_linear_velocity([0.2 * math.cos(pose.yaw), 0.2 * math.sin(pose.yaw), 0.0])
        robot.step(DT)
    robot.set_base_velocity(0.0, 0.0, 0.0)
    quat = [math.cos(drop_yaw / 2), 0.0, 0.0, math.sin(drop_yaw / 2)]
    board.set_pose(sapien.Pose([drop_xy[0], drop_xy[1], 0.016], quat))
    body.set_linear_velocity([0.0, 0.0, 0.0])
    body.set_angular_velocity([0.0, 0.0, 0.0])


@pytest.mark.parametrize("seed", [0, 1])
def test_nudge_at_drop_pushes_a_board_put_down_across_the_hole(seed: int) -> None:
    world = _world("damaged_building", "nudge@drop", seed=seed)
    world.pr2.reset(Pose2D(7.7, 6.0, 0.0))
    robot = SapienRobot(world)
    _carry_board_to(world, robot, (9.25, 6.0), math.pi / 2)  # its 1.0 m side across the 0.5 m hole
    dropped = robot.time
    assert not _record(world)["injected"]
    start = np.asarray(world.object_pose("board_a")[:2, 3])
    for _ in range(60):
        robot.step(DT)
    record = _record(world)
    assert record["injected"] and float(record["at_s"]) - dropped < 1.0  # type: ignore[arg-type]
    detail = str(record["detail"])
    distance = float(detail.split(" pushed ")[1].split(" m ")[0])
    assert 0.15 <= distance <= 0.4
    moved = np.asarray(world.object_pose("board_a")[:2, 3]) - start
    if "across" in detail:  # sideways along the hole: it still spans it, moved by the distance
        assert abs(moved[1]) == pytest.approx(distance, abs=0.05) and abs(moved[0]) < 0.05
    else:  # along the crossing: it moves that way (and off its bearing if pushed far)
        assert abs(moved[0]) >= min(distance, 0.15) - 0.03


def test_slip_at_carry_pulls_the_carried_boards_far_end_down() -> None:
    world = _world("open_corridor", "slip@carry")
    world.pr2.reset(Pose2D(1.5, 2.0, 0.0))
    robot = SapienRobot(world)
    board = world.objects["board_a"]
    body = board.find_component_by_type(sapien.physx.PhysxRigidDynamicComponent)
    robot.set_base_velocity(0.2, 0.0, 0.0)
    while not _record(world)["injected"] and robot.time < 5.0:  # carried: 0.8 m up in front, moving with the base
        held = robot.base_pose().to_world((0.8, 0.0))
        board.set_pose(sapien.Pose([float(held[0]), float(held[1]), 0.8], [1.0, 0.0, 0.0, 0.0]))
        body.set_linear_velocity([0.2, 0.0, 0.0])
        body.set_angular_velocity([0.0, 0.0, 0.0])
        robot.step(DT)
    record = _record(world)
    assert record["injected"] and 1.0 <= float(record["at_s"]) <= 3.5  # type: ignore[arg-type]
    # The first pull acted in the last step (gravity alone gives the board 0.49 m/s down).
    pose = world.object_pose("board_a")
    v, w = np.asarray(body.get_linear_velocity()), np.asarray(body.get_angular_velocity())
    ends = {"far": pose[:3, 3] + 0.4 * pose[:3, 0], "near": pose[:3, 3] - 0.4 * pose[:3, 0]}  # 0.8 m along x
    vz = {k: float((v + np.cross(w, p - pose[:3, 3]))[2]) for k, p in ends.items()}
    assert vz["far"] < -1.0 and vz["far"] < vz["near"] - 0.5  # pulled down at the far end, not just falling
