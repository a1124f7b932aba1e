"""Cleaning a depth frame before perception reads it (what ``depth_image_proc`` and a PCL
filter chain do in front of a real Kinect).

A structured-light camera measures disparity, and its noise is about the same in
disparity at every range (Nguyen et al. 2012's axial sigma grows with z^2, as a constant
disparity error does), quantised in 1/8 px. So the frame is filtered in inverse depth:

1. a 3x3 median removes isolated flying pixels (the lateral noise at depth edges);
2. a bilateral filter averages each pixel with its neighbours of nearly the same inverse
   depth (``sigma_inverse_depth`` [1/m]), so surfaces are smoothed (random noise and the
   quantisation steps average out) and depth edges, many sigmas apart, stay sharp. A
   plane's inverse depth is affine in the pixel coordinates, so a symmetric window leaves
   it unbiased;
3. a pixel keeps its depth only if it had one and at least ``min_support`` of its 3x3
   neighbours had one too (a lone return among missing pixels is not trusted).

The world points are recomputed from the filtered depth through the pinhole model.
:func:`filter_depth_frame` is pure; a frame with no depth comes back unchanged.
Units: metres, pixels.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from bt_envtool.robot import CameraFrame


@dataclass(frozen=True)
class DepthFilterConfig:
    """Settings of :func:`filter_depth_frame`.

    Attributes:
        median: apply the 3x3 median first.
        diameter_px: bilateral window diameter [px].
        sigma_inverse_depth: range sigma of the bilateral filter [1/m]: a Kinect's
            disparity noise is ~0.05-0.09 px, i.e. ~0.002 1/m (f b ~ 43.5 px m).
        sigma_space_px: spatial sigma of the bilateral filter [px].
        min_support: neighbours (of 8) with depth a pixel needs to keep its own.
    """

    median: bool = True
    diameter_px: int = 5
    sigma_inverse_depth: float = 0.006
    sigma_space_px: float = 2.0
    min_support: int = 3

    def __post_init__(self) -> None:
        if self.diameter_px < 1 or self.sigma_inverse_depth <= 0 or self.sigma_space_px <= 0:
            raise ValueError(f"bad depth filter settings: {self}")
        if not 0 <= self.min_support <= 8:
            raise ValueError(f"min_support must lie in 0..8, got {self.min_support}")


def filter_depth(depth: NDArray[np.float32], config: DepthFilterConfig | None = None) -> NDArray[np.float32]:
    """The depth image [m] (0 = no return) cleaned as the module docstring says."""
    cfg = config or DepthFilterConfig()
    z = np.ascontiguousarray(depth, dtype=np.float32)
    valid = z > 0
    inverse = np.zeros_like(z)
    np.divide(1.0, z, out=inverse, where=valid)
    if cfg.median:
        inverse = np.asarray(cv2.medianBlur(inverse, 3), dtype=np.float32)
    smooth = np.asarray(
        cv2.bilateralFilter(inverse, cfg.diameter_px, cfg.sigma_inverse_depth, cfg.sigma_space_px), dtype=np.float32
    )
    support = cv2.filter2D(valid.astype(np.float32), -1, np.ones((3, 3), np.float32), borderType=cv2.BORDER_CONSTANT)
    keep = valid & (smooth > 0) & (support - 1.0 >= cfg.min_support - 0.5)
    out = np.zeros_like(z)
    np.divide(1.0, smooth, out=out, where=keep)
    return out


def _world_points(frame: CameraFrame, depth: NDArray[np.float32]) -> NDArray[np.float32]:
    """(H, W, 3) world points [m] of ``depth`` seen from the frame's camera (pixel centres
    at +0.5); NaN where there is no depth."""
    k = frame.intrinsics
    h, w = depth.shape
    u = (np.arange(w, dtype=np.float32) + 0.5 - np.float32(k.cx)) / np.float32(k.fx)
    v = (np.arange(h, dtype=np.float32) + 0.5 - np.float32(k.cy)) / np.float32(k.fy)
    cam = np.stack([u[None, :] * depth, v[:, None] * depth, depth], axis=-1)
    pose = np.asarray(frame.camera_to_world, dtype=np.float32)
    pts = cam @ pose[:3, :3].T + pose[:3, 3]
    pts[depth <= 0] = np.nan
    return np.asarray(pts, dtype=np.float32)


def filter_depth_frame(frame: CameraFrame, config: DepthFilterConfig | None = None) -> CameraFrame:
    """The frame with its depth cleaned (:func:`filter_depth`) and its world points
    recomputed from it; a frame without pixels or without depth is returned as is."""
    depth = np.asarray(frame.depth)
    if depth.ndim != 2 or depth.size == 0 or not np.any(depth > 0):
        return frame
    filtered = filter_depth(depth, config)
    return dataclasses.replace(frame, depth=filtered, points_world=_world_points(frame, filtered))


__all__ = ["DepthFilterConfig", "filter_depth", "filter_depth_frame"]
