"""Scanned space and seen obstacles: only floor the camera actually saw becomes scanned,
unexplained things above the floor become obstacles, the map's walls do not, and a moved
object's old place clears."""

from __future__ import annotations

import logging
import math

import numpy as np
import pytest

from bt_envtool.geometry import Pose2D
from bt_envtool.robot import CameraFrame
from bt_envtool.skills.map.costmap import LayeredCostmap
from bt_envtool.skills.map.grid import GridSpec
from bt_envtool.skills.perception.boxes import OrientedBox
from bt_envtool.skills.perception.clusters import ClusterConfig
from bt_envtool.skills.perception.scanned_space import ScanConfig, update_scanned_space
from tests.skills.synthetic_frames import (
    KINECT,
    Box,
    Pit,
    Scene,
    board_on_pedestal,
    head_view,
    room_walls,
    static_grid,
    visible_from,
)

GRID = GridSpec.covering(12.0, 8.0, 0.05)
WALLS = room_walls(12.0, 8.0)
CRATE = Box((4.0, 4.0, 0.3), (0.6, 0.6, 0.6))
PIT = Pit((4.5, 2.5), (0.6, 0.8))


def _costmap() -> LayeredCostmap:
    return LayeredCostmap(GRID, static_grid(GRID, WALLS))


def _cells_of(xmin: float, ymin: float, xmax: float, ymax: float) -> tuple[slice, slice]:
    r0, c0 = GRID.world_to_cell(xmin, ymin)
    r1, c1 = GRID.world_to_cell(xmax, ymax)
    return slice(r0, r1 + 1), slice(c0, c1 + 1)


def _sub_samples(rows: np.ndarray, cols: np.ndarray, n: int = 5) -> np.ndarray:
    """(cells, n*n, 3) floor points spread over each cell."""
    offsets = (np.arange(n) + 0.5) / n
    ox, oy = np.meshgrid(offsets, offsets)
    x = GRID.origin_x + (cols[:, None] + ox.ravel()[None]) * GRID.resolution
    y = GRID.origin_y + (rows[:, None] + oy.ravel()[None]) * GRID.resolution
    return np.stack([x, y, np.zeros_like(x)], axis=-1)


def _seen(scene: Scene, frame: CameraFrame, rows: np.ndarray, cols: np.ndarray, n: int) -> np.ndarray:
    """(cells, n*n): which floor points spread over each cell the camera sees."""
    samples = _sub_samples(rows, cols, n)
    return visible_from(scene, frame.camera_to_world, samples.reshape(-1, 3), KINECT).reshape(samples.shape[:2])


@pytest.mark.parametrize(
    ("base", "target"),
    [((2.0, 4.0), (4.5, 4.0, 0.0)), ((2.5, 2.5), (5.0, 3.0, 0.0)), ((6.5, 4.5), (4.0, 4.0, 0.0))],
)
def test_never_marks_a_cell_the_camera_did_not_see(
    base: tuple[float, float], target: tuple[float, float, float]
) -> None:
    scene = Scene(pits=[PIT], boxes=[CRATE, *WALLS])
    frame = head_view(scene, base, target)
    costmap = _costmap()
    update = update_scanned_space(costmap, frame, ScanConfig(stride=1))
    assert update.newly_scanned > 500
    rows, cols = np.nonzero(costmap.scanned)
    # Every scanned cell has floor the camera really saw (inside the image, not occluded):
    # checked on 5 x 5 points per cell, and on 40 x 40 for cells seen only in a sliver.
    unseen = ~_seen(scene, frame, rows, cols, 5).any(axis=1)
    assert _seen(scene, frame, rows[unseen], cols[unseen], 40).any(axis=1).all()
    # The hole's opening is never scanned, nor the crate's footprint.
    px0, py0 = PIT.center[0] - 0.3, PIT.center[1] - 0.4
    assert not costmap.scanned[_cells_of(px0 + 0.01, py0 + 0.01, px0 + 0.59, py0 + 0.79)].any()
    assert not costmap.scanned[_cells_of(3.71, 3.71, 4.29, 4.29)].any()
    # Behind the camera nothing is scanned.
    r, c = GRID.world_to_cell(base[0] - 0.5 * (target[0] - base[0]), base[1] - 0.5 * (target[1] - base[1]))
    assert not costmap.scanned[r, c]


def test_fully_occluded_cells_stay_unscanned() -> None:
    scene = Scene(boxes=[CRATE, *WALLS])
    frame = head_view(scene, (2.0, 4.0), (5.0, 4.0, 0.0))
    costmap = _costmap()
    update_scanned_space(costmap, frame, ScanConfig(stride=1))
    # Cells just behind the crate (x beyond its far face, |y - 4| < 0.25) that no point of
    # a fine 10 x 10 sampling shows to the camera.
    region = np.zeros(GRID.shape, bool)
    region[_cells_of(4.31, 3.75, 7.0, 4.25)] = True
    rows, cols = np.nonzero(region)
    hidden = ~_seen(scene, frame, rows, cols, 10).any(axis=1)
    assert hidden.sum() > 20
    assert not costmap.scanned[rows[hidden], cols[hidden]].any()


def test_unexplained_boxes_become_obstacles_walls_do_not() -> None:
    scene = Scene(boxes=[CRATE, *board_on_pedestal((7.0, 2.0)), *WALLS])
    costmap = _costmap()
    frame = head_view(scene, (5.5, 1.0), (7.0, 3.5, 0.3))
    update_scanned_space(costmap, frame)
    update_scanned_space(costmap, head_view(scene, (2.0, 4.0), (4.0, 4.0, 0.0)))
    assert costmap.obstacles[_cells_of(3.8, 3.8, 4.2, 4.2)].all()  # the crate's middle
    assert costmap.obstacles[_cells_of(6.7, 1.8, 7.3, 2.2)].any()  # the board on its pedestal
    walls_near = costmap.static.copy()
    assert not (costmap.obstacles & walls_near).any()
    assert not costmap.obstacles[:3, :].any() and not costmap.obstacles[-3:, :].any()  # walls y = 0 and 8


def test_a_moved_objects_place_clears() -> None:
    costmap = _costmap()
    view = ((2.0, 4.0), (4.0, 4.0, 0.0))
    update_scanned_space(costmap, head_view(Scene(boxes=[CRATE, *WALLS]), *view))
    crate_cells = _cells_of(3.8, 3.8, 4.2, 4.2)
    assert costmap.obstacles[crate_cells].all()
    update = update_scanned_space(costmap, head_view(Scene(boxes=list(WALLS)), *view))
    assert update.obstacles_cleared > 0
    assert not costmap.obstacles[crate_cells].any()
    assert costmap.scanned[crate_cells].all()


def test_a_board_lying_on_the_floor_is_neither_floor_nor_obstacle() -> None:
    board = Box((4.0, 4.0, 0.015), (1.0, 0.8, 0.03), 0.0, (0.7, 0.55, 0.35))
    costmap = _costmap()
    update_scanned_space(costmap, head_view(Scene(boxes=[board, *WALLS]), (2.0, 4.0), (4.0, 4.0, 0.0)))
    under = _cells_of(3.6, 3.7, 4.4, 4.3)
    assert not costmap.scanned[under].any()
    assert not costmap.obstacles[under].any()


def test_self_filter_keeps_the_robot_out_of_the_map() -> None:
    costmap = _costmap()
    frame = head_view(Scene(boxes=[CRATE, *WALLS]), (2.0, 4.0), (4.0, 4.0, 0.0))
    # A box 2 m ahead of a base at (2, 4) facing +x, given in the base frame.
    in_front = OrientedBox.in_base_frame(Pose2D(2.0, 4.0, 0.0), (2.0, 0.0, 0.3), (0.7, 0.9, 0.7), math.pi / 2)
    assert in_front.contains([[4.44, 4.0, 0.3], [4.0, 4.44, 0.3]]).tolist() == [True, False]  # turned
    update_scanned_space(costmap, frame, exclude=[in_front])
    assert not costmap.obstacles.any()


@pytest.mark.parametrize(
    ("depth", "points"),
    [
        (np.ones((480, 640), np.float32), np.full((480, 640, 3), np.nan, np.float32)),
        (np.zeros((480, 640), np.float32), np.zeros((480, 640, 3), np.float32)),
        (np.zeros((0, 0), np.float32), np.zeros((0, 0, 3), np.float32)),
    ],
    ids=["all-nan", "zero-depth", "empty"],
)
def test_bad_frames_change_nothing(depth: np.ndarray, points: np.ndarray, caplog: pytest.LogCaptureFixture) -> None:
    rgb = np.zeros((*depth.shape, 3), np.uint8)
    frame = CameraFrame(0.0, rgb, depth, points, KINECT, np.eye(4), Pose2D(0.0, 0.0))
    costmap = _costmap()
    with caplog.at_level(logging.WARNING, logger="bt_envtool.skills.perception.scanned_space"):
        update = update_scanned_space(costmap, frame)
    assert update.skipped and not update.changed
    assert not costmap.scanned.any() and not costmap.obstacles.any()
    assert any("skipped" in r.getMessage() for r in caplog.records)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"floor_tol": -0.01},
        {"obstacle_min_height": 0.01},
        {"obstacle_max_height": 0.0},
        {"max_range": 0.0},
        {"min_floor_points": 0},
        {"stride": 0},
        {"opening_growth": -0.001},
    ],
)
def test_invalid_scan_config_is_refused(kwargs: dict[str, float]) -> None:
    with pytest.raises(ValueError):
        ScanConfig(**kwargs)  # type: ignore[arg-type]


def test_a_board_seen_falling_stops_being_an_obstacle_once_it_lies_flat() -> None:
    costmap = _costmap()
    view = ((2.0, 4.0), (4.0, 4.0, 0.0))
    falling = Box((4.0, 4.0, 0.25), (1.0, 0.8, 0.03), 0.3, (0.7, 0.55, 0.35))  # mid-air, tilted
    update_scanned_space(costmap, head_view(Scene(boxes=[falling, *WALLS]), *view))
    middle = _cells_of(3.9, 3.9, 4.1, 4.1)
    assert costmap.obstacles[middle].all()
    flat = Box((4.0, 4.0, 0.015), (1.0, 0.8, 0.03), 0.0, (0.7, 0.55, 0.35))
    update = update_scanned_space(costmap, head_view(Scene(boxes=[flat, *WALLS]), *view))
    assert update.obstacles_cleared > 0
    assert not costmap.obstacles[middle].any()
    assert not costmap.scanned[middle].any()  # drivable only through the traversable override


def test_floor_counts_as_seen_only_within_the_range_where_objects_on_it_are_clustered() -> None:
    assert ScanConfig().max_range <= ClusterConfig().max_range
