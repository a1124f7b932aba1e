"""Pictures of the ``scene`` job: PNG writing and depth visualisation (pure numpy / Pillow /
OpenCV). A run's pictures are :mod:`bt_envtool.app.run_pictures`."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray
from PIL import Image


def save_rgb(path: Path, rgb: NDArray[np.uint8]) -> None:
    Image.fromarray(np.ascontiguousarray(rgb)).save(path)


def save_depth_mm(path: Path, depth_m: NDArray[np.float32]) -> None:
    """A 16-bit PNG of depth in millimetres (0 = no return), the Kinect/TUM convention."""
    mm = np.clip(np.nan_to_num(depth_m, nan=0.0) * 1000.0 + 0.5, 0, 65535).astype(np.uint16)
    Image.fromarray(mm).save(path)


def colorize_depth(depth_m: NDArray[np.float32], max_range: float | None = None) -> NDArray[np.uint8]:
    """A false-colour RGB picture of depth (near = warm, far = cool, no return = black)."""
    valid = np.isfinite(depth_m) & (depth_m > 0)
    if not valid.any():
        return np.zeros((*depth_m.shape, 3), dtype=np.uint8)
    top = max_range if max_range is not None else float(np.percentile(depth_m[valid], 99.5))
    scaled = np.zeros(depth_m.shape, dtype=np.uint8)
    scaled[valid] = np.clip(255.0 * (1.0 - depth_m[valid] / max(top, 1e-6)), 0, 255).astype(np.uint8)
    bgr = cv2.applyColorMap(scaled, cv2.COLORMAP_TURBO)
    rgb = cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
    rgb[~valid] = 0
    return np.asarray(rgb, dtype=np.uint8)
