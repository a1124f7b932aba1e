"""``detection.png``: the head frame in which an obstruction was first reported, with its
outline on the floor projected through the frame's intrinsics and pose, and its measured
length and width (the sides of the smallest rectangle around the reported polygon), drawn
with matplotlib (Agg) in the style of :mod:`bt_envtool.app.map_figures`.

Units: metres on the floor (z = 0), pixels in the image.
"""

from __future__ import annotations

import itertools

import cv2
import matplotlib
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from bt_envtool.app.map_figures import DPI, STYLE
from bt_envtool.app.report import DetectionSnapshot
from bt_envtool.geometry import polygon_area, rectangle_corners
from bt_envtool.robot import CameraFrame

OUTLINE = (0.15, 0.9, 0.15)
LENGTH = (1.0, 0.3, 0.9)
WIDTH = (0.2, 0.8, 1.0)


def obstruction_rectangle(polygon: np.ndarray) -> tuple[float, float, np.ndarray]:
    """The minimum-area rectangle around a floor polygon (M, 2) [m]: its length (the longer
    side), width, and corners (4, 2) with corners[0] -> corners[1] along the length and
    corners[1] -> corners[2] along the width."""
    (cx, cy), (a, b), angle = cv2.minAreaRect(np.asarray(polygon, dtype=np.float32))
    yaw = np.radians(angle) if a >= b else np.radians(angle + 90.0)
    length, width = max(a, b), min(a, b)
    corners = rectangle_corners((float(cx), float(cy)), (length, width), float(yaw))
    return float(length), float(width), corners


def _floor_polyline(frame: CameraFrame, xy: np.ndarray, closed: bool, samples: int = 40) -> list[np.ndarray]:
    """Image pieces (K, 2) [px] of a floor polyline, split where it passes behind the camera."""
    pts = np.vstack([xy, xy[:1]]) if closed else xy
    dense = [a + t * (b - a) for a, b in itertools.pairwise(pts) for t in np.linspace(0, 1, samples)]
    world = np.column_stack([np.asarray(dense), np.zeros(len(dense))])
    uv, _, ahead = frame.project(world)
    pieces, current = [], []
    for p, ok in zip(uv, ahead, strict=True):
        if ok:
            current.append(p)
        elif current:
            pieces.append(np.asarray(current))
            current = []
    if current:
        pieces.append(np.asarray(current))
    return pieces


def _side(
    ax: object, frame: CameraFrame, a: np.ndarray, b: np.ndarray, colour: tuple[float, float, float], text: str
) -> None:
    for piece in _floor_polyline(frame, np.array([a, b]), closed=False):
        ax.plot(piece[:, 0], piece[:, 1], "--", color=colour, linewidth=2.0)  # type: ignore[attr-defined]
    uv, _, ahead = frame.project(np.array([[*(0.5 * (a + b)), 0.0]]))
    w, h = frame.intrinsics.width, frame.intrinsics.height
    u, v = float(uv[0, 0]), float(uv[0, 1])
    if ahead[0] and 0 <= u < w and 0 <= v < h:
        ax.text(  # type: ignore[attr-defined]
            u,
            v,
            text,
            color="black",
            fontsize=9,
            ha="center",
            va="center",
            bbox={"boxstyle": "round,pad=0.2", "facecolor": colour, "edgecolor": "none", "alpha": 0.9},
        )


def detection_figure(snapshot: DetectionSnapshot, scenario: str) -> Figure:
    """The frame, the reported outline (green) and the measured length and width (dashed)."""
    frame, track = snapshot.frame, snapshot.obstruction
    polygon = np.asarray(track.polygon, dtype=float)
    length, width, corners = obstruction_rectangle(polygon)
    w, h = frame.intrinsics.width, frame.intrinsics.height
    name = f"{track.kind} {track.report_id}"
    with matplotlib.rc_context(STYLE):
        fig = Figure(figsize=(w / DPI + 0.4, h / DPI + 1.5), dpi=DPI)
        FigureCanvasAgg(fig)
        ax = fig.add_axes((0.03, 0.2, 0.94, 0.8 * h / (h + 150)))
        ax.imshow(frame.rgb, interpolation="nearest")
        for piece in _floor_polyline(frame, polygon, closed=True):
            ax.plot(piece[:, 0], piece[:, 1], "-", color=OUTLINE, linewidth=2.5)
        _side(ax, frame, corners[0], corners[1], LENGTH, f"{length:.2f} m")
        _side(ax, frame, corners[1], corners[2], WIDTH, f"{width:.2f} m")
        ax.set_xlim(0, w)
        ax.set_ylim(h, 0)
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_title(
            f"{scenario}: head camera at t = {snapshot.stamp:.1f} s, {name} first reported\n"
            f"measured {length:.2f} m x {width:.2f} m, area {abs(polygon_area(polygon)):.2f} m²",
            loc="left",
        )
        handles = [
            Line2D([], [], color=OUTLINE, linewidth=2.5),
            Line2D([], [], color=LENGTH, linewidth=2.0, linestyle="--"),
            Line2D([], [], color=WIDTH, linewidth=2.0, linestyle="--"),
        ]
        labels = [
            f"outline of {name} (reported polygon on the floor)",
            f"measured length {length:.2f} m",
            f"measured width {width:.2f} m",
        ]
        ax.legend(handles, labels, loc="upper left", bbox_to_anchor=(0.0, -0.01), ncol=1, frameon=False)
    return fig
