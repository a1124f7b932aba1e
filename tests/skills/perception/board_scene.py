"""The scene and frames shared by the cluster, evaluation and fusion tests: a 1.0 x 0.8 x
0.03 m board on a 0.45 m pedestal and a 0.35 m crate on the floor in a 12 x 8 m walled
room, seen by the head camera; and frames no skill can use."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest

from bt_envtool.geometry import Pose2D, wrap_angle
from bt_envtool.robot import CameraFrame
from bt_envtool.skills.map.grid import GridSpec
from bt_envtool.skills.perception.observations import ObjectCluster
from tests.skills.synthetic_frames import KINECT, Box, Scene, board_on_pedestal, head_view, room_walls, static_grid

GRID = GridSpec.covering(12.0, 8.0, 0.05)
WALLS = room_walls(12.0, 8.0)
STATIC = static_grid(GRID, WALLS)
BOARD_CENTER, BOARD_YAW = (6.0, 4.0), 0.4
CRATE = Box((8.5, 5.5, 0.175), (0.35, 0.35, 0.35))
SCENE = Scene(boxes=[*board_on_pedestal(BOARD_CENTER, BOARD_YAW), CRATE, *WALLS])


@dataclass(frozen=True)
class Query:
    """Stands in for ``affordance.AffordanceQuery`` (same fields)."""

    min_length: float = 0.7
    min_width: float = 0.6
    max_thickness: float = 0.1
    max_length: float = 1.5
    max_width: float = 1.0
    max_mass: float = 10.0
    require_flat_top: bool = True


def board_view(
    angle: float, distance: float, target_z: float = 0.45, scene: Scene = SCENE, stamp: float = 0.0
) -> CameraFrame:
    """The head camera ``distance`` [m] from the board centre in direction ``angle`` [rad],
    looking at the board centre at height ``target_z`` [m]."""
    base = (BOARD_CENTER[0] + distance * math.cos(angle), BOARD_CENTER[1] + distance * math.sin(angle))
    return head_view(scene, base, (BOARD_CENTER[0], BOARD_CENTER[1], target_z), stamp=stamp)


def near(clusters: list[ObjectCluster], xy: tuple[float, float], radius: float = 0.6) -> list[ObjectCluster]:
    """The clusters centred within ``radius`` [m] of ``xy``."""
    return [c for c in clusters if math.dist(c.center_xy, xy) < radius]


def yaw_error(a: float, b: float) -> float:
    """Difference of two axis directions [rad], modulo pi."""
    return abs(wrap_angle(2.0 * (a - b)) / 2.0)


# Frames no skill can use: no valid point, no depth return, no pixels.
BAD_FRAMES = pytest.mark.parametrize(
    ("depth", "points"),
    [
        (np.ones((480, 640), np.float32), np.full((480, 640, 3), np.nan, np.float32)),
        (np.zeros((480, 640), np.float32), np.zeros((480, 640, 3), np.float32)),
        (np.zeros((0, 0), np.float32), np.zeros((0, 0, 3), np.float32)),
    ],
    ids=["all-nan", "zero-depth", "empty"],
)


def bad_frame(depth: np.ndarray, points: np.ndarray) -> CameraFrame:
    """A frame with these depth and points images and a black RGB image."""
    return CameraFrame(0.0, np.zeros((*depth.shape, 3), np.uint8), depth, points, KINECT, np.eye(4), Pose2D(0, 0))
