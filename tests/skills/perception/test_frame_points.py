"""The prepared frame points (one cell and self-filter pass for all three perception skills)
give exactly what the per-point definitions give: the same self-filter hits as testing
every point against every box, the same cells, and through them the same scanned space
as the update before the fast path, the same detections as the unprepared path."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from bt_envtool.geometry import Pose2D
from bt_envtool.robot import CameraFrame
from bt_envtool.skills.map.costmap import LayeredCostmap
from bt_envtool.skills.perception.boxes import OrientedBox, inside_any_box
from bt_envtool.skills.perception.clusters import find_object_clusters
from bt_envtool.skills.perception.frame_points import prepare_frame_points
from bt_envtool.skills.perception.obstruction_detection import HsvThreshold, detect_obstructions
from bt_envtool.skills.perception.scanned_space import cell_indices, update_scanned_space
from bt_envtool.skills.perception.self_filter import robot_self_filter
from tests.skills.perception.board_scene import BOARD_CENTER, CRATE, GRID, STATIC, WALLS
from tests.skills.perception.scan_reference import reference_update_scanned_space
from tests.skills.synthetic_frames import Pit, Scene, board_on_pedestal, head_view, spill_box

PIT = Pit((3.0, 5.5), (0.6, 0.5), depth=0.4)
SCENE = Scene(
    boxes=[*board_on_pedestal(BOARD_CENTER, 0.4), CRATE, spill_box((4.2, 2.0), (0.5, 0.4), 0.3), *WALLS],
    pits=[PIT],
)


def _boxes(base: Pose2D) -> list[OrientedBox]:
    """The robot's self filter as a carrying robot has it: base, a board held in front
    (turned), the arms reaching to it, and two small turned boxes standing in for the arms'
    links."""
    held = OrientedBox.in_base_frame(base, (0.75, 0.0, 0.7), (0.8, 0.5, 0.05), 0.3)
    arms = [
        OrientedBox.in_base_frame(base, (0.4, 0.35, 0.9), (0.35, 0.12, 0.15), -0.4),
        OrientedBox.in_base_frame(base, (0.4, -0.35, 0.9), (0.35, 0.12, 0.15), 0.5),
    ]
    return robot_self_filter(base, carried=held) + arms


def _views() -> list[tuple[CameraFrame, list[OrientedBox]]]:
    """Frames from round the room, each with the self filter of a robot standing there;
    the camera's own points (the frame has none of the robot) come from the boxes being
    where the scene's floor, pit, spill and board are seen."""
    out = []
    for base_xy, target in (
        ((2.0, 4.0), (3.0, 5.5, 0.0)),
        ((4.5, 3.0), (6.0, 4.0, 0.45)),
        ((3.5, 1.2), (4.2, 2.0, 0.0)),
        ((8.0, 3.0), (8.5, 5.5, 0.2)),
    ):
        yaw = math.atan2(target[1] - base_xy[1], target[0] - base_xy[0])
        base = Pose2D(base_xy[0], base_xy[1], yaw)
        frame = head_view(SCENE, base_xy, target)
        # Put the robot where the camera looks: a base 1.2 m ahead of the real one makes
        # its boxes cover floor, pit rim or board in view.
        ahead = Pose2D(base.x + 1.2 * math.cos(yaw), base.y + 1.2 * math.sin(yaw), yaw + 0.2)
        out.append((frame, _boxes(ahead)))
    return out


VIEWS = _views()


@pytest.mark.parametrize("view", range(len(VIEWS)))
def test_cells_and_self_filter_hits_are_the_per_point_ones(view: int) -> None:
    frame, boxes = VIEWS[view]
    points = prepare_frame_points(frame, GRID, boxes)
    flat = frame.points_world.reshape(-1, 3)
    expected = inside_any_box(flat, boxes)
    assert expected.any(), "the view must put some points inside the boxes"
    np.testing.assert_array_equal(points.robot, expected)
    with np.errstate(invalid="ignore"):
        cols = np.floor((flat[:, 0] - GRID.origin_x) / GRID.resolution).astype(np.intp)
        rows = np.floor((flat[:, 1] - GRID.origin_y) / GRID.resolution).astype(np.intp)
    inside = (rows >= 0) & (rows < GRID.height) & (cols >= 0) & (cols < GRID.width)
    np.testing.assert_array_equal(points.in_grid, inside)
    np.testing.assert_array_equal(points.cell, np.where(inside, rows * GRID.width + cols, 0))
    cell, ok = cell_indices(GRID, flat[:, :2])
    np.testing.assert_array_equal(cell, points.cell)
    np.testing.assert_array_equal(ok, points.in_grid)


def test_points_off_the_grid_are_still_tested_against_the_boxes() -> None:
    frame, _ = VIEWS[0]
    small = dataclasses.replace(GRID, width=40, height=40)  # 2 x 2 m: most points fall off it
    box = OrientedBox((3.0, 5.5, -0.2), (0.8, 0.7, 0.5), 0.2)  # round the pit, off that grid
    points = prepare_frame_points(frame, small, [box])
    expected = inside_any_box(frame.points_world.reshape(-1, 3), [box])
    assert expected.any() and not points.in_grid[expected].any()
    np.testing.assert_array_equal(points.robot, expected)


@pytest.mark.parametrize("view", range(len(VIEWS)))
def test_scanned_space_matches_the_update_before_the_fast_path(view: int) -> None:
    frame, boxes = VIEWS[view]
    fast, slow = LayeredCostmap(GRID, STATIC.copy()), LayeredCostmap(GRID, STATIC.copy())
    # Obstacles seen earlier where this frame now sees floor, low points or nothing.
    fast.obstacles[60:120, 40:160:3] = True
    slow.obstacles[60:120, 40:160:3] = True
    for _ in range(2):  # the second frame meets the first one's layers
        got = update_scanned_space(fast, frame, exclude=boxes, points=prepare_frame_points(frame, GRID, boxes))
        want = reference_update_scanned_space(slow, frame, exclude=boxes)
        assert got == want
        np.testing.assert_array_equal(fast.scanned, slow.scanned)
        np.testing.assert_array_equal(fast.obstacles, slow.obstacles)
    assert slow.scanned.any()


@pytest.mark.parametrize("view", range(len(VIEWS)))
def test_detections_with_and_without_prepared_points_are_the_same(view: int) -> None:
    frame, boxes = VIEWS[view]
    fast = detect_obstructions(frame, exclude=boxes, points=prepare_frame_points(frame, GRID, boxes))
    slow = detect_obstructions(frame, exclude=boxes)
    assert [(o.kind, o.n_pixels, o.area, o.confidence) for o in fast] == [
        (o.kind, o.n_pixels, o.area, o.confidence) for o in slow
    ]
    for a, b in zip(fast, slow, strict=True):
        np.testing.assert_array_equal(a.polygon, b.polygon)


def test_points_prepared_for_another_frame_or_other_boxes_are_not_used() -> None:
    frame, boxes = VIEWS[1]
    other_frame, _ = VIEWS[0]
    wrong = [prepare_frame_points(other_frame, GRID, boxes), prepare_frame_points(frame, GRID, boxes[:1])]
    want = find_object_clusters(frame, GRID, STATIC, exclude=boxes)
    assert want, "the view shows the board"
    for points in wrong:
        got = find_object_clusters(frame, GRID, STATIC, exclude=boxes, points=points)
        assert [(c.center_xy, c.length, c.width, c.n_points) for c in got] == [
            (c.center_xy, c.length, c.width, c.n_points) for c in want
        ]
        costmap = LayeredCostmap(GRID, STATIC.copy())
        reference = LayeredCostmap(GRID, STATIC.copy())
        assert update_scanned_space(costmap, frame, exclude=boxes, points=points) == reference_update_scanned_space(
            reference, frame, exclude=boxes
        )


@pytest.mark.parametrize(
    "box",
    [
        HsvThreshold(hue_min=15.0, hue_max=75.0, sat_min=0.25, val_max=0.45),  # the spill's
        HsvThreshold(val_max=0.3),  # the pit's darkness
        HsvThreshold(hue_min=340.0, hue_max=20.0, sat_min=0.5, val_min=0.2),  # through 0 deg
    ],
)
def test_hsv_tables_give_the_float_tests_for_every_pixel_value(box: HsvThreshold) -> None:
    values = np.arange(256, dtype=np.uint8)
    rng = np.random.default_rng(0)
    # Every value of each channel with every value of another (the third at random), and
    # random triples.
    grid = np.stack(np.meshgrid(values, values, indexing="ij"), axis=-1).reshape(-1, 2)
    third = rng.integers(0, 256, len(grid)).astype(np.uint8)
    hsv = np.concatenate(
        [
            np.column_stack([grid, third]),
            np.column_stack([third, grid]),
            np.column_stack([grid[:, 0], third, grid[:, 1]]),
            rng.integers(0, 256, (200_000, 3)).astype(np.uint8),
        ]
    )
    h = hsv[..., 0].astype(np.float32) * 2.0
    s = hsv[..., 1].astype(np.float32) / 255.0
    v = hsv[..., 2].astype(np.float32) / 255.0
    want = (s >= box.sat_min) & (s <= box.sat_max) & (v >= box.val_min) & (v <= box.val_max)
    if box.hue_min <= box.hue_max:
        if box.hue_min > 0.0 or box.hue_max < 360.0:
            want &= (h >= box.hue_min) & (h <= box.hue_max)
    else:
        want &= (h >= box.hue_min) | (h <= box.hue_max)
    assert want.any() and not want.all()
    np.testing.assert_array_equal(box.matches(hsv), want)
