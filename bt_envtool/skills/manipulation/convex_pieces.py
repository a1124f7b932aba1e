"""Convex pieces and conservative distances between them, for arm collision checking.

A :class:`ConvexPiece` is a convex hull as vertices and face planes. Two pieces are
farther apart than a clearance when some face plane of one has every vertex of the other
beyond it (:func:`separation_bound`, a separating-axis test over face normals: it never
accepts an overlap and is exact for box-like shapes). A :class:`PlaneSet` stacks many
pieces' planes to bound the distance of many points to each of them in one matrix
product. :func:`body_pieces` is the robot's own body (base, torso, head) as pieces.

Units: metres. Frame: the robot's base frame unless said.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from bt_envtool.geometry import FloatArray, IntArray
from bt_envtool.robot import ArmKinematics
from bt_envtool.skills.manipulation.kinematics_cache import cache_get, cache_put
from bt_envtool.skills.perception.boxes import OrientedBox


@dataclass(frozen=True, eq=False)
class ConvexPiece:
    """A convex hull in one frame: (N, 3) vertices [m] and F face planes
    ``normals @ x + offsets <= 0`` inside (unit outward normals)."""

    vertices: FloatArray
    normals: FloatArray
    offsets: FloatArray

    @classmethod
    def from_vertices(cls, vertices: FloatArray) -> ConvexPiece:
        v = np.asarray(vertices, dtype=float).reshape(-1, 3)
        try:
            hull = ConvexHull(v)
        except (QhullError, ValueError):  # flat or degenerate: its bounding box
            return cls.box(0.5 * (v.min(axis=0) + v.max(axis=0)), 0.5 * np.ptp(v, axis=0), 0.0)
        planes = np.unique(np.round(hull.equations, 9), axis=0)
        return cls(np.ascontiguousarray(v[hull.vertices]), np.ascontiguousarray(planes[:, :3]), planes[:, 3].copy())

    @classmethod
    def box(cls, center: FloatArray, half: FloatArray, yaw: float) -> ConvexPiece:
        """A box of half sizes ``half`` [m] at ``center`` [m], turned by ``yaw`` [rad] about +z."""
        c, s = math.cos(yaw), math.sin(yaw)
        R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=float)
        normals = np.vstack([R.T, -R.T])  # rows: the box axes, both directions
        return cls((signs * half) @ R.T + center, normals, -(normals @ center) - np.concatenate([half, half]))

    def moved(self, T: FloatArray) -> ConvexPiece:
        """This piece moved by the 4x4 rigid transform ``T``."""
        R, t = T[:3, :3], T[:3, 3]
        normals = self.normals @ R.T
        return ConvexPiece(self.vertices @ R.T + t, normals, self.offsets - normals @ t)


def _one_sided(normals: FloatArray, offsets: FloatArray, vertices: FloatArray) -> float:
    """Largest over the planes of the smallest signed distance of the vertices [m]."""
    return float((normals @ vertices.T + offsets[:, None]).min(axis=1).max())


def separation_bound(a: ConvexPiece, b: ConvexPiece) -> float:
    """A lower bound of the distance [m] between two convex pieces from their face planes
    (<= 0 when no face plane separates them, which includes every overlap)."""
    return max(_one_sided(a.normals, a.offsets, b.vertices), _one_sided(b.normals, b.offsets, a.vertices))


def hull_separation(hull: ConvexPiece, T: FloatArray, target: ConvexPiece, threshold: float) -> float:
    """:func:`separation_bound` of a link-frame ``hull`` at pose ``T`` and a target; stops
    early (returning a value > ``threshold``) once the target's planes separate them."""
    R, t = T[:3, :3], T[:3, 3]
    sep = _one_sided(target.normals, target.offsets, hull.vertices @ R.T + t)
    if sep > threshold:
        return sep
    return max(sep, _one_sided(hull.normals, hull.offsets, (target.vertices - t) @ R))


@dataclass(frozen=True, eq=False)
class PlaneSet:
    """Convex pieces stacked as face planes, for bounding many points at once.

    Attributes:
        planes_t: (4, F) the planes of all pieces, piece after piece, as columns
            (nx, ny, nz, d): ``n @ x + d <= 0`` inside, unit outward normals.
        starts: (P,) index of each piece's first plane.
    """

    planes_t: FloatArray
    starts: IntArray

    @classmethod
    def of(cls, pieces: Sequence[ConvexPiece]) -> PlaneSet:
        if not pieces:
            return cls(np.zeros((4, 0)), np.zeros(0, dtype=np.intp))
        starts = np.cumsum([0] + [len(p.offsets) for p in pieces[:-1]]).astype(np.intp)
        planes = np.c_[np.vstack([p.normals for p in pieces]), np.concatenate([p.offsets for p in pieces])]
        return cls(np.ascontiguousarray(planes.T), starts)

    def __len__(self) -> int:
        return len(self.starts)

    def bounds(self, points: FloatArray) -> FloatArray:
        """(K, P) largest plane distance [m] of each point ((K, 3), or (K, 4) homogeneous)
        to each piece: a lower bound of the Euclidean distance outside, minus the
        penetration depth inside."""
        if points.shape[1] == 3:
            points = np.c_[points, np.ones(len(points))]
        return np.asarray(np.maximum.reduceat(points @ self.planes_t, self.starts, axis=1))


def body_pieces(kinematics: ArmKinematics, torso: float) -> tuple[ConvexPiece, ...]:
    """:meth:`ArmKinematics.body_hulls` at a torso lift [m] as convex pieces (cached)."""
    key = ("body", round(float(torso), 4))
    cached: tuple[ConvexPiece, ...] | None = cache_get(kinematics, key)
    if cached is None:
        cached = tuple(ConvexPiece.from_vertices(h) for h in kinematics.body_hulls(torso) if len(h) > 0)
        cache_put(kinematics, key, cached)
    return cached


@dataclass(frozen=True, eq=False)
class BoxArrays:
    """Boxes as arrays, for exact distances from many points at once: centres (B, 3) [m],
    half sizes (B, 3) [m], yaw (B,) [rad] and its cos and sin."""

    centers: FloatArray
    half: FloatArray
    yaw: FloatArray
    cos: FloatArray
    sin: FloatArray

    @classmethod
    def of(cls, boxes: Sequence[OrientedBox]) -> BoxArrays:
        if not boxes:
            return cls(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0), np.zeros(0), np.zeros(0))
        centers = np.array([b.center for b in boxes], dtype=float)
        half = 0.5 * np.array([b.size for b in boxes], dtype=float)
        yaw = np.array([b.yaw for b in boxes], dtype=float)
        return cls(centers, half, yaw, np.cos(yaw), np.sin(yaw))

    def __len__(self) -> int:
        return len(self.centers)

    def pieces(self) -> list[ConvexPiece]:
        """Each box as a convex piece."""
        return [ConvexPiece.box(c, h, float(y)) for c, h, y in zip(self.centers, self.half, self.yaw, strict=True)]

    def distances(self, points: FloatArray, boxes: IntArray) -> FloatArray:
        """Signed distance [m] of each point of ``points`` (K, 3) to box ``boxes`` (K,)."""
        d = points - self.centers[boxes]
        cos, sin = self.cos[boxes], self.sin[boxes]
        local = np.stack([cos * d[:, 0] + sin * d[:, 1], -sin * d[:, 0] + cos * d[:, 1], d[:, 2]], axis=1)
        excess = np.abs(local) - self.half[boxes]
        return np.asarray(np.linalg.norm(np.maximum(excess, 0.0), axis=1) + np.minimum(excess.max(axis=1), 0.0))

    def drop_far_hits(
        self, points: FloatArray, rows: IntArray, targets: IntArray, reach: FloatArray
    ) -> tuple[IntArray, IntArray]:
        """The (point row, target) hits of plane bounds, less those on boxes (targets below
        ``len(self)``) whose exact distance exceeds ``reach[row, target]`` [m] (plane
        bounds are loose near box edges)."""
        box = np.flatnonzero(targets < len(self))
        if not len(box):
            return rows, targets
        far = self.distances(points[rows[box]], targets[box]) > reach[rows[box], targets[box]]
        keep = np.ones(len(rows), dtype=bool)
        keep[box[far]] = False
        return rows[keep], targets[keep]
