"""The robot in a Rerun recording: the PR2's visual meshes from its URDF, logged once per
link, and the links' world poses per frame so that the arms, head and grippers move in
the viewer; the head camera's pose and pinhole (the frustum), its RGB and depth images and
the coloured world point cloud.

The link poses come from the simulator (display only, never a decision); everything else
from the :class:`~bt_envtool.robot.CameraFrame` the robot captured.

Entities: ``world/robot/links/<link>`` (Transform3D) with ``.../visual_<i>`` (Mesh3D),
``world/head_camera`` (Transform3D + Pinhole) with ``rgb`` (JPEG) and ``depth`` (mm),
``world/points``. Units: metres.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import rerun as rr
from lxml import etree

from bt_envtool.geometry import FloatArray
from bt_envtool.robot import CameraFrame

_log = logging.getLogger(__name__)

LINKS = "world/robot/links"
CAMERA = "world/head_camera"
DEPTH_CAMERA = "world/head_camera_depth"  # its own pinhole: the depth is logged at half resolution
DEPTH_SCALE = 2  # every 2nd pixel each way: 320 x 240 from 640 x 480
POINTS = "world/points"
LINK_COLOUR = (190, 190, 200, 255)
POINT_STRIDE = 10  # every 10th pixel in each direction: 64 x 48 points from a 640 x 480 frame
JPEG_QUALITY = 80


@dataclass(frozen=True)
class LinkVisual:
    """One visual of a link: a triangle mesh in the link frame (its URDF origin applied)."""

    link: str
    vertices: FloatArray  # (N, 3) [m]
    triangles: np.ndarray  # (M, 3) vertex indices
    normals: FloatArray  # (N, 3)
    rgba: tuple[int, int, int, int]


def _rpy_matrix(roll: float, pitch: float, yaw: float) -> FloatArray:
    cr, sr, cp, sp, cy, sy = (
        math.cos(roll),
        math.sin(roll),
        math.cos(pitch),
        math.sin(pitch),
        math.cos(yaw),
        math.sin(yaw),
    )
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def _floats(text: str | None, default: str) -> list[float]:
    return [float(v) for v in (text or default).split()]


def _geometry_mesh(geometry: etree._Element) -> Any:
    import trimesh

    mesh_el, box, cylinder, sphere = (geometry.find(t) for t in ("mesh", "box", "cylinder", "sphere"))
    if mesh_el is not None:
        path = Path(mesh_el.get("filename", ""))
        if not path.is_file():
            return None
        mesh = trimesh.load(str(path), force="mesh")
        mesh.apply_scale(_floats(mesh_el.get("scale"), "1 1 1"))
        return mesh
    if box is not None:
        return trimesh.creation.box(extents=_floats(box.get("size"), "0 0 0"))
    if cylinder is not None:
        return trimesh.creation.cylinder(
            radius=float(cylinder.get("radius", 0)), height=float(cylinder.get("length", 0))
        )
    if sphere is not None:
        return trimesh.creation.icosphere(radius=float(sphere.get("radius", 0)), subdivisions=2)
    return None


def link_visuals(urdf_text: str) -> list[LinkVisual]:
    """Every ``<visual>`` of every link of a URDF whose meshes are absolute file paths
    (as :func:`sim_sapien.pr2_description.prepared_urdf_text` writes them)."""
    root = etree.fromstring(urdf_text.encode())
    out: list[LinkVisual] = []
    for link in root.findall("link"):
        for visual in link.findall("visual"):
            geometry = visual.find("geometry")
            mesh = None if geometry is None else _geometry_mesh(geometry)
            if mesh is None or len(mesh.vertices) == 0:
                continue
            origin = visual.find("origin")
            xyz = _floats(None if origin is None else origin.get("xyz"), "0 0 0")
            rpy = _floats(None if origin is None else origin.get("rpy"), "0 0 0")
            rot = _rpy_matrix(*rpy)
            vertices = np.asarray(mesh.vertices, dtype=float) @ rot.T + np.asarray(xyz)
            normals = np.asarray(mesh.vertex_normals, dtype=float) @ rot.T
            out.append(LinkVisual(link.get("name", ""), vertices, np.asarray(mesh.faces), normals, LINK_COLOUR))
    return out


def log_robot_model(stream: rr.RecordingStream, visuals: list[LinkVisual]) -> list[str]:
    """The meshes, once (static); returns the names of the links that have one."""
    counts: dict[str, int] = {}
    for v in visuals:
        i = counts.get(v.link, 0)
        counts[v.link] = i + 1
        stream.log(
            f"{LINKS}/{v.link}/visual_{i}",
            rr.Mesh3D(
                vertex_positions=v.vertices.astype(np.float32),
                triangle_indices=v.triangles.astype(np.uint32),
                vertex_normals=v.normals.astype(np.float32),
                albedo_factor=v.rgba,
            ),
            static=True,
        )
    return sorted(counts)


def log_link_poses(stream: rr.RecordingStream, poses: dict[str, FloatArray], links: list[str]) -> None:
    """Each link's world pose (4x4) as the transform of its entity."""
    for name in links:
        pose = poses.get(name)
        if pose is not None:
            stream.log(f"{LINKS}/{name}", rr.Transform3D(translation=pose[:3, 3], mat3x3=pose[:3, :3]))


def log_camera_frame(stream: rr.RecordingStream, frame: CameraFrame, with_pinhole: bool) -> None:
    """The camera's pose (and, once, its pinholes), RGB as JPEG, depth in millimetres at
    half resolution (:data:`DEPTH_SCALE`) and the world point cloud, coloured, every
    :data:`POINT_STRIDE`-th pixel."""
    pose = np.asarray(frame.camera_to_world, dtype=float)
    for entity in (CAMERA, DEPTH_CAMERA):
        stream.log(entity, rr.Transform3D(translation=pose[:3, 3], mat3x3=pose[:3, :3]))
    if with_pinhole:
        intr = frame.intrinsics
        for entity, scale, distance in ((CAMERA, 1, 0.5), (DEPTH_CAMERA, DEPTH_SCALE, 0.45)):
            k = intr.matrix()
            k[:2] /= scale
            size = [intr.width // scale, intr.height // scale]
            pinhole = rr.Pinhole(
                image_from_camera=k, resolution=size, camera_xyz=rr.ViewCoordinates.RDF, image_plane_distance=distance
            )
            stream.log(entity, pinhole, static=True)
    stream.log(f"{CAMERA}/rgb", rr.Image(np.ascontiguousarray(frame.rgb)).compress(jpeg_quality=JPEG_QUALITY))
    depth = np.nan_to_num(frame.depth)[DEPTH_SCALE // 2 :: DEPTH_SCALE, DEPTH_SCALE // 2 :: DEPTH_SCALE]
    depth_mm = np.clip(depth * 1000.0, 0, 65535).astype(np.uint16)
    stream.log(f"{DEPTH_CAMERA}/depth", rr.DepthImage(depth_mm, meter=1000.0))
    points = frame.points_world[::POINT_STRIDE, ::POINT_STRIDE].reshape(-1, 3)
    colours = frame.rgb[::POINT_STRIDE, ::POINT_STRIDE].reshape(-1, 3)
    ok = np.isfinite(points).all(axis=1)
    stream.log(POINTS, rr.Points3D(points[ok], colors=colours[ok], radii=0.02))
