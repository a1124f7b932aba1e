"""Cleaning a Kinect-noisy depth frame: the floor comes out flatter, a hole is still found
within 3 cm of its edges, and frames without depth pass through unchanged."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from bt_envtool.robot import CameraFrame
from bt_envtool.skills.perception.depth_filter import DepthFilterConfig, filter_depth, filter_depth_frame
from bt_envtool.skills.perception.obstruction_detection import detect_obstructions
from sim_sapien.kinect_noise import KinectSensor, world_points
from tests.skills.synthetic_frames import Pit, Scene, head_view, polygon_edge_error, room_walls

HOLE = Pit(center=(4.25, 6.0), size=(0.5, 1.6))  # x in [4.0, 4.5], y in [5.2, 6.8]


def _kinect(frame: CameraFrame, seed: int) -> CameraFrame:
    """The frame as a Kinect would have measured it (what the simulator's camera does)."""
    depth, rgb = KinectSensor(seed).corrupt(np.asarray(frame.depth), np.asarray(frame.rgb), frame.intrinsics)
    points = world_points(depth, frame.intrinsics, np.asarray(frame.camera_to_world))
    return dataclasses.replace(frame, depth=depth, rgb=rgb, points_world=points)


def _floor_height_spread(frame: CameraFrame, exact: CameraFrame) -> float:
    """99.9th percentile of |z| [m] over the pixels the exact frame shows on the floor, 2-4 m away."""
    floor = (np.abs(exact.points_world[..., 2]) < 1e-6) & (exact.depth > 2.0) & (exact.depth < 4.0)
    z = frame.points_world[..., 2][floor]
    return float(np.nanpercentile(np.abs(z), 99.9))


def test_filtering_flattens_a_noisy_floor_threefold() -> None:
    exact = head_view(Scene(boxes=room_walls(12.0, 8.0)), (1.0, 4.0), (4.0, 4.0, 0.0))
    noisy = _kinect(exact, seed=1)
    cleaned = filter_depth_frame(noisy)
    assert _floor_height_spread(noisy, exact) > 0.012  # the noise is real
    assert _floor_height_spread(cleaned, exact) < _floor_height_spread(noisy, exact) / 3
    assert (cleaned.depth > 0).mean() > 0.95 * (noisy.depth > 0).mean()


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_a_hole_in_a_noisy_cleaned_frame_is_found_within_3cm(seed: int) -> None:
    exact = head_view(Scene(pits=[HOLE], boxes=room_walls(12.0, 8.0)), (2.0, 6.0), (4.25, 6.0, 0.0))
    found = detect_obstructions(filter_depth_frame(_kinect(exact, seed)))
    assert [o.kind for o in found] == ["hole"]
    assert polygon_edge_error(found[0].polygon, HOLE.corners()) <= 0.03


def test_frames_without_depth_pass_unchanged_and_lone_returns_are_dropped() -> None:
    exact = head_view(Scene(boxes=room_walls(12.0, 8.0)), (1.0, 4.0), (4.0, 4.0, 0.0))
    empty = dataclasses.replace(exact, depth=np.zeros_like(exact.depth))
    assert filter_depth_frame(empty) is empty
    lone = np.zeros((20, 20), dtype=np.float32)
    lone[10, 10] = 2.0
    lone[:3, :] = 3.0
    out = filter_depth(lone, DepthFilterConfig())
    assert out[10, 10] == 0.0 and np.allclose(out[:2, 1:-1], 3.0, atol=1e-4)
