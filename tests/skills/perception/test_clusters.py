"""Object clusters in one frame: a board on a pedestal is one board (not the pedestal),
measured within 3 cm and 3 degrees; a crate rests on the floor; walls, floor and what the
robot carries are no clusters."""

from __future__ import annotations

import logging
import math
from collections.abc import Callable

import numpy as np
import pytest

from bt_envtool.skills.perception.boxes import OrientedBox
from bt_envtool.skills.perception.clusters import ClusterConfig, find_object_clusters
from tests.skills.perception.board_scene import (
    BAD_FRAMES,
    BOARD_CENTER,
    BOARD_YAW,
    GRID,
    SCENE,
    STATIC,
    WALLS,
    bad_frame,
    board_view,
    near,
    yaw_error,
)
from tests.skills.synthetic_frames import Scene, head_view


@pytest.mark.parametrize(("angle", "distance"), [(0.0, 1.5), (2.0, 2.0), (3.5, 2.5), (5.0, 1.8)])
def test_board_on_pedestal_is_one_board_measured_within_3cm(angle: float, distance: float) -> None:
    clusters = find_object_clusters(board_view(angle, distance), GRID, STATIC)
    (board,) = near(clusters, BOARD_CENTER)  # one object there: the board, not the pedestal
    assert board.length == pytest.approx(1.0, abs=0.03)
    assert board.width == pytest.approx(0.8, abs=0.03)
    assert board.thickness == pytest.approx(0.03, abs=0.01)
    assert math.dist(board.center_xy, BOARD_CENTER) < 0.03
    assert board.bottom_height == pytest.approx(0.45, abs=0.03)
    assert math.degrees(yaw_error(board.yaw, BOARD_YAW)) < 3.0
    assert board.rests_on == "support" and board.support_height == pytest.approx(0.45, abs=0.02)
    assert board.flatness_rms < 0.002
    assert not board.clipped


def test_crate_on_the_floor_is_measured_and_rests_on_the_floor() -> None:
    frame = head_view(SCENE, (7.0, 4.5), (8.5, 5.5, 0.2))
    (crate,) = near(find_object_clusters(frame, GRID, STATIC), (8.5, 5.5), 0.3)
    assert crate.rests_on == "floor"
    assert crate.thickness == pytest.approx(0.35, abs=0.02)
    assert crate.length == pytest.approx(0.35, abs=0.02) and crate.width == pytest.approx(0.35, abs=0.02)


def test_walls_and_floor_are_not_clusters() -> None:
    frame = head_view(Scene(boxes=list(WALLS)), (2.0, 2.0), (0.0, 4.0, 0.5))
    assert find_object_clusters(frame, GRID, STATIC) == []


def test_self_filter_hides_a_carried_board() -> None:
    frame = board_view(0.0, 2.0)
    carried = OrientedBox((BOARD_CENTER[0], BOARD_CENTER[1], 0.465), (1.05, 1.05, 0.04), BOARD_YAW)
    pedestal_only = near(find_object_clusters(frame, GRID, STATIC, exclude=[carried]), BOARD_CENTER)
    assert all(c.length < 0.5 for c in pedestal_only)


@BAD_FRAMES
def test_bad_frames_give_no_clusters(depth: np.ndarray, points: np.ndarray, caplog: pytest.LogCaptureFixture) -> None:
    with caplog.at_level(logging.WARNING, logger="bt_envtool.skills.perception.clusters"):
        assert find_object_clusters(bad_frame(depth, points), GRID, STATIC) == []
    assert any("skipped" in r.getMessage() for r in caplog.records)


@pytest.mark.parametrize(
    "make",
    [
        lambda: ClusterConfig(voxel_size=0.0),
        lambda: ClusterConfig(floor_tol=-0.01),
        lambda: ClusterConfig(layer_fraction=1.5),
    ],
)
def test_invalid_config_is_refused(make: Callable[[], object]) -> None:
    with pytest.raises(ValueError):
        make()
