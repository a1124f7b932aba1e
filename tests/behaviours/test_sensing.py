"""Sense behaviours, one at a time, against the fake robot and synthetic RGB-D frames."""

from __future__ import annotations

import numpy as np
import pytest
from py_trees.common import Status

from bt_envtool.behaviours import keys
from bt_envtool.behaviours.base import SetupError
from bt_envtool.behaviours.sensing import (
    CaptureHeadFrame,
    ReadOdometry,
    TrackObstructions,
    UpdateCandidates,
    UpdateScannedSpace,
)
from bt_envtool.geometry import Pose2D
from bt_envtool.robot import CameraFrame
from tests.behaviours.fakes import FakeRobot, services_for, setup, writer
from tests.skills.synthetic_frames import Pit, Scene, board_on_pedestal, head_view, room_walls

START = Pose2D(1.0, 2.0, 0.0)


def _frames(scene: Scene, target: tuple[float, float, float]):  # type: ignore[no-untyped-def]
    def source(robot: FakeRobot) -> CameraFrame:
        pose = robot.base_pose()
        return head_view(scene, (pose.x, pose.y), target, stamp=robot.time)

    return source


def _feed(frame: CameraFrame, seq: int) -> None:
    client = writer(keys.FRAME, keys.FRAME_SEQ, keys.SELF_FILTER, keys.BASE_POSE)
    client.set(keys.FRAME, frame)
    client.set(keys.FRAME_SEQ, seq)
    client.set(keys.SELF_FILTER, [])
    client.set(keys.BASE_POSE, frame.base_pose)


def test_read_odometry_snapshots_the_pose_and_counts_ticks() -> None:
    robot, services = FakeRobot(START), services_for()
    odometry = ReadOdometry()
    setup(odometry, robot, services)
    robot.set_base_velocity(0.2, 0.0, 0.1)
    odometry.tick_once()
    robot.step(1.0)
    odometry.tick_once()
    reader = writer(keys.BASE_POSE, keys.BASE_VELOCITY, keys.STAMP, keys.TICK)
    assert odometry.status == Status.SUCCESS
    assert reader.get(keys.TICK) == 2
    assert reader.get(keys.STAMP) == pytest.approx(1.0)
    assert reader.get(keys.BASE_POSE).x == pytest.approx(1.2, abs=1e-3)
    assert reader.get(keys.BASE_VELOCITY).tolist() == pytest.approx([0.2, 0.0, 0.1])
    assert "tick 2" in odometry.feedback_message


def test_setup_without_robot_or_services_fails_fast() -> None:
    with pytest.raises(SetupError, match="robot"):
        ReadOdometry().setup(services=services_for())
    with pytest.raises(SetupError, match="services"):
        ReadOdometry().setup(robot=FakeRobot())


def test_capture_head_frame_renders_every_nth_tick_with_a_self_filter() -> None:
    scene = Scene(boxes=room_walls(6.0, 4.0))
    robot, services = FakeRobot(START, frames=_frames(scene, (3.0, 2.0, 0.0))), services_for()
    capture = CaptureHeadFrame(every_n_ticks=4)
    setup(capture, robot, services)
    for _ in range(9):
        capture.tick_once()
        assert capture.status == Status.SUCCESS
        robot.step(0.05)
    reader = writer(keys.FRAME, keys.FRAME_SEQ, keys.SELF_FILTER)
    assert robot.captures == 3  # ticks 0, 4 and 8
    assert reader.get(keys.FRAME_SEQ) == 3
    assert reader.get(keys.FRAME).stamp == pytest.approx(0.4)
    assert reader.get(keys.SELF_FILTER), "the robot's own body box"
    assert services.timings.summary()["frame_capture"].count == 3


def test_a_lost_frame_keeps_the_last_frame_and_its_count() -> None:
    scene = Scene(boxes=room_walls(6.0, 4.0))
    real = _frames(scene, (3.0, 2.0, 0.0))

    def flaky(robot: FakeRobot) -> CameraFrame | None:
        return None if robot.captures == 2 else real(robot)  # the second capture is lost

    robot, services = FakeRobot(START, frames=flaky), services_for()
    capture = CaptureHeadFrame(every_n_ticks=1)
    setup(capture, robot, services)
    reader = writer(keys.FRAME, keys.FRAME_SEQ)
    stamps = []
    for _ in range(3):
        capture.tick_once()
        assert capture.status == Status.SUCCESS
        stamps.append((reader.get(keys.FRAME_SEQ), reader.get(keys.FRAME).stamp))
        robot.step(0.05)
    assert stamps == [(1, 0.0), (1, 0.0), (2, pytest.approx(0.1))]
    assert robot.captures == 3


def test_track_obstructions_reports_a_stable_hole_into_the_costmap() -> None:
    pit = Pit(center=(3.0, 2.0), size=(0.5, 1.6))
    scene = Scene(pits=[pit], boxes=room_walls(6.0, 4.0))
    robot, services = FakeRobot(START), services_for()
    track = TrackObstructions()
    setup(track, robot, services)
    frame = head_view(scene, (START.x, START.y), (3.0, 2.0, 0.0))
    reader = writer(keys.OBSTRUCTIONS, keys.MAP_VERSION, keys.OBSERVATIONS)
    for seq in range(1, 6):
        _feed(frame, seq)
        track.tick_once()
        assert track.status == Status.SUCCESS
    reported = reader.get(keys.OBSTRUCTIONS)
    assert [t.kind for t in reported] == ["hole"]
    assert reader.get(keys.MAP_VERSION) >= 1
    layer = services.costmap.obstructions
    row, col = services.costmap.grid.world_to_cell(3.0, 2.0)
    assert layer[row, col] == reported[0].report_id
    far = services.costmap.grid.world_to_cell(5.0, 3.5)
    assert layer[far] == 0
    # The same frame again is not new: nothing is detected twice.
    count = services.timings.summary()["obstruction_detection"].count
    track.tick_once()
    assert services.timings.summary()["obstruction_detection"].count == count


def test_update_scanned_space_marks_the_start_footprint_then_scans_frames() -> None:
    scene = Scene(boxes=room_walls(6.0, 4.0))
    robot, services = FakeRobot(START), services_for()
    writer(keys.BASE_POSE).set(keys.BASE_POSE, START)
    scan = UpdateScannedSpace()
    setup(scan, robot, services)
    scan.tick_once()
    costmap = services.costmap
    assert costmap.scanned[costmap.grid.world_to_cell(START.x, START.y)]
    assert not costmap.scanned[costmap.grid.world_to_cell(3.0, 2.0)]
    before = int(costmap.scanned.sum())
    _feed(head_view(scene, (START.x, START.y), (3.0, 2.0, 0.0)), 1)
    scan.tick_once()
    assert costmap.scanned[costmap.grid.world_to_cell(3.0, 2.0)]
    assert int(costmap.scanned.sum()) > before
    assert writer(keys.SCAN_VERSION).get(keys.SCAN_VERSION) == 2


def test_update_candidates_clusters_in_the_background_and_fuses_on_the_next_tick() -> None:
    scene = Scene(boxes=[*board_on_pedestal((3.0, 2.0)), *room_walls(6.0, 4.0)])
    robot, services = FakeRobot(START), services_for()
    candidates = UpdateCandidates()
    setup(candidates, robot, services)
    _feed(head_view(scene, (START.x, START.y), (3.0, 2.0, 0.4)), 1)
    candidates.tick_once()
    reader = writer(keys.CANDIDATES, keys.CANDIDATES_VERSION)
    assert candidates.status == Status.SUCCESS  # sensing never holds the tree up
    assert reader.get(keys.CANDIDATES) == []
    assert services.executor.wait_pending(timeout=30.0)
    candidates.tick_once()
    found = reader.get(keys.CANDIDATES)
    assert len(found) == 1
    assert found[0].length == pytest.approx(1.0, abs=0.05)
    assert found[0].rests_on == "support"
    assert np.hypot(found[0].center_xy[0] - 3.0, found[0].center_xy[1] - 2.0) < 0.05
    assert services.timings.summary()["candidate_evaluation"].count == 1
    services.shutdown()
