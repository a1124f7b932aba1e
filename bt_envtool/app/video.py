"""The run's video (``--video``): the third-person view and the head camera side by side,
with the simulated time and the running leaf written on every frame.

``run.mp4`` (H.264 through imageio-ffmpeg, whose wheel ships the ffmpeg binary) is
streamed to disk frame by frame; ``run.gif`` (``--video gif``) keeps smaller frames in
memory and is written at the end. One frame every :data:`VIDEO_PERIOD_S` of simulated time,
played at :data:`VIDEO_FPS` frames a second (5x faster than simulated time).
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Literal

import cv2
import numpy as np
from numpy.typing import NDArray
from PIL import Image

_log = logging.getLogger(__name__)

VideoFormat = Literal["mp4", "gif"]
VIDEO_FORMATS: tuple[VideoFormat, ...] = ("mp4", "gif")
VIDEO_PERIOD_S = 0.5  # simulated time between frames [s]
VIDEO_FPS = 10
PANEL_HEIGHT = 480  # [px]; both views are scaled to it
BANNER = 32  # [px] caption strip under the views
GIF_WIDTH = 640  # [px]
RGBImage = NDArray[np.uint8]


def _fit_height(image: RGBImage, height: int) -> RGBImage:
    h, w = image.shape[:2]
    width = round(w * height / h)
    width += width % 2  # H.264 wants even sizes
    return np.asarray(cv2.resize(image, (width, height), interpolation=cv2.INTER_AREA), dtype=np.uint8)


def _label(panel: RGBImage, text: str) -> None:
    """White text on a dark box in the panel's top-left corner (readable after H.264)."""
    (w, h), _ = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, 0.6, 1)
    cv2.rectangle(panel, (4, 4), (16 + w, 14 + h), (0, 0, 0), -1)
    cv2.putText(panel, text, (10, 9 + h), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (255, 255, 255), 1, cv2.LINE_AA)


def compose_frame(
    third_person: RGBImage, head: RGBImage | None, stamp: float, leaf: str, head_size: tuple[int, int] = (640, 480)
) -> RGBImage:
    """One video frame: the two views side by side (``head`` None: a black panel of
    ``head_size`` (width, height) [px] until the first head frame) and a caption strip with
    the simulated time [s] and the running leaf."""
    left = _fit_height(third_person, PANEL_HEIGHT)
    right = _fit_height(head if head is not None else np.zeros((head_size[1], head_size[0], 3), np.uint8), PANEL_HEIGHT)
    _label(left, "third-person view")
    _label(right, "head camera")
    frame = np.zeros((PANEL_HEIGHT + BANNER, left.shape[1] + right.shape[1], 3), dtype=np.uint8)
    frame[:PANEL_HEIGHT, : left.shape[1]] = left
    frame[:PANEL_HEIGHT, left.shape[1] :] = right
    caption = f"t = {stamp:6.1f} s   {leaf}"
    max_chars = frame.shape[1] // 10
    if len(caption) > max_chars:
        caption = caption[: max_chars - 3] + "..."
    cv2.putText(
        frame, caption, (10, PANEL_HEIGHT + 23), cv2.FONT_HERSHEY_SIMPLEX, 0.65, (255, 255, 255), 1, cv2.LINE_AA
    )
    return frame


def save_gif(path: Path, frames: Sequence[RGBImage], frame_ms: int = 1000 // VIDEO_FPS) -> None:
    """An animated GIF of ``frames`` (already small)."""
    images = [
        Image.fromarray(np.ascontiguousarray(f)).convert("P", palette=Image.Palette.ADAPTIVE, colors=128)
        for f in frames
    ]
    images[0].save(path, save_all=True, append_images=images[1:], duration=frame_ms, loop=0, optimize=True)


class RunVideo:
    """Collects the run's frames: :meth:`due` says whether a frame is wanted at a simulated
    time, :meth:`add` takes one, :meth:`close` finishes the file and returns its name."""

    def __init__(self, out_dir: Path, fmt: VideoFormat, period_s: float = VIDEO_PERIOD_S) -> None:
        if fmt not in VIDEO_FORMATS:
            raise ValueError(f"video format must be one of {VIDEO_FORMATS}, got {fmt!r}")
        self.fmt, self.period_s = fmt, period_s
        self.path = out_dir / f"run.{fmt}"
        self.frames = 0
        self._next = 0.0
        self._gif: list[RGBImage] = []
        self._writer: Any = None
        out_dir.mkdir(parents=True, exist_ok=True)

    def due(self, stamp: float) -> bool:
        return stamp >= self._next - 1e-9

    def add(self, stamp: float, third_person: RGBImage, head: RGBImage | None, leaf: str) -> None:
        frame = compose_frame(third_person, head, stamp, leaf)
        self._next = stamp + self.period_s
        self.frames += 1
        if self.fmt == "gif":
            h, w = frame.shape[:2]
            self._gif.append(
                np.asarray(cv2.resize(frame, (GIF_WIDTH, round(h * GIF_WIDTH / w)), interpolation=cv2.INTER_AREA))
            )
            return
        if self._writer is None:
            import imageio.v2 as imageio  # only runs that write a video load ffmpeg

            self._writer = imageio.get_writer(
                self.path,
                format="FFMPEG",
                mode="I",
                fps=VIDEO_FPS,
                codec="libx264",
                quality=7,
                pixelformat="yuv420p",
                macro_block_size=16,
                ffmpeg_log_level="error",
                # one encoder thread: on a small machine a wall-clock-budgeted planner shares the cores
                output_params=["-threads", "1"],
            )
        self._writer.append_data(frame)

    def close(self) -> str | None:
        """Finish the file; its name (``run.mp4``) or None when no frame was taken."""
        if self.fmt == "gif":
            if not self._gif:
                return None
            save_gif(self.path, self._gif)
            self._gif = []
            return self.path.name
        if self._writer is None:
            return None
        self._writer.close()
        self._writer = None
        return self.path.name
