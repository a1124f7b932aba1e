"""The slip monitor of a carried board: fingers every tick, the head camera every frame
(synthetic frames of a board held in front of a base at the origin, facing +x)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from bt_envtool.errors import ObjectSlipped
from bt_envtool.geometry import Pose2D
from bt_envtool.robot import CameraFrame, JointGroup
from bt_envtool.skills.perception.boxes import OrientedBox
from bt_envtool.skills.perception.slip_monitor import HeldObjectMonitor, measure_held, min_far_end_rise
from tests.skills.synthetic_frames import BOARD_RGB, Box, Scene, look_at, render

HELD = OrientedBox((0.89, 0.0, 0.6), (1.0, 0.8, 0.03), 0.0)  # base frame, as after the lift
HEAD = (0.05, 0.0, 1.35)
AHEAD = (2.5, 0.0, 0.0)  # where the carry looks: the floor beyond the board
HOLD = {JointGroup.LEFT_GRIPPER: 0.1, JointGroup.RIGHT_GRIPPER: 0.1}


def _frame(dx: float = 0.0, dy: float = 0.0, dz: float = 0.0, look: tuple[float, float, float] = AHEAD) -> CameraFrame:
    """The board displaced by (dx, dy, dz) from where it was held, seen looking at ``look``."""
    (x, y, z), size = HELD.center, HELD.size
    scene = Scene(boxes=[Box((x + dx, y + dy, z + dz), size, HELD.yaw, BOARD_RGB)])
    return render(scene, look_at(HEAD, look), base_pose=Pose2D(0.0, 0.0, 0.0))


def _monitor() -> HeldObjectMonitor:
    monitor = HeldObjectMonitor(HELD, HOLD)
    assert monitor.check_view(_frame()) is not None  # the reference view
    return monitor


def test_the_board_where_it_was_held_is_measured_and_is_no_slip() -> None:
    view = measure_held(_frame(), HELD)
    assert view is not None
    assert view.far_top_z == pytest.approx(0.615, abs=0.005) and view.center_y == pytest.approx(0.0, abs=0.005)
    monitor = _monitor()
    assert monitor.check_view(_frame(dx=0.01, dy=0.01)) is not None  # a centimetre is not a slip


@pytest.mark.parametrize(("dy", "dz"), [(0.0, -0.08), (0.08, 0.0)], ids=["far end dropped", "slid sideways"])
def test_a_board_that_dropped_or_slid_sideways_is_a_slip_with_its_last_seen_pose(dy: float, dz: float) -> None:
    monitor = _monitor()
    with pytest.raises(ObjectSlipped, match="camera sees the object") as err:
        monitor.check_view(_frame(dy=dy, dz=dz))
    last = err.value.details["last_seen"]
    assert last is not None and abs(last[0] - HELD.center[0]) < 0.05 and abs(last[1] - dy) < 0.03


@pytest.mark.parametrize("look", [(0.5, -0.4, 0.6), (0.4, -0.3, 0.0), (1.0, -0.8, 0.3)])
def test_a_view_of_only_part_of_the_board_gives_no_verdict(look: tuple[float, float, float]) -> None:
    # The head turned to look at the floor beside the base: the board is where it was
    # held, but the part in view is off-centre; judging from it would call a slip.
    frame = _frame(look=look)
    assert measure_held(frame, HELD) is None
    assert _monitor().check_view(frame) is None


def test_fingers_closing_or_losing_contact_are_a_slip_and_a_flicker_is_not() -> None:
    monitor = HeldObjectMonitor(HELD, HOLD)
    grip = dict(HOLD)
    touching = dict.fromkeys(HOLD, True)
    for _ in range(monitor.config.contact_grace_ticks):
        monitor.check_grip(grip, {**touching, JointGroup.LEFT_GRIPPER: False})
    monitor.check_grip(grip, touching)  # contact came back within the grace
    with pytest.raises(ObjectSlipped, match="left gripper lost contact"):
        for _ in range(monitor.config.contact_grace_ticks + 1):
            monitor.check_grip(grip, {**touching, JointGroup.LEFT_GRIPPER: False})
    monitor = HeldObjectMonitor(HELD, HOLD)
    with pytest.raises(ObjectSlipped, match="right gripper closed by"):
        monitor.check_grip({**grip, JointGroup.RIGHT_GRIPPER: 0.1 - 0.05}, touching)


def _tilted(frame: CameraFrame, roll: float, pitch: float, report: bool) -> CameraFrame:
    """The frame as the whole robot (head and held board together) tilted by roll, then
    pitch, about the floor under the base centre would see it: a wheel climbing a board.
    ``report``: whether the frame carries the tilt (the base IMU's reading)."""
    cr, sr, cp, sp = np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch)
    rot = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]]) @ np.array(
        [[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]]
    )
    pose = np.eye(4)
    pose[:3, :3] = rot
    points = (frame.points_world.reshape(-1, 3) @ rot.T).reshape(frame.points_world.shape).astype(np.float32)
    return dataclasses.replace(
        frame,
        points_world=points,
        camera_to_world=pose @ frame.camera_to_world,
        base_tilt=(roll, pitch) if report else (0.0, 0.0),
    )


@pytest.mark.parametrize(("roll", "pitch"), [(0.0, -0.06), (0.0, 0.05), (0.03, 0.05)])
def test_a_base_tilted_on_a_board_edge_is_no_slip_when_the_frame_says_so(roll: float, pitch: float) -> None:
    # 3.4 degrees of pitch lifts the far end of a board held 1.4 m ahead by 8 cm: without
    # the base's tilt the monitor calls that a slip (so this test can fail).
    monitor = _monitor()
    assert monitor.check_view(_tilted(_frame(), roll, pitch, report=True)) is not None
    with pytest.raises(ObjectSlipped):
        _monitor().check_view(_tilted(_frame(), roll, pitch, report=False))


@pytest.mark.parametrize(
    ("length", "rise", "held"),
    [
        (1.0, 0.07, True),  # damaged_building's board, as before
        (1.0, 0.05, False),  # pitched 6 deg: slipping
        (1.41, 0.05, True),  # gen_s1_0007's long heavy board, pitched 4-5 deg, held
        (1.41, 0.02, False),
        (3.0, 0.02, False),  # however long: an object left lying never counts as lifted
    ],
)
def test_the_far_end_must_rise_by_the_lift_less_a_few_degrees_of_pitch(length: float, rise: float, held: bool) -> None:
    need = min_far_end_rise(length, 0.15, 0.04)
    assert (rise >= need) is held
    assert need >= 0.03
