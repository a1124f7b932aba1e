"""The run video's frames and files (synthetic views; the whole-run video is checked in
tests/e2e/test_run_outputs.py)."""

from __future__ import annotations

from pathlib import Path

import imageio.v2 as imageio
import numpy as np
import pytest
from PIL import Image

from bt_envtool.app.video import BANNER, PANEL_HEIGHT, RunVideo, compose_frame


def _views(i: int) -> tuple[np.ndarray, np.ndarray]:
    third = np.full((640, 960, 3), (40 + 10 * i) % 255, dtype=np.uint8)
    head = np.zeros((480, 640, 3), dtype=np.uint8)
    head[:, : 20 * (i + 1)] = (200, 30, 30)
    return third, head


def test_a_frame_puts_both_views_side_by_side_with_a_caption() -> None:
    third, head = _views(0)
    frame = compose_frame(third, head, 12.3, "FollowPath: 6.2 m to go")
    assert frame.shape == (PANEL_HEIGHT + BANNER, 720 + 640, 3)
    assert frame[PANEL_HEIGHT:, :400].max() == 255  # white caption text on the dark strip
    assert tuple(frame[300, 720 + 5]) == (200, 30, 30)  # the head view is the right panel
    before_head = compose_frame(third, None, 0.0, "-")
    assert before_head[100:PANEL_HEIGHT, 720:].max() == 0  # black until the first head frame


def test_the_mp4_has_one_frame_per_period_at_the_composed_size(tmp_path: Path) -> None:
    video = RunVideo(tmp_path, "mp4", period_s=0.5)
    stamps = np.arange(0.05, 6.0, 0.05)
    for i, t in enumerate(s for s in stamps if video.due(s)):
        video.add(float(t), *_views(i), leaf=f"leaf {i}")
    assert video.close() == "run.mp4"
    reader = imageio.get_reader(tmp_path / "run.mp4", format="FFMPEG")
    frames = [f for f in reader]
    assert len(frames) == video.frames == 12  # 0.05, 0.55, ..., 5.55 s
    assert frames[0].shape == (PANEL_HEIGHT + BANNER, 1360, 3)
    assert reader.get_meta_data()["fps"] == pytest.approx(10.0)


def test_the_gif_keeps_small_frames(tmp_path: Path) -> None:
    video = RunVideo(tmp_path, "gif")
    for i in range(3):
        video.add(0.5 * i, *_views(i), leaf="x")
    assert video.close() == "run.gif"
    with Image.open(tmp_path / "run.gif") as gif:
        assert gif.n_frames == 3 and gif.width == 640


def test_no_frame_no_file(tmp_path: Path) -> None:
    assert RunVideo(tmp_path, "mp4").close() is None
    assert not (tmp_path / "run.mp4").exists()
