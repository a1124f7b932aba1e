"""Render a still picture of a Rerun recording (.rrd) at one simulated time, from the
logged data alone (no viewer, no display): a 3-D view like the viewer's (the PR2's link
meshes at their logged poses, the coloured point cloud, the head camera's frustum, the
relaxed plan, obstructions and candidate boxes with their labels, the trajectory), the
head camera's RGB and depth images, the tree's status line and the timing plots.

It is what the README shows as the "screenshot": the Rerun viewer itself needs a display,
which the machines this project runs on do not have.

    .venv/bin/python scripts/render_recording.py out/run.rrd --time 60 --out docs/recording.png
"""

from __future__ import annotations

import argparse
import io
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from mpl_toolkits.mplot3d.art3d import Line3DCollection, Poly3DCollection
from PIL import Image
from rerun.chunk import RrdReader


@dataclass
class Entity:
    """Rows of one entity: (sim_time [s] or None when static, {component: value})."""

    rows: list[tuple[float | None, dict[str, Any]]] = field(default_factory=list)

    def latest(self, component: str, at: float) -> Any:
        """The component's last value logged at or before ``at`` (static values count)."""
        best: tuple[float, Any] | None = None
        for t, values in self.rows:
            value = values.get(component)
            if value is None or (t is not None and t > at + 1e-9):
                continue
            key = -1.0 if t is None else t
            if best is None or key >= best[0]:
                best = (key, value)
        return None if best is None else best[1]

    def series(self, component: str) -> tuple[np.ndarray, np.ndarray]:
        pts = [(t, v[0]) for t, row in self.rows if t is not None and (v := row.get(component))]
        arr = np.array(pts, dtype=float).reshape(-1, 2)
        return arr[:, 0], arr[:, 1]


def read(path: Path) -> dict[str, Entity]:
    out: dict[str, Entity] = {}
    for chunk in RrdReader(str(path)).stream():
        batch = chunk.to_record_batch()
        names = batch.schema.names
        times = batch.column(names.index("sim_time")).to_pylist() if "sim_time" in names else [None] * batch.num_rows
        data = {
            f.name: batch.column(i).to_pylist()
            for i, f in enumerate(batch.schema)
            if (f.metadata or {}).get(b"rerun:kind") == b"data"
        }
        entity = out.setdefault(chunk.entity_path.lstrip("/"), Entity())
        for r in range(batch.num_rows):
            t = times[r]
            stamp = None if t is None else t.total_seconds() if hasattr(t, "total_seconds") else t / 1e9
            entity.rows.append((stamp, {name: column[r] for name, column in data.items()}))
    return out


def _pose(entity: Entity | None, at: float) -> np.ndarray | None:
    if entity is None:
        return None
    translation = entity.latest("Transform3D:translation", at)
    mat = entity.latest("Transform3D:mat3x3", at)
    if translation is None or mat is None:
        return None
    pose = np.eye(4)
    pose[:3, :3] = np.asarray(mat[0], dtype=float).reshape(3, 3).T  # rerun stores 3x3 column-major
    pose[:3, 3] = translation[0]
    return pose


def _robot(ax: Any, rec: dict[str, Entity], at: float) -> None:
    polys = []
    for name, entity in rec.items():
        if not name.startswith("world/robot/links/") or "/visual_" not in name:
            continue
        pose = _pose(rec.get(name.rsplit("/", 1)[0]), at)
        vertices = entity.latest("Mesh3D:vertex_positions", at)
        triangles = entity.latest("Mesh3D:triangle_indices", at)
        if pose is None or vertices is None or triangles is None:
            continue
        world = np.asarray(vertices, dtype=float) @ pose[:3, :3].T + pose[:3, 3]
        polys.extend(world[np.asarray(triangles, dtype=int)])
    if polys:
        ax.add_collection3d(Poly3DCollection(polys, facecolors=(0.75, 0.75, 0.8), linewidths=0, alpha=0.95, shade=True))


def _frustum(ax: Any, rec: dict[str, Entity], at: float) -> None:
    camera = rec.get("world/head_camera")
    pose = _pose(camera, at)
    k = None if camera is None else camera.latest("Pinhole:image_from_camera", at)
    size = None if camera is None else camera.latest("Pinhole:resolution", at)
    if pose is None or k is None or size is None:
        return
    kk = np.asarray(k[0], dtype=float).reshape(3, 3).T
    w, h = size[0]
    d = 0.6
    corners = [np.linalg.inv(kk) @ np.array([u, v, 1.0]) * d for u, v in ((0, 0), (w, 0), (w, h), (0, h))]
    world = [pose[:3, :3] @ c + pose[:3, 3] for c in corners]
    origin = pose[:3, 3]
    segments = [[origin, c] for c in world] + [[world[i], world[(i + 1) % 4]] for i in range(4)]
    ax.add_collection3d(Line3DCollection(segments, colors="magenta", linewidths=1.2))


def _strips(ax: Any, entity: Entity | None, at: float, prefix: str, colour: Any, width: float) -> None:
    if entity is None:
        return
    strips = entity.latest(f"{prefix}:strips", at) or []
    labels = entity.latest(f"{prefix}:labels", at) or []
    for i, strip in enumerate(strips):
        xyz = np.asarray(strip, dtype=float)
        ax.plot(xyz[:, 0], xyz[:, 1], xyz[:, 2], color=colour, linewidth=width)
        if i < len(labels) and labels[i]:
            ax.text(*xyz[len(xyz) // 2], labels[i], fontsize=7, color=colour)


def _scene(ax: Any, rec: dict[str, Entity], at: float) -> None:
    points = rec["world/points"].latest("Points3D:positions", at) if "world/points" in rec else None
    colours = rec["world/points"].latest("Points3D:colors", at) if "world/points" in rec else None
    if points:
        xyz = np.asarray(points, dtype=float)
        rgb = np.array([[(c >> 24) & 255, (c >> 16) & 255, (c >> 8) & 255] for c in colours]) / 255.0
        ax.scatter(xyz[:, 0], xyz[:, 1], xyz[:, 2], c=rgb, s=2, depthshade=False)
    _strips(ax, rec.get("world/robot/trajectory"), at, "LineStrips3D", (0.1, 0.4, 0.9), 1.5)
    _strips(ax, rec.get("world/plan/path"), at, "LineStrips3D", (0.15, 0.35, 0.85), 2.0)
    _strips(ax, rec.get("world/plan/violating_stretch"), at, "LineStrips3D", (0.9, 0.1, 0.1), 3.5)
    _strips(ax, rec.get("world/obstructions"), at, "LineStrips3D", (0.95, 0.5, 0.05), 2.0)
    boxes = rec.get("world/candidates")
    if boxes is not None:
        centres = boxes.latest("Boxes3D:centers", at) or []
        labels = boxes.latest("Boxes3D:labels", at) or []
        for c, label in zip(centres, labels, strict=False):
            ax.scatter([c[0]], [c[1]], [c[2]], color="crimson", s=12)
            ax.text(c[0], c[1], c[2] + 0.1, label, fontsize=6, color="crimson")
    _robot(ax, rec, at)
    _frustum(ax, rec, at)


def render(rec: dict[str, Entity], at: float, title: str) -> Figure:
    fig = Figure(figsize=(13.0, 7.2), dpi=80)
    FigureCanvasAgg(fig)
    ax = fig.add_axes((0.0, 0.12, 0.56, 0.8), projection="3d")
    _scene(ax, rec, at)
    base = _pose(rec.get("world/robot/links/base_link"), at)
    cx, cy = (base[0, 3], base[1, 3]) if base is not None else (0.0, 0.0)
    ax.set_xlim(cx - 2.5, cx + 2.5)
    ax.set_ylim(cy - 2.5, cy + 2.5)
    ax.set_zlim(0, 2.5)
    ax.set_box_aspect((1, 1, 0.5))
    ax.view_init(elev=28, azim=-125)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title("world/ (3-D): robot links, point cloud, head camera frustum, plan, obstructions", fontsize=9)
    blob = rec["world/head_camera/rgb"].latest("EncodedImage:blob", at)
    if blob is not None:
        rgb_ax = fig.add_axes((0.58, 0.52, 0.4, 0.4))
        rgb_ax.imshow(Image.open(io.BytesIO(bytes(blob[0]))))
        rgb_ax.set_axis_off()
        rgb_ax.set_title("world/head_camera/rgb", fontsize=9)
    depth = rec.get("world/head_camera_depth/depth")
    buffer = None if depth is None else depth.latest("DepthImage:buffer", at)
    fmt = None if depth is None else depth.latest("DepthImage:format", at)
    if buffer is not None and fmt is not None:
        info = fmt[0]
        image = np.frombuffer(bytes(buffer[0]), dtype=np.uint16).reshape(info["height"], info["width"])
        depth_ax = fig.add_axes((0.58, 0.2, 0.2, 0.28))
        depth_ax.imshow(np.where(image > 0, image / 1000.0, np.nan), cmap="turbo")
        depth_ax.set_axis_off()
        depth_ax.set_title("world/head_camera_depth/depth", fontsize=9)
    timing_ax = fig.add_axes((0.82, 0.24, 0.16, 0.22))
    for name in sorted(n for n in rec if n.startswith("timings/")):
        t, v = rec[name].series("Scalars:scalars")
        timing_ax.plot(t, v * 1000.0, linewidth=0.8, label=name.split("/", 1)[1])
    timing_ax.axvline(at, color="k", linewidth=0.8)
    timing_ax.set_xlabel("sim_time [s]", fontsize=7)
    timing_ax.set_ylabel("[ms]", fontsize=7)
    timing_ax.tick_params(labelsize=6)
    timing_ax.set_title("timings/*", fontsize=9)
    timing_ax.legend(fontsize=5, loc="upper right")
    status = rec["tree/status"].latest("TextLog:text", at)
    line = f"tree/status @ sim_time {at:.1f} s:  {status[0] if status else '-'}"
    fig.text(0.01, 0.05, line, fontsize=10, family="monospace")
    fig.suptitle(title, fontsize=11, x=0.01, ha="left")
    return fig


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    parser.add_argument("recording", type=Path)
    parser.add_argument("--time", type=float, default=None, help="simulated time [s] (default: the middle of the run)")
    parser.add_argument("--out", type=Path, default=Path("recording.png"))
    args = parser.parse_args(argv)
    rec = read(args.recording)
    stamps = [t for e in rec.values() for t, _ in e.rows if t is not None]
    at = args.time if args.time is not None else 0.5 * (min(stamps) + max(stamps))
    title = f"{args.recording.name} rendered from its logged data at sim_time = {at:.1f} s"
    title += " (a still, not the Rerun viewer)"
    fig = render(rec, at, title)
    fig.savefig(args.out, dpi=80)
    sys.stdout.write(f"{args.out}\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
