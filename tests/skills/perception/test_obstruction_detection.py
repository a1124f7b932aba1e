"""Per-frame hole and spill detection on ray-cast frames: no false alarms on clean floor,
holes and spills told apart, hole polygons measured geometrically (far edge included),
bad frames and bad configuration handled."""

from __future__ import annotations

import logging
import math
from collections.abc import Callable

import numpy as np
import pytest

from bt_envtool.geometry import Pose2D, points_in_convex_polygon, rectangle_corners
from bt_envtool.robot import CameraFrame
from bt_envtool.skills.perception.boxes import OrientedBox
from bt_envtool.skills.perception.obstruction_detection import (
    DetectionConfig,
    HoleClassConfig,
    HsvThreshold,
    SpillClassConfig,
    detect_obstructions,
)
from tests.skills.synthetic_frames import (
    Box,
    Pit,
    Scene,
    board_on_pedestal,
    head_view,
    polygon_edge_error,
    room_walls,
    spill_box,
)

HOLE = Pit(center=(4.25, 6.0), size=(0.5, 1.6))  # x in [4.0, 4.5], y in [5.2, 6.8]
SPILL_CENTER, SPILL_SIZE = (3.0, 4.6), (0.6, 0.5)


def _furniture() -> list[Box]:
    return [*board_on_pedestal((3.0, 7.2), 0.3), Box((2.6, 3.2, 0.175), (0.35, 0.35, 0.35)), *room_walls(12.0, 8.0)]


@pytest.mark.parametrize(
    ("base", "target"),
    [
        ((1.5, 2.0), (3.5, 2.0, 0.0)),
        ((1.5, 2.0), (3.0, 4.0, 0.0)),
        ((2.0, 5.0), (4.0, 6.0, 0.0)),
        ((2.0, 6.5), (3.0, 7.2, 0.3)),
        ((6.0, 4.0), (8.0, 4.0, 0.0)),
        ((6.0, 4.0), (6.0, 6.5, 0.0)),
        ((9.0, 6.0), (7.0, 4.5, 0.0)),
        ((10.5, 1.5), (11.5, 3.0, 0.5)),
        ((4.0, 2.5), (2.6, 3.2, 0.2)),
        ((3.0, 1.0), (3.0, 0.0, 0.6)),
    ],
)
def test_clean_floor_gives_no_obstruction(base: tuple[float, float], target: tuple[float, float, float]) -> None:
    frame = head_view(Scene(boxes=_furniture()), base, target)
    assert detect_obstructions(frame) == []


def test_hole_and_spill_in_one_frame_are_told_apart() -> None:
    scene = Scene(pits=[HOLE], boxes=[spill_box(SPILL_CENTER, SPILL_SIZE), *_furniture()])
    frame = head_view(scene, (1.2, 5.3), (3.6, 5.3, 0.0))
    found = detect_obstructions(frame)
    kinds = sorted(o.kind for o in found)
    assert kinds == ["hole", "spill"]
    hole = next(o for o in found if o.kind == "hole")
    spill = next(o for o in found if o.kind == "spill")
    # Each polygon lies on its own obstruction, within a centimetre of it.
    assert points_in_convex_polygon(hole.polygon, HOLE.corners(), margin=0.01).all()
    spill_truth = rectangle_corners(SPILL_CENTER, SPILL_SIZE, 0.0)
    assert points_in_convex_polygon(spill.polygon, spill_truth, margin=0.01).all()
    assert polygon_edge_error(spill.polygon, spill_truth) < 0.03
    assert hole.area > 0.6 * 0.8 and spill.area > 0.9 * 0.3
    assert 0.5 < hole.confidence <= 1.0 and 0.5 < spill.confidence <= 1.0


def test_far_edge_comes_from_geometry_not_from_colour() -> None:
    """Dark pixels projected onto z = 0 end short of the far edge (the pit wall's top band
    shows floor colour); the 3-D points below the floor put it where it is."""
    frame = head_view(Scene(pits=[HOLE], boxes=room_walls(12.0, 8.0)), (2.0, 6.0), (4.25, 6.0, 0.0))
    # The naive method: rays through dark pixels meet the floor plane.
    dark = (frame.rgb.max(axis=-1) < 0.2 * 255) & (frame.depth > 0)
    cam = frame.camera_position
    pts = frame.points_world[dark].astype(float)
    naive_x = cam[0] + cam[2] / (cam[2] - pts[:, 2]) * (pts[:, 0] - cam[0])
    assert naive_x.max() < 4.45  # the error the notes measured (4.385 instead of 4.50)
    (hole,) = detect_obstructions(frame)
    assert abs(hole.polygon[:, 0].max() - 4.5) < 0.01
    assert abs(hole.polygon[:, 0].min() - 4.0) < 0.02
    assert points_in_convex_polygon(hole.polygon, HOLE.corners(), margin=0.005).all()


def test_a_wall_standing_over_the_pit_edge_bounds_the_hole_at_its_face() -> None:
    """A corridor floor collapsed under the walls: the camera sees the pit's side walls
    below the corridor walls, but the opening ends at the walls' faces, where it can be
    seen and reached."""
    pit = Pit(center=(4.25, 6.0), size=(0.5, 2.0))  # y 5.0..7.0
    walls = [Box((4.25, 5.0, 0.6), (3.0, 0.1, 1.2), 0.0), Box((4.25, 7.0, 0.6), (3.0, 0.1, 1.2), 0.0)]
    frame = head_view(Scene(pits=[pit], boxes=walls), (2.5, 6.0), (4.25, 6.0, 0.0))
    (hole,) = detect_obstructions(frame)
    visible = rectangle_corners((4.25, 6.0), (0.5, 1.9), 0.0)  # between the faces at y 5.05 and 6.95
    assert polygon_edge_error(hole.polygon, visible) < 0.02
    # Without the reach limit the pit walls' xy (y = 5.0 and 7.0) would count.
    loose = DetectionConfig(hole=HoleClassConfig(rim_reach=1.0))
    (under,) = detect_obstructions(frame, loose)
    assert under.polygon[:, 1].min() < 5.03 and under.polygon[:, 1].max() > 6.97


def test_rotated_hole_polygon_stays_inside_the_opening() -> None:
    pit = Pit(center=(5.0, 4.0), size=(0.7, 1.2), yaw=0.5)
    for base, target in (((3.0, 4.0), (5.0, 4.0, 0.0)), ((5.5, 2.0), (5.0, 4.0, 0.0)), ((4.0, 5.8), (5.0, 4.0, 0.0))):
        (hole,) = detect_obstructions(head_view(Scene(pits=[pit]), base, target))
        assert hole.kind == "hole"
        assert points_in_convex_polygon(hole.polygon, pit.corners(), margin=0.005).all()


def test_self_filter_hides_what_the_robot_carries() -> None:
    frame = head_view(Scene(pits=[HOLE]), (2.0, 6.0), (4.25, 6.0, 0.0))
    assert [o.kind for o in detect_obstructions(frame)] == ["hole"]
    over_the_pit = OrientedBox((4.25, 6.0, -0.5), (0.6, 1.8, 1.2))
    assert detect_obstructions(frame, exclude=[over_the_pit]) == []


def test_hole_clipped_by_the_image_border_has_lower_confidence() -> None:
    scene = Scene(pits=[HOLE])
    whole = detect_obstructions(head_view(scene, (2.0, 6.0), (4.25, 6.0, 0.0)))[0]
    clipped = detect_obstructions(head_view(scene, (2.0, 6.0), (4.25, 5.0, 0.0)))[0]
    assert whole.clipped_fraction == 0.0 and clipped.clipped_fraction > 0.05
    assert clipped.confidence < whole.confidence


def _blank_frame(depth: np.ndarray, points: np.ndarray) -> CameraFrame:
    h, w = depth.shape
    from tests.skills.synthetic_frames import KINECT

    return CameraFrame(0.0, np.zeros((h, w, 3), np.uint8), depth, points, KINECT, np.eye(4), Pose2D(0.0, 0.0))


@pytest.mark.parametrize(
    "frame",
    [
        _blank_frame(np.ones((480, 640), np.float32), np.full((480, 640, 3), np.nan, np.float32)),
        _blank_frame(np.zeros((480, 640), np.float32), np.zeros((480, 640, 3), np.float32)),
        _blank_frame(np.zeros((0, 0), np.float32), np.zeros((0, 0, 3), np.float32)),
    ],
    ids=["all-nan", "zero-depth", "empty"],
)
def test_bad_frames_give_nothing_and_say_why(frame: CameraFrame, caplog: pytest.LogCaptureFixture) -> None:
    with caplog.at_level(logging.WARNING, logger="bt_envtool.skills.perception.obstruction_detection"):
        assert detect_obstructions(frame) == []
    assert any("skipped" in r.getMessage() for r in caplog.records)


@pytest.mark.parametrize(
    "make",
    [
        lambda: HoleClassConfig(below_floor_tol=-0.01),
        lambda: HoleClassConfig(rim_reach=-0.01),
        lambda: SpillClassConfig(floor_tol=0.0),
        lambda: SpillClassConfig(floor_tol=math.nan),
        lambda: HsvThreshold(val_min=0.5, val_max=0.2),
        lambda: HsvThreshold(hue_max=400.0),
        lambda: DetectionConfig(stride=0),
        lambda: DetectionConfig(max_range=-1.0),
    ],
)
def test_out_of_range_config_is_refused(make: Callable[[], object]) -> None:
    with pytest.raises(ValueError):
        make()
