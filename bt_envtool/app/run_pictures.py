"""Pictures of a run (pure numpy / OpenCV / Pillow):

* ``detection.png``: the head frame in which the first obstruction was reported, with its
  polygon projected through the frame's intrinsics and pose (the paper's Fig. 4a);
* ``plan.png``: the costmap layers from above with the relaxed plan, its violating part in
  red (Fig. 4b): the first plan that crossed an obstruction, else the last plan;
* ``run.png``: the base's trajectory from above and the perceived candidate objects'
  positions over time;
* ``run.gif`` (``--video``): third-person frames.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray
from PIL import Image

from bt_envtool.app.report import DetectionSnapshot, PlanSnapshot, RunRecorder
from bt_envtool.skills.map.costmap import LayeredCostmap
from bt_envtool.skills.map.grid import GridSpec

RGBImage = NDArray[np.uint8]
CELL_PX = 4  # pixels per costmap cell in the top-down pictures

_COLOURS = {
    "unscanned": (200, 200, 200),
    "scanned": (250, 250, 246),
    "static": (40, 40, 40),
    "obstacle": (150, 90, 60),
    "obstruction": (250, 170, 60),
    "traversable": (120, 200, 120),
    "plan": (40, 90, 220),
    "violation": (230, 30, 30),
    "trajectory": (30, 110, 230),
    "start": (40, 170, 40),
    "goal": (200, 40, 160),
}


def detection_picture(snapshot: DetectionSnapshot) -> RGBImage:
    """The frame with the reported polygon (on the floor, z = 0) drawn in green."""
    image = np.ascontiguousarray(snapshot.frame.rgb.copy())
    polygon = np.asarray(snapshot.obstruction.polygon, dtype=float)
    outline = []
    for a, b in zip(polygon, np.roll(polygon, -1, axis=0), strict=True):
        t = np.linspace(0.0, 1.0, 40, endpoint=False)[:, None]
        outline.append(a + t * (b - a))
    pts = np.vstack(outline)
    uv, _, ahead = snapshot.frame.project(np.column_stack([pts, np.zeros(len(pts))]))
    closed = np.vstack([uv, uv[:1]])
    ok = np.append(ahead, ahead[0])
    for i in range(len(closed) - 1):
        if ok[i] and ok[i + 1]:
            p0 = (round(float(closed[i, 0])), round(float(closed[i, 1])))
            p1 = (round(float(closed[i + 1, 0])), round(float(closed[i + 1, 1])))
            cv2.line(image, p0, p1, (40, 230, 40), 3, cv2.LINE_AA)
    label = f"{snapshot.obstruction.kind} {snapshot.obstruction.report_id} at t={snapshot.stamp:.1f} s"
    cv2.putText(image, label, (10, 25), cv2.FONT_HERSHEY_SIMPLEX, 0.7, (40, 230, 40), 2, cv2.LINE_AA)
    return image


def costmap_picture(costmap: LayeredCostmap) -> RGBImage:
    """The layers from above, north up, ``CELL_PX`` pixels per cell."""
    h, w = costmap.grid.shape
    img = np.empty((h, w, 3), dtype=np.uint8)
    img[:] = _COLOURS["unscanned"]
    img[costmap.scanned] = _COLOURS["scanned"]
    img[costmap.obstructions > 0] = _COLOURS["obstruction"]
    img[costmap.traversable & (costmap.obstructions > 0)] = _COLOURS["traversable"]
    img[costmap.obstacles] = _COLOURS["obstacle"]
    img[costmap.static] = _COLOURS["static"]
    img = np.repeat(np.repeat(img, CELL_PX, axis=0), CELL_PX, axis=1)
    return np.ascontiguousarray(img[::-1])


def to_pixel(grid: GridSpec, x: float, y: float) -> tuple[int, int]:
    """Pixel (column, row) of a world point in a :func:`costmap_picture`."""
    col = (x - grid.origin_x) / grid.resolution * CELL_PX
    row = grid.height * CELL_PX - (y - grid.origin_y) / grid.resolution * CELL_PX
    return round(col), round(row)


def _polyline(
    img: RGBImage, grid: GridSpec, xy: Sequence[tuple[float, float]], colour: tuple[int, int, int], thickness: int
) -> None:
    if len(xy) < 2:
        return
    pts = np.array([to_pixel(grid, x, y) for x, y in xy], dtype=np.int32)
    cv2.polylines(img, [pts], False, colour, thickness, cv2.LINE_AA)


def plan_picture(snapshot: PlanSnapshot, goal: tuple[float, float]) -> RGBImage:
    """Costmap layers with the plan in blue and every violating stretch in red."""
    img = costmap_picture(snapshot.costmap)
    grid = snapshot.costmap.grid
    xy = [(p.x, p.y) for p in snapshot.plan.poses]
    _polyline(img, grid, xy, _COLOURS["plan"], 3)
    for v in snapshot.plan.violations:
        lo, hi = max(v.entry_index - 1, 0), min(v.exit_index + 2, len(xy))
        _polyline(img, grid, xy[lo:hi], _COLOURS["violation"], 5)
    cv2.circle(img, to_pixel(grid, *xy[0]), 7, _COLOURS["start"], -1, cv2.LINE_AA)
    cv2.circle(img, to_pixel(grid, *goal), 7, _COLOURS["goal"], -1, cv2.LINE_AA)
    what = "sound" if snapshot.plan.is_sound else "crosses " + ", ".join(map(str, snapshot.plan.obstruction_ids))
    cv2.putText(
        img,
        f"relaxed plan at t={snapshot.stamp:.1f} s: {what}",
        (8, 22),
        cv2.FONT_HERSHEY_SIMPLEX,
        0.6,
        (0, 0, 0),
        2,
        cv2.LINE_AA,
    )
    return img


def run_picture(
    recorder: RunRecorder, costmap: LayeredCostmap, goal: tuple[float, float], used_candidate: int | None
) -> RGBImage:
    """The final costmap, the base's trajectory (blue), candidate positions over time
    (dots, darker = later; the used object's in magenta), start and goal."""
    img = costmap_picture(costmap)
    grid = costmap.grid
    if recorder.candidate_track:
        t_end = max(t for t, *_ in recorder.candidate_track) or 1.0
        for t, cid, x, y in recorder.candidate_track:
            shade = int(200 - 150 * t / t_end)
            colour = (200, 40, 200) if cid == used_candidate else (shade, shade, 60)
            cv2.circle(img, to_pixel(grid, x, y), 3, colour, -1, cv2.LINE_AA)
    xy = [(x, y) for _, x, y, _ in recorder.trajectory]
    _polyline(img, grid, xy, _COLOURS["trajectory"], 2)
    if xy:
        cv2.circle(img, to_pixel(grid, *xy[0]), 7, _COLOURS["start"], -1, cv2.LINE_AA)
    cv2.circle(img, to_pixel(grid, *goal), 7, _COLOURS["goal"], -1, cv2.LINE_AA)
    return img


def save_png(path: Path, image: RGBImage) -> None:
    Image.fromarray(np.ascontiguousarray(image)).save(path)


def save_gif(path: Path, frames: Sequence[RGBImage], frame_ms: int = 100, max_width: int = 480) -> None:
    """An animated GIF of ``frames``, scaled down to ``max_width`` pixels."""
    images = []
    for f in frames:
        img = Image.fromarray(np.ascontiguousarray(f))
        if img.width > max_width:
            img = img.resize((max_width, round(img.height * max_width / img.width)))
        images.append(img.convert("P", palette=Image.Palette.ADAPTIVE, colors=128))
    images[0].save(path, save_all=True, append_images=images[1:], duration=frame_ms, loop=0, optimize=True)


def write_pictures(
    out_dir: Path,
    recorder: RunRecorder,
    final_costmap: LayeredCostmap,
    goal: tuple[float, float],
    used_candidate: int | None,
) -> dict[str, str]:
    """Write the pictures there is material for; returns name -> file name."""
    out_dir.mkdir(parents=True, exist_ok=True)
    written: dict[str, str] = {}
    if recorder.first_detection is not None:
        save_png(out_dir / "detection.png", detection_picture(recorder.first_detection))
        written["detection"] = "detection.png"
    plan = recorder.first_blocked_plan or recorder.last_plan
    if plan is not None:
        save_png(out_dir / "plan.png", plan_picture(plan, goal))
        written["plan"] = "plan.png"
    save_png(out_dir / "run.png", run_picture(recorder, final_costmap, goal, used_candidate))
    written["run"] = "run.png"
    if recorder.video_frames:
        save_gif(out_dir / "run.gif", recorder.video_frames)
        written["video"] = "run.gif"
    return written
