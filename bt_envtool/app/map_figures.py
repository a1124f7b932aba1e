"""The top-down map figure the run pictures share (matplotlib, Agg, no pyplot state): the
costmap layers in their legend colours, axes in metres, a scale bar, a legend for every
colour shown and a title.

A picture function makes a :class:`MapFigure`, draws on ``.ax`` (world coordinates [m],
x right, y up) and adds a legend entry per colour it used with :meth:`MapFigure.legend_entry`;
:meth:`MapFigure.finish` lays out the legend and returns the ``Figure``. The legend's texts
are the figure's own artists (tests read them back with :func:`legend_labels`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")  # no display: pictures are files (a no-op when Agg is already the backend)

import numpy as np
from matplotlib.artist import Artist
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch
from mpl_toolkits.axes_grid1.anchored_artists import AnchoredSizeBar

from bt_envtool.skills.map.costmap import LayeredCostmap

RGB = tuple[float, float, float]
DPI = 100
# Fixed style so that a picture is the same pixels on every machine with this matplotlib:
# its bundled DejaVu Sans font, no rcParams from the user's matplotlibrc.
STYLE: Any = {
    "font.family": "DejaVu Sans",
    "font.size": 9.0,
    "axes.titlesize": 10.0,
    "legend.fontsize": 8.0,
    "figure.dpi": DPI,
    "savefig.dpi": DPI,
    "path.simplify": False,
    "text.hinting": "auto",
    "text.antialiased": True,
}


def _rgb(r: int, g: int, b: int) -> RGB:
    return (r / 255.0, g / 255.0, b / 255.0)


# Costmap layers: colour and legend text (drawn in this order, later on top).
LAYERS: dict[str, tuple[RGB, str]] = {
    "unscanned": (_rgb(200, 200, 200), "not seen yet (unscanned)"),
    "scanned": (_rgb(250, 250, 246), "seen free floor"),
    "obstruction": (_rgb(250, 170, 60), "obstruction (hole or spill)"),
    "traversable": (_rgb(120, 200, 120), "made drivable by a placed object"),
    "obstacle": (_rgb(150, 90, 60), "obstacle seen by the camera"),
    "static": (_rgb(40, 40, 40), "wall or furniture (static map)"),
}
# Marks drawn over the map.
MARKS: dict[str, RGB] = {
    "plan": _rgb(40, 90, 220),
    "violation": _rgb(230, 30, 30),
    "trajectory": _rgb(30, 110, 230),
    "start": _rgb(40, 170, 40),
    "goal": _rgb(200, 40, 160),
    "used": _rgb(200, 40, 200),
    "robot": _rgb(20, 20, 120),
}


def layer_masks(costmap: LayeredCostmap) -> dict[str, np.ndarray]:
    """Each layer's cells as drawn (a cell shows the last layer of :data:`LAYERS` it is in)."""
    obstruction = costmap.obstructions > 0
    return {
        "unscanned": ~costmap.scanned,
        "scanned": costmap.scanned,
        "obstruction": obstruction,
        "traversable": costmap.traversable & obstruction,
        "obstacle": costmap.obstacles,
        "static": costmap.static,
    }


def costmap_rgb(costmap: LayeredCostmap) -> tuple[np.ndarray, list[str]]:
    """The layers as an (H, W, 3) float image, row 0 at the smallest y, and the layers that
    show (have at least one cell), in drawing order."""
    img = np.zeros((*costmap.grid.shape, 3), dtype=float)
    shown: list[str] = []
    for name, mask in layer_masks(costmap).items():
        if mask.any():
            img[mask] = LAYERS[name][0]
            shown.append(name)
    return img, shown


def scale_bar_length(span_m: float) -> float:
    """A round scale-bar length [m] of about a fifth of ``span_m``: 0.5, 1, 2 or 5 x 10^k."""
    target = max(span_m / 5.0, 1e-3)
    exponent = np.floor(np.log10(target))
    for step in (1.0, 2.0, 5.0, 10.0):
        if step * 10**exponent >= target * 0.7:
            return float(step * 10**exponent)
    return float(10 ** (exponent + 1))


@dataclass
class MapFigure:
    """A figure with one map axes in metres (see the module docstring)."""

    costmap: LayeredCostmap
    title: str
    width_in: float = 10.0
    figure: Figure = field(init=False)
    ax: Any = field(init=False)
    _handles: list[Artist] = field(default_factory=list, init=False)
    _labels: list[str] = field(default_factory=list, init=False)

    def __post_init__(self) -> None:
        with matplotlib.rc_context(STYLE):
            grid = self.costmap.grid
            x0, y0 = grid.origin_x, grid.origin_y
            x1, y1 = x0 + grid.width * grid.resolution, y0 + grid.height * grid.resolution
            map_w = 0.56 * self.width_in
            height = max(3.0, (map_w * (y1 - y0) / (x1 - x0) + 0.5) / 0.8)
            self.figure = Figure(figsize=(self.width_in, height), dpi=DPI)
            FigureCanvasAgg(self.figure)
            self.ax = self.figure.add_axes((0.06, 0.09, 0.56, 0.8))
            img, shown = costmap_rgb(self.costmap)
            self.ax.imshow(img, origin="lower", extent=(x0, x1, y0, y1), interpolation="nearest")
            self.ax.set_xlim(x0, x1)
            self.ax.set_ylim(y0, y1)
            self.ax.set_xlabel("x [m]")
            self.ax.set_ylabel("y [m]")
            self.ax.set_title(self.title, loc="left")
            for name in shown:
                colour, text = LAYERS[name]
                self.legend_entry(Patch(facecolor=colour, edgecolor="0.5", linewidth=0.5), text)
            bar = scale_bar_length(x1 - x0)
            self.ax.add_artist(
                AnchoredSizeBar(
                    self.ax.transData,
                    bar,
                    f"{bar:g} m",
                    loc="lower right",
                    pad=0.4,
                    borderpad=0.6,
                    sep=3,
                    frameon=True,
                    size_vertical=(y1 - y0) / 120.0,
                    color="black",
                )
            )

    def legend_entry(self, handle: Artist, label: str) -> None:
        """One legend line (added once per label)."""
        if label not in self._labels:
            self._handles.append(handle)
            self._labels.append(label)

    def line_entry(self, colour: RGB, label: str, width: float = 2.0, marker: str | None = None) -> None:
        handle = Line2D(
            [], [], color=colour, linewidth=width, linestyle="none" if marker else "-", marker=marker, markersize=8
        )
        self.legend_entry(handle, label)

    def finish(self) -> Figure:
        """Lay out the legend right of the map and return the figure."""
        with matplotlib.rc_context(STYLE):
            self.ax.legend(
                self._handles,
                self._labels,
                loc="upper left",
                bbox_to_anchor=(1.02, 1.0),
                borderaxespad=0.0,
                frameon=True,
            )
        return self.figure


def legend_labels(figure: Figure) -> list[str]:
    """The texts of every legend in ``figure`` (what a reader sees in its key)."""
    out: list[str] = []
    for ax in figure.axes:
        legend = ax.get_legend()
        if legend is not None:
            out.extend(t.get_text() for t in legend.get_texts())
    return out


def save_figure(figure: Figure, path: Path) -> None:
    """Write a PNG at :data:`DPI` without run-dependent metadata (same inputs, same bytes)."""
    with matplotlib.rc_context(STYLE):
        figure.savefig(path, dpi=DPI, metadata={"Software": None})
