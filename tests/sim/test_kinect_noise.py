"""The Kinect noise model on synthetic depth images (numpy only, no renderer): the noise
has the published size, depth comes in 1/8-px disparity steps, returns go missing where a
Kinect has none, edges jitter by about a pixel, and the same seed gives the same frames."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bt_envtool.robot import CameraIntrinsics
from sim_sapien.kinect_noise import (
    KinectNoiseModel,
    KinectSensor,
    corrupt_depth,
    grazing_mask,
    world_points,
)

K = CameraIntrinsics(640, 480, 589.4, 589.4, 320.0, 240.0, 0.1, 6.0)
MODEL = KinectNoiseModel()


def _wall(z: float) -> np.ndarray:
    return np.full((K.height, K.width), z, dtype=np.float32)


def _tilted_plane(grazing_deg: float, distance: float = 2.0) -> np.ndarray:
    """Depth of a plane through (0, 0, distance) that the central ray meets at ``grazing_deg``
    (tilted about the camera's x axis)."""
    a = math.radians(grazing_deg)
    normal = np.array([0.0, math.cos(a), -math.sin(a)])  # ray (0, 0, 1): angle to the plane = a
    v = (np.arange(K.height) + 0.5 - K.cy) / K.fy
    u = (np.arange(K.width) + 0.5 - K.cx) / K.fx
    rays = np.stack(np.broadcast_arrays(u[None, :], v[:, None], np.ones((1, 1))), axis=-1)
    with np.errstate(divide="ignore"):
        z = normal @ np.array([0.0, 0.0, distance]) / (rays @ normal)
    return np.where((z > 0) & (z < 20), z, 0.0).astype(np.float32)


@pytest.mark.parametrize("z", [1.0, 2.0, 3.0, 4.0])
def test_axial_noise_has_the_published_size_and_no_bias(z: float) -> None:
    measured = corrupt_depth(_wall(z), K, np.random.default_rng(1), MODEL)
    error = measured[measured > 0] - z
    sigma = 0.0012 + 0.0019 * (z - 0.4) ** 2  # Nguyen et al. 2012
    step = z * z / (580.0 * 0.075) / 8.0  # one 1/8-px disparity step [m]
    assert abs(float(error.mean())) < 0.1 * sigma + 0.05 * step
    assert 0.9 * sigma <= float(error.std()) <= 1.1 * math.sqrt(sigma**2 + step**2 / 12)


def test_depth_comes_in_eighth_pixel_disparity_steps() -> None:
    measured = corrupt_depth(_wall(2.5), K, np.random.default_rng(2), MODEL)
    disparity = 580.0 * 0.075 / measured[measured > 0]
    eighths = disparity * 8.0
    assert np.allclose(eighths, np.round(eighths), atol=1e-3)
    assert len(np.unique(np.round(eighths))) >= 3  # noise spreads it over several steps


def test_no_depth_out_of_range() -> None:
    near = corrupt_depth(_wall(0.3), K, np.random.default_rng(3), MODEL)
    far = corrupt_depth(_wall(7.0), K, np.random.default_rng(3), MODEL)
    assert not near.any() and not far.any()
    assert (corrupt_depth(_wall(5.0), K, np.random.default_rng(3), MODEL) > 0).mean() > 0.99


def test_no_depth_at_grazing_angles() -> None:
    shallow, steep = _tilted_plane(5.0), _tilted_plane(20.0)
    centre = (slice(200, 280), slice(280, 360))
    assert grazing_mask(shallow, K, 10.0)[centre].all()
    assert not grazing_mask(steep, K, 10.0)[centre].any()
    assert not corrupt_depth(shallow, K, np.random.default_rng(4), MODEL)[centre].any()
    assert (corrupt_depth(steep, K, np.random.default_rng(4), MODEL)[centre] > 0).all()
    # A depth edge is not a grazing surface: both sides keep their returns.
    step = _wall(2.0)
    step[:, 320:] = 3.0
    assert not grazing_mask(step, K, 10.0).any()


def test_pixels_on_a_depth_edge_move_by_about_one_pixel() -> None:
    step = _wall(2.0)
    step[:, 320:] = 3.0  # a vertical edge between columns 319 and 320
    measured = corrupt_depth(step, K, np.random.default_rng(5), MODEL)
    far_side = np.abs(measured - 3.0) < 0.2
    crossed_left = far_side[:, 317:320].mean()  # near-side pixels that took the far depth
    assert 0.05 < crossed_left < 0.5
    assert not far_side[:, :317].any() and not (np.abs(measured[:, 323:] - 2.0) < 0.2).any()


def test_the_same_seed_gives_the_same_frames_and_another_seed_others() -> None:
    depth = _tilted_plane(30.0)
    rgb = np.full((K.height, K.width, 3), 120, dtype=np.uint8)
    a, b, c = KinectSensor(7), KinectSensor(7), KinectSensor(8)
    for _ in range(2):
        (da, ra), (db, rb), (dc, _) = (s.corrupt(depth, rgb, K) for s in (a, b, c))
        assert np.array_equal(da, db) and np.array_equal(ra, rb)
        assert not np.array_equal(da, dc)
    a.reset()
    assert np.array_equal(a.corrupt(depth, rgb, K)[0], KinectSensor(7).corrupt(depth, rgb, K)[0])


def test_rgb_noise_is_mild_and_unbiased() -> None:
    rgb = np.full((K.height, K.width, 3), 120, dtype=np.uint8)
    _, noisy = KinectSensor(9).corrupt(_wall(2.0), rgb, K)
    diff = noisy.astype(float) - 120.0
    assert abs(diff.mean()) < 0.1 and 1.5 < diff.std() < 2.5


def test_world_points_follow_the_noisy_depth_and_are_nan_without_it() -> None:
    depth = _wall(2.0)
    depth[0, 0] = 0.0
    pose = np.eye(4)
    pose[:3, 3] = [1.0, 2.0, 3.0]
    pts = world_points(depth, K, pose)
    assert np.isnan(pts[0, 0]).all()
    assert pts[240, 320].tolist() == pytest.approx([1.0 + 0.5 / K.fx * 2.0, 2.0 + 0.5 / K.fy * 2.0, 5.0], abs=1e-5)
