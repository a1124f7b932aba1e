"""Candidate perception never raises on the clouds a camera can give: random, sparse and
degenerate point sets (empty, one point, collinear, all NaN, all at one height, huge
coordinates, a sparse vertical column) go through what ``UpdateCandidates`` runs
(clustering, fusion, the absence check) and then candidate evaluation, in a seeded loop of
a few hundred cases. Degenerate input gives no candidate, or finite measurements.

The sparse column is the crash of issue 12 (``zero-size array to reduction operation
maximum``): a blob of 80+ points with fewer than 3 in every 1 cm height bin, as a thin
pole or a door frame's edge a pixel wide gives from a few metres away.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

import numpy as np
import pytest

from bt_envtool.geometry import Pose2D
from bt_envtool.robot import CameraFrame
from bt_envtool.skills.perception.candidate_evaluation import evaluate_candidates
from bt_envtool.skills.perception.candidate_fusion import CandidateTracker
from bt_envtool.skills.perception.clusters import find_object_clusters
from tests.skills.perception.board_scene import GRID, STATIC, Query
from tests.skills.synthetic_frames import KINECT, look_at

CAMERA = (6.0, 2.0, 1.3)
Cloud = np.ndarray  # (N, 3) float32 world points [m]
Rng = np.random.Generator


def frame_of(points: Cloud, stamp: float = 0.0) -> CameraFrame:
    """A frame whose pixels hold ``points`` (row-major, NaN / depth 0 in the rest): what the
    skills read of a frame is its points and depths, so any cloud can be posed as one."""
    n = len(points)
    h = 8
    w = max(1, math.ceil(n / h))
    pts = np.full((h * w, 3), np.nan, dtype=np.float32)
    pts[:n] = points
    with np.errstate(invalid="ignore", over="ignore"):
        depth = np.linalg.norm(pts.astype(np.float64) - np.asarray(CAMERA), axis=1)
    depth = np.where(np.isfinite(depth), depth, 0.0).astype(np.float32)
    intrinsics = dataclasses.replace(KINECT, width=w, height=h, cx=w / 2, cy=h / 2)
    return CameraFrame(
        stamp,
        np.zeros((h, w, 3), np.uint8),
        depth.reshape(h, w),
        pts.reshape(h, w, 3),
        intrinsics,
        look_at(CAMERA, (6.0, 4.0, 0.3)),
        Pose2D(CAMERA[0], CAMERA[1], math.pi / 2),
    )


def _centre(rng: Rng) -> np.ndarray:
    return np.array([rng.uniform(1.0, 11.0), rng.uniform(1.0, 7.0)])


def sparse_column(rng: Rng) -> Cloud:
    """80-200 points up a line 0.4-1.5 m tall: under 3 points per 1 cm height bin."""
    n, height = int(rng.integers(80, 200)), rng.uniform(0.4, 1.5)
    xy = _centre(rng) + rng.normal(0.0, 0.003, (n, 2))
    return np.column_stack([xy, np.linspace(0.03, 0.03 + height, n)])


def random_blob(rng: Rng) -> Cloud:
    n = int(rng.integers(0, 3000))
    return np.column_stack([_centre(rng) + rng.normal(0.0, rng.uniform(0.001, 1.0), (n, 2)), rng.uniform(0, 2, n)])


def one_height(rng: Rng) -> Cloud:
    n = int(rng.integers(0, 2000))
    return np.column_stack([_centre(rng) + rng.normal(0.0, 0.3, (n, 2)), np.full(n, rng.uniform(0.02, 1.9))])


def collinear(rng: Rng) -> Cloud:
    n = int(rng.integers(0, 2000))
    direction = rng.normal(size=2)
    direction /= np.linalg.norm(direction)
    z = np.full(n, 0.5) if rng.random() < 0.5 else rng.uniform(0.02, 1.0, n)
    return np.column_stack([_centre(rng) + rng.uniform(-1.0, 1.0, n)[:, None] * direction, z])


def one_point(rng: Rng) -> Cloud:
    n = int(rng.integers(1, 500))
    return np.repeat(np.array([[*_centre(rng), rng.uniform(0.02, 1.9)]]), n, axis=0)


def partly_nan(rng: Rng) -> Cloud:
    cloud = random_blob(rng)
    cloud[rng.random(cloud.shape) < 0.3] = np.nan
    return cloud


def all_nan(rng: Rng) -> Cloud:
    return np.full((int(rng.integers(1, 500)), 3), np.nan)


def huge(rng: Rng) -> Cloud:
    n = int(rng.integers(1, 2000))
    cloud = rng.normal(0.0, 1e6, (n, 3))
    cloud[: n // 2, 2] = np.abs(cloud[: n // 2, 2]) % 1.9  # some at plausible heights
    if rng.random() < 0.3:
        cloud[rng.random(n) < 0.2] = np.inf
    return cloud


def tiny_top_on_a_stalk(rng: Rng) -> Cloud:
    """A top face of 3-5 points (coincident, or on a line) above a thin stalk."""
    centre = _centre(rng)
    m = int(rng.integers(3, 6))
    top = np.repeat(np.array([[*centre, 0.6]]), m, axis=0)
    if rng.random() < 0.5:
        top[:, 0] += np.linspace(0.0, 0.2, m)
    k = int(rng.integers(80, 400))
    stalk = np.column_stack([centre + rng.normal(0.0, 0.01, (k, 2)), rng.uniform(0.3, 0.58, k)])
    return np.vstack([top, stalk])


def layers(rng: Rng) -> Cloud:
    n, k = int(rng.integers(0, 3000)), int(rng.integers(1, 6))
    z = rng.choice(rng.uniform(0.02, 1.5, k), n) + rng.normal(0.0, 0.002, n)
    return np.column_stack([_centre(rng) + rng.uniform(-0.3, 0.3, (n, 2)), z])


KINDS: dict[str, Callable[[Rng], Cloud]] = {
    f.__name__: f
    for f in (
        sparse_column,
        random_blob,
        one_height,
        collinear,
        one_point,
        partly_nan,
        all_nan,
        huge,
        tiny_top_on_a_stalk,
        layers,
    )
}
CASES = 30  # per kind: 300 clouds, each fused over three views


def test_a_sparse_vertical_column_is_no_candidate() -> None:
    rng = np.random.default_rng(7)
    cloud = sparse_column(rng)
    assert len(cloud) >= 80
    assert find_object_clusters(frame_of(cloud.astype(np.float32)), GRID, STATIC) == []


def test_nothing_at_all_is_no_candidate() -> None:
    assert find_object_clusters(frame_of(np.zeros((0, 3), np.float32)), GRID, STATIC) == []


@pytest.mark.parametrize("kind", sorted(KINDS))
def test_candidate_perception_never_raises_on_degenerate_clouds(kind: str) -> None:
    rng = np.random.default_rng(sorted(KINDS).index(kind))
    for _ in range(CASES):
        tracker = CandidateTracker()
        for view in range(3):
            frame = frame_of(KINDS[kind](rng).astype(np.float32), stamp=float(view))
            clusters = find_object_clusters(frame, GRID, STATIC)
            tracker.update(clusters)
            tracker.check_absence(frame)
        candidates = tracker.candidates(include_missing=True)
        for c in candidates:
            values = (*c.center_xy, c.yaw, c.length, c.width, c.thickness, c.top_height, c.flatness_rms)
            assert all(math.isfinite(v) for v in values), c
            assert c.length >= c.width >= 0.0 and c.thickness >= 0.0
        evaluation = evaluate_candidates(candidates, Query(), (6.0, 2.0))
        assert len(evaluation.accepted) + len(evaluation.rejected) == len(candidates)
