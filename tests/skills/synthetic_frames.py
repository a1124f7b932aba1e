"""A tiny vectorised ray caster that renders synthetic RGB-D frames of the test scenes.

It models what a SAPIEN render gives: a pinhole camera (640x480, Kinect-like), noise-free
depth along the optical axis, world points exactly on surfaces, NaN / 0 where no return.

Scene content (world frame, z up, floor at z = 0):

* the floor plane, light grey, with rectangular openings over closed pits: each pit has
  vertical walls exactly on the opening's edges and a dark bottom ``depth`` below. The top
  ``rim`` metres of each pit wall are floor-coloured (the floor slab's own side face, as in
  SAPIEN), so projecting dark pixels onto z = 0 puts the far edge too near: the effect the
  geometric hole measurement has to fix;
* spills: thin dark-brown boxes flush with the floor (top at z = 0.001);
* boxes: walls, pedestals, boards, crates (solid, seen from outside).

Shading is Lambertian with an ambient term, so colours keep their hue.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from bt_envtool.geometry import FloatArray, Pose2D
from bt_envtool.robot import CameraFrame, CameraIntrinsics
from bt_envtool.skills.map.grid import GridSpec

KINECT = CameraIntrinsics(width=640, height=480, fx=589.4, fy=589.4, cx=320.0, cy=240.0, near=0.05, far=10.0)

FLOOR_RGB = (0.75, 0.75, 0.73)
PIT_WALL_RGB = (0.08, 0.08, 0.08)
PIT_BOTTOM_RGB = (0.05, 0.05, 0.05)
SPILL_RGB = (0.08, 0.07, 0.03)
WALL_RGB = (0.92, 0.91, 0.88)
BOARD_RGB = (0.70, 0.55, 0.35)
PEDESTAL_RGB = (0.5, 0.5, 0.5)
CRATE_RGB = (0.45, 0.45, 0.42)


@dataclass(frozen=True)
class Box:
    """A solid box: centre (x, y, z) [m], full extents [m], yaw [rad], colour RGB in [0, 1]."""

    center: tuple[float, float, float]
    size: tuple[float, float, float]
    yaw: float = 0.0
    rgb: tuple[float, float, float] = CRATE_RGB


@dataclass(frozen=True)
class Pit:
    """A rectangular opening in the floor over a closed pit ``depth`` [m] deep."""

    center: tuple[float, float]
    size: tuple[float, float]
    yaw: float = 0.0
    depth: float = 1.0
    rim: float = 0.05  # floor-coloured top band of the walls [m]

    def corners(self) -> FloatArray:
        from bt_envtool.geometry import rectangle_corners

        return rectangle_corners(self.center, self.size, self.yaw)


@dataclass
class Scene:
    """What the ray caster draws."""

    pits: list[Pit] = field(default_factory=list)
    boxes: list[Box] = field(default_factory=list)
    light: tuple[float, float, float] = (0.3, 0.2, 1.0)  # towards the light


def spill_box(center: tuple[float, float], size: tuple[float, float], yaw: float = 0.0) -> Box:
    """A spill: 1 mm thick, dark brown, flush with the floor."""
    return Box((center[0], center[1], 0.0005), (size[0], size[1], 0.001), yaw, SPILL_RGB)


def board_on_pedestal(
    center: tuple[float, float], yaw: float = 0.0, board: tuple[float, float, float] = (1.0, 0.8, 0.03)
) -> list[Box]:
    """A board (x, y, z extents) lying on a 0.4 x 0.4 x 0.45 m pedestal, centred on it."""
    pedestal = Box((center[0], center[1], 0.225), (0.4, 0.4, 0.45), yaw, PEDESTAL_RGB)
    top = Box((center[0], center[1], 0.45 + board[2] / 2), board, yaw, BOARD_RGB)
    return [pedestal, top]


def room_walls(size_x: float, size_y: float, height: float = 1.2, thickness: float = 0.1) -> list[Box]:
    """Four walls along the edges of the floor [0, sx] x [0, sy] (centred on the edges)."""
    h = height / 2
    return [
        Box((size_x / 2, 0.0, h), (size_x + thickness, thickness, height), 0.0, WALL_RGB),
        Box((size_x / 2, size_y, h), (size_x + thickness, thickness, height), 0.0, WALL_RGB),
        Box((0.0, size_y / 2, h), (thickness, size_y + thickness, height), 0.0, WALL_RGB),
        Box((size_x, size_y / 2, h), (thickness, size_y + thickness, height), 0.0, WALL_RGB),
    ]


def static_grid(grid: GridSpec, boxes: list[Box]) -> NDArray[np.bool_]:
    """A static occupancy layer: cells whose centre lies in any box's footprint."""
    gx, gy = grid.cell_centers()
    occ = np.zeros(grid.shape, dtype=bool)
    for b in boxes:
        c, s = math.cos(b.yaw), math.sin(b.yaw)
        lx = c * (gx - b.center[0]) + s * (gy - b.center[1])
        ly = -s * (gx - b.center[0]) + c * (gy - b.center[1])
        occ |= (np.abs(lx) <= b.size[0] / 2 + grid.resolution / 2) & (np.abs(ly) <= b.size[1] / 2 + grid.resolution / 2)
    return occ


# --- camera ------------------------------------------------------------------------
def look_at(eye: tuple[float, float, float], target: tuple[float, float, float]) -> FloatArray:
    """4x4 optical-frame pose (x right, y down, z forward) at ``eye`` looking at ``target``."""
    e = np.asarray(eye, dtype=float)
    forward = np.asarray(target, dtype=float) - e
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    down = np.cross(forward, right)
    pose = np.eye(4)
    pose[:3, 0], pose[:3, 1], pose[:3, 2], pose[:3, 3] = right, down, forward, e
    return pose


def pixel_rays(camera_to_world: FloatArray, intr: CameraIntrinsics = KINECT) -> FloatArray:
    """(H, W, 3) world ray directions whose optical-axis component is 1 (so t = depth)."""
    u = (np.arange(intr.width) + 0.5 - intr.cx) / intr.fx
    v = (np.arange(intr.height) + 0.5 - intr.cy) / intr.fy
    uu, vv = np.meshgrid(u, v)
    d_cam = np.stack([uu, vv, np.ones_like(uu)], axis=-1)
    return np.asarray(d_cam @ np.asarray(camera_to_world)[:3, :3].T)


# --- ray casting -------------------------------------------------------------------
def _slabs(
    origin: FloatArray, dirs: FloatArray, center: FloatArray, half: FloatArray, yaw: float
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
    """Slab test in the box frame for (N, 3) rays: entry t, exit t, and the camera-facing
    normals (world) of the entry and exit faces; exit z [m] in the world."""
    c, s = math.cos(yaw), math.sin(yaw)
    o = origin - center
    ox, oy, oz = c * o[0] + s * o[1], -s * o[0] + c * o[1], o[2]
    dx = c * dirs[:, 0] + s * dirs[:, 1]
    dy = -s * dirs[:, 0] + c * dirs[:, 1]
    dz = dirs[:, 2]
    los, his = [], []
    with np.errstate(divide="ignore", invalid="ignore"):
        for oc, dc, h in ((ox, dx, half[0]), (oy, dy, half[1]), (oz, dz, half[2])):
            inv = 1.0 / dc
            t1 = (-h - oc) * inv
            t2 = (h - oc) * inv
            lo, hi = np.minimum(t1, t2), np.maximum(t1, t2)
            lo[np.isnan(lo)] = -np.inf
            hi[np.isnan(hi)] = np.inf
            los.append(lo)
            his.append(hi)
    t_in = np.maximum(np.maximum(los[0], los[1]), los[2])
    t_out = np.minimum(np.minimum(his[0], his[1]), his[2])
    # The face normal facing the camera is -sign(d) along the hit axis (entry and exit
    # alike); computed only where the box is hit.
    hit = np.flatnonzero((t_in <= t_out) & (t_out > 0))
    local_d = (dx, dy, dz)
    normals = []
    for ts, t in ((los, t_in), (his, t_out)):
        n = np.zeros((len(hit), 3))
        for axis in range(3):
            on = ts[axis][hit] == t[hit]
            n[on, axis] = -np.sign(local_d[axis][hit][on])
        full = np.zeros((len(dz), 3))
        full[hit] = np.stack([c * n[:, 0] - s * n[:, 1], s * n[:, 0] + c * n[:, 1], n[:, 2]], axis=-1)
        normals.append(full)
    z_out = origin[2] + t_out * dirs[:, 2]
    return t_in, t_out, normals[0], normals[1], z_out


def cast(scene: Scene, origin: FloatArray, dirs: FloatArray, far: float = KINECT.far) -> tuple[FloatArray, FloatArray]:
    """Nearest hit of (N, 3) rays ``origin + t * dirs``: (t, rgb (N, 3) in [0, 1]); t = inf on a miss."""
    n_rays = len(dirs)
    best_t = np.full(n_rays, np.inf)
    normal = np.zeros((n_rays, 3))
    albedo = np.zeros((n_rays, 3))

    def take(t: FloatArray, n: FloatArray, rgb: FloatArray | tuple[float, float, float]) -> None:
        hit = (t > 1e-9) & (t < best_t) & (t <= far)
        best_t[hit] = t[hit]
        normal[hit] = n[hit] if np.ndim(n) == 2 else n
        albedo[hit] = rgb[hit] if isinstance(rgb, np.ndarray) else rgb

    # Floor and pits: where the ray crosses z = 0 decides.
    with np.errstate(divide="ignore", invalid="ignore"):
        t_floor = np.where(dirs[:, 2] < 0, -origin[2] / dirs[:, 2], np.inf)
    cross_x = origin[0] + t_floor * dirs[:, 0]
    cross_y = origin[1] + t_floor * dirs[:, 1]
    in_opening = np.zeros(n_rays, dtype=bool)
    for pit in scene.pits:
        center = np.array([pit.center[0], pit.center[1], -pit.depth / 2])
        half = np.array([pit.size[0] / 2, pit.size[1] / 2, pit.depth / 2])
        c, s = math.cos(pit.yaw), math.sin(pit.yaw)
        lx = c * (cross_x - pit.center[0]) + s * (cross_y - pit.center[1])
        ly = -s * (cross_x - pit.center[0]) + c * (cross_y - pit.center[1])
        opening = np.isfinite(t_floor) & (np.abs(lx) < half[0]) & (np.abs(ly) < half[1])
        in_opening |= opening
        idx = np.flatnonzero(opening)
        _, t_out, _, n_out, z_out = _slabs(origin, dirs[idx], center, half, pit.yaw)
        rgb = np.where(
            (n_out[:, 2] > 0.5)[:, None],
            np.array(PIT_BOTTOM_RGB),
            np.where((z_out > -pit.rim)[:, None], np.array(FLOOR_RGB), np.array(PIT_WALL_RGB)),
        )
        t_pit = np.full(n_rays, np.inf)
        t_pit[idx] = t_out
        n_pit = np.zeros((n_rays, 3))
        n_pit[idx] = n_out
        rgb_pit = np.zeros((n_rays, 3))
        rgb_pit[idx] = rgb
        take(t_pit, n_pit, rgb_pit)
    take(np.where(in_opening, np.inf, t_floor), np.array([0.0, 0.0, 1.0]), FLOOR_RGB)
    for box in scene.boxes:
        t_in, t_out, n_in, _, _ = _slabs(origin, dirs, np.array(box.center), np.array(box.size) / 2, box.yaw)
        take(np.where((t_in <= t_out) & (t_in > 0), t_in, np.inf), n_in, box.rgb)
    light = np.asarray(scene.light, dtype=float)
    light /= np.linalg.norm(light)
    shade = 0.45 + 0.55 * np.clip(normal @ light, 0.0, 1.0)
    return best_t, np.clip(albedo * shade[:, None], 0.0, 1.0)


def render(
    scene: Scene,
    camera_to_world: FloatArray,
    intr: CameraIntrinsics = KINECT,
    base_pose: Pose2D | None = None,
    stamp: float = 0.0,
) -> CameraFrame:
    """Render one RGB-D frame of ``scene`` seen from the optical frame ``camera_to_world``."""
    dirs = pixel_rays(camera_to_world, intr)
    origin = np.asarray(camera_to_world, dtype=float)[:3, 3]
    t_flat, rgb_flat = cast(scene, origin, dirs.reshape(-1, 3), intr.far)
    t = t_flat.reshape(dirs.shape[:2])
    rgb = rgb_flat.reshape(dirs.shape)
    hit = np.isfinite(t) & (t >= intr.near)
    depth = np.where(hit, t, 0.0).astype(np.float32)
    points = np.where(hit[..., None], origin + t[..., None] * dirs, np.nan).astype(np.float32)
    if base_pose is None:
        base_pose = Pose2D(float(origin[0]), float(origin[1]), 0.0)
    return CameraFrame(
        stamp=stamp,
        rgb=np.round(rgb * 255).astype(np.uint8),
        depth=depth,
        points_world=points,
        intrinsics=intr,
        camera_to_world=np.asarray(camera_to_world, dtype=float),
        base_pose=base_pose,
    )


def head_view(
    scene: Scene,
    base_xy: tuple[float, float],
    target: tuple[float, float, float],
    height: float = 1.3,
    stamp: float = 0.0,
    intr: CameraIntrinsics = KINECT,
) -> CameraFrame:
    """A frame from a head camera ``height`` [m] above the base position, looking at ``target``."""
    pose = look_at((base_xy[0], base_xy[1], height), target)
    yaw = math.atan2(target[1] - base_xy[1], target[0] - base_xy[0])
    return render(scene, pose, intr, Pose2D(base_xy[0], base_xy[1], yaw), stamp)


def visible_from(
    scene: Scene, camera_to_world: FloatArray, points: FloatArray, intr: CameraIntrinsics = KINECT
) -> NDArray[np.bool_]:
    """Which (N, 3) world points the camera sees: inside the image and not occluded."""
    pose = np.asarray(camera_to_world, dtype=float)
    origin = pose[:3, 3]
    p_cam = (points - origin) @ pose[:3, :3]
    z = p_cam[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        u = intr.fx * p_cam[:, 0] / z + intr.cx
        v = intr.fy * p_cam[:, 1] / z + intr.cy
    in_image = (z > intr.near) & (z < intr.far) & (u >= 0) & (u < intr.width) & (v >= 0) & (v < intr.height)
    dirs = (points - origin) / np.where(z > 0, z, 1.0)[:, None]  # optical-axis component 1
    t, _ = cast(scene, origin, dirs, intr.far)
    return np.asarray(in_image & (t >= z - 1e-6))


def polygon_edge_error(estimate: np.ndarray, truth: np.ndarray, samples: int = 50) -> float:
    """Largest distance [m] from points along either polygon's outline to the other polygon's outline."""

    def outline(p: np.ndarray) -> np.ndarray:
        t = np.linspace(0.0, 1.0, samples, endpoint=False)[:, None]
        return np.vstack([a + t * (b - a) for a, b in zip(p, np.roll(p, -1, axis=0), strict=True)])

    def to_outline(q: np.ndarray, p: np.ndarray) -> np.ndarray:
        d = np.full(len(q), np.inf)
        for a, b in zip(p, np.roll(p, -1, axis=0), strict=True):
            t = np.clip((q - a) @ (b - a) / ((b - a) @ (b - a)), 0.0, 1.0)
            d = np.minimum(d, np.hypot(*(q - (a + t[:, None] * (b - a))).T))
        return d

    return float(max(to_outline(outline(estimate), truth).max(), to_outline(outline(truth), estimate).max()))
