"""Spheres covering an arm's links: the broad phase of arm collision checking.

Every link's convex hull is covered by a few spheres fitted along the hull's principal
axis (:func:`fit_hull_spheres`); each sphere contains the slab of the hull it stands for,
so the union contains the hull. :func:`arm_sphere_model` builds (and caches per
kinematics object) the model of one arm's links.

Units: metres. Frame: each link's own frame, or the base frame once posed.
"""

from __future__ import annotations

import itertools
import logging
from dataclasses import dataclass, field

import numpy as np

from bt_envtool.geometry import FloatArray, IntArray
from bt_envtool.robot import ArmKinematics, JointGroup
from bt_envtool.skills.manipulation.convex_pieces import ConvexPiece
from bt_envtool.skills.manipulation.kinematics_cache import cache_get, cache_put

_log = logging.getLogger(__name__)


MAX_SPHERES_PER_HULL = 4


@dataclass(frozen=True, eq=False)
class SphereModel:
    """Spheres covering the links of one arm.

    Attributes:
        link_names: links that carry geometry, in the order their poses are stacked.
        hulls: the links' convex hulls, link frame.
        hull_link: (H,) index into ``link_names`` of each hull's link.
        hull_index: (S,) the hull each sphere covers (non-decreasing).
        centers: (S, 3) sphere centres in their link's frame [m].
        radii: (S,) radii [m].
    """

    link_names: tuple[str, ...]
    hulls: tuple[ConvexPiece, ...]
    hull_link: IntArray
    hull_index: IntArray
    centers: FloatArray
    radii: FloatArray
    link_index: IntArray = field(init=False)  # (S,) index into link_names of each sphere
    hull_starts: IntArray = field(init=False)  # (H,) index of each hull's first sphere
    _centers_h_t: FloatArray = field(init=False)  # (4, S) homogeneous centres
    _sphere_range: IntArray = field(init=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "link_index", np.asarray(self.hull_link[self.hull_index]))
        starts = np.searchsorted(self.hull_index, np.arange(len(self.hulls))).astype(np.intp)
        object.__setattr__(self, "hull_starts", starts)
        object.__setattr__(self, "_centers_h_t", np.ascontiguousarray(np.c_[self.centers, np.ones(len(self.radii))].T))
        object.__setattr__(self, "_sphere_range", np.arange(len(self.radii)))

    def __len__(self) -> int:
        return len(self.radii)

    def sphere_links(self) -> tuple[str, ...]:
        """The link name of each sphere."""
        return tuple(self.link_names[i] for i in self.link_index)

    def stack_poses(self, link_poses: dict[str, FloatArray]) -> FloatArray:
        """(L, 4, 4) poses of ``link_names`` from a name -> 4x4 mapping."""
        return np.array([link_poses[name] for name in self.link_names])

    def world_centers(self, poses: FloatArray) -> FloatArray:
        """(S, 3) sphere centres [m] given the stacked link poses (L, 4, 4)."""
        return self.world_centers_h(poses)[:, :3]

    def world_centers_h(self, poses: FloatArray) -> FloatArray:
        """(S, 4) homogeneous sphere centres (x, y, z [m], 1) given the stacked link poses."""
        return np.asarray((poses @ self._centers_h_t)[self.link_index, :, self._sphere_range])

    def world_hulls(self, poses: FloatArray) -> list[ConvexPiece]:
        """Every hull moved to its link's pose."""
        return [hull.moved(poses[k]) for hull, k in zip(self.hulls, self.hull_link, strict=True)]


def _slab_points(vertices: FloatArray, t: FloatArray, lo: float, hi: float) -> FloatArray:
    """Points of the convex hull of ``vertices`` whose projection ``t`` lies in [lo, hi]: the
    vertices inside plus where segments between vertices cross the two planes. Their convex
    hull is the hull's slab (every vertex of the slab is among them)."""
    parts = [vertices[(t >= lo) & (t <= hi)]]
    for plane in (lo, hi):
        below = np.flatnonzero(t < plane)
        above = np.flatnonzero(t > plane)
        if len(below) == 0 or len(above) == 0:
            continue
        i = np.repeat(below, len(above))
        j = np.tile(above, len(below))
        w = (plane - t[i]) / (t[j] - t[i])
        parts.append(vertices[i] + w[:, None] * (vertices[j] - vertices[i]))
    return np.vstack(parts)


def _spheres_for_slabs(vertices: FloatArray, n: int) -> tuple[FloatArray, FloatArray]:
    """``n`` spheres covering equal slabs of the hull along its principal axis."""
    mean = vertices.mean(axis=0)
    centred = vertices - mean
    _, _, vt = np.linalg.svd(centred, full_matrices=True)
    local = centred @ vt.T  # principal frame: column 0 is the long axis
    t = local[:, 0]
    edges = np.linspace(t.min(), t.max(), n + 1)
    centers, radii = [], []
    for lo, hi in itertools.pairwise(edges):
        pts = _slab_points(local, t, float(lo), float(hi))
        c = 0.5 * (pts.min(axis=0) + pts.max(axis=0))
        centers.append(c @ vt + mean)
        radii.append(float(np.max(np.linalg.norm(pts - c, axis=1))))
    return np.array(centers), np.array(radii)


def fit_hull_spheres(vertices: FloatArray, max_spheres: int = MAX_SPHERES_PER_HULL) -> tuple[FloatArray, FloatArray]:
    """Spheres whose union contains the convex hull of (N, 3) ``vertices`` [m].

    Tries 1..``max_spheres`` spheres on equal slabs along the principal axis and keeps the
    fewest whose summed r^3 is within 20% of the best. Returns (centres (k, 3), radii (k,)).
    """
    v = np.asarray(vertices, dtype=float).reshape(-1, 3)
    if len(v) == 0:
        raise ValueError("a hull needs at least one vertex")
    if len(v) == 1 or float(np.ptp(v, axis=0).max()) < 1e-9:
        return v[:1].copy(), np.zeros(1)
    options = [_spheres_for_slabs(v, n) for n in range(1, max_spheres + 1)]
    volumes = [float(np.sum(r**3)) for _, r in options]
    best = min(volumes)
    return next(opt for opt, vol in zip(options, volumes, strict=True) if vol <= 1.2 * best)


def arm_sphere_model(kinematics: ArmKinematics, group: JointGroup) -> SphereModel:
    """The sphere model of an arm group's links (cached per kinematics object and group)."""
    key = ("spheres", group)
    model: SphereModel | None = cache_get(kinematics, key)
    if model is not None:
        return model
    names: list[str] = []
    hulls: list[ConvexPiece] = []
    hull_link: list[int] = []
    hull_index: list[int] = []
    centers: list[FloatArray] = []
    radii: list[FloatArray] = []
    for name, link_hulls in kinematics.link_hulls(group).items():
        if not link_hulls:
            continue
        names.append(name)
        for vertices in link_hulls:
            c, r = fit_hull_spheres(np.asarray(vertices, dtype=float))
            hull_index.extend([len(hulls)] * len(r))
            hulls.append(ConvexPiece.from_vertices(vertices))
            hull_link.append(len(names) - 1)
            centers.append(c)
            radii.append(r)
    if not names:
        raise ValueError(f"kinematics reports no collision hulls for {group.value}")
    model = SphereModel(
        tuple(names),
        tuple(hulls),
        np.array(hull_link, dtype=np.intp),
        np.array(hull_index, dtype=np.intp),
        np.vstack(centers),
        np.concatenate(radii),
    )
    _log.debug("%s: %d spheres on %d links", group.value, len(model), len(names))
    cache_put(kinematics, key, model)
    return model
