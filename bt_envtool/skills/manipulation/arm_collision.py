"""Collision checking for one arm, for IK and motion planning.

Every arm link's convex hull is covered by a few spheres (fitted along the hull's principal
axis; each sphere contains the slab of the hull it stands for, so the union contains the
hull). A check runs in two phases:

1. Spheres (broad phase, vectorised): every sphere must keep its clearance from
   * obstacle boxes (:class:`OrientedBox` in the base frame; exact sphere-box distance),
   * the robot's own body (base, torso, head: each convex hull of
     :meth:`ArmKinematics.body_hulls` as its face planes; the largest plane distance is a
     lower bound of the true distance), and
   * the other arm's spheres at a fixed configuration.
2. Hulls (narrow phase, only for the pairs that failed phase 1): the link's hull and the
   other shape are far enough apart when some face plane of one has every vertex of the
   other beyond the clearance (a separating-axis test over face normals: it never accepts
   an overlap and is exact for box-like shapes).

Clearances: ``margin`` [m] to obstacles; ``self_margin`` [m] to the robot's own body and the
other arm. ``self_margin`` is negative by default because the convex hulls over-fill the
robot's concave meshes: in the PR2's standard tuck the upper arm sits 2.8 cm inside the
base's hull and the two tucked arms 2.8 cm inside each other's (the simulation does not
collide the robot with itself, so this only keeps planned motions plausible).
:meth:`ArmCollisionChecker.escaping` relaxes the self checks near a start posture that is
nested in (or even through) the robot's own hulls, so that the arm can get out of it.

Links that are mounted on the body (the shoulder) overlap it in every configuration; such
(link, body hull) and (link, other-arm link) pairs are found once by sampling random
configurations and are not checked. A link moved by one joint only (the PR2's shoulder pan
link, whose hull is large and whose spheres are fat) is checked once per checker on a
1-degree grid of that joint and looked up afterwards. The arm's own links are not checked
against each other.

Cost on the PR2 (2-core machine): ~50-60 us per check away from contact (of which ~30 us
is the forward kinematics), +10-25 us per narrow-phase pair; building a checker ~20-50 ms
(the grid above; its body part is cached). Sphere models, body geometry, mounted pairs and
grids are cached per kinematics object.

Units: metres, radians. Frame: the robot's base frame (x forward, y left, z up, floor at 0).
"""

from __future__ import annotations

import contextlib
import itertools
import logging
import math
import threading
import weakref
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from bt_envtool.geometry import BoolArray, FloatArray, IntArray
from bt_envtool.robot import ARMS, ArmKinematics, JointGroup
from bt_envtool.skills.perception.boxes import OrientedBox

_log = logging.getLogger(__name__)

Validity = Callable[[FloatArray], bool]

MAX_SPHERES_PER_HULL = 4
# A (link hull, body hull) or (link hull, other-arm hull) pair that overlaps in at least
# this share of random configurations is "mounted together" and not checked.
_ATTACHED_FRACTION = 0.98
_ATTACHED_SAMPLES = 200
_SWEEP_STEP = math.radians(1.0)  # [rad]


# --- convex pieces --------------------------------------------------------------------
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


def _hull_separation(hull: ConvexPiece, T: FloatArray, target: ConvexPiece, threshold: float) -> float:
    """:func:`separation_bound` of a link-frame ``hull`` at pose ``T`` and a target; stops
    early (returning a value > ``threshold``) once the target's planes separate them."""
    R, t = T[:3, :3], T[:3, 3]
    sep = _one_sided(target.normals, target.offsets, hull.vertices @ R.T + t)
    if sep > threshold:
        return sep
    return max(sep, _one_sided(hull.normals, hull.offsets, (target.vertices - t) @ R))


# --- sphere models ------------------------------------------------------------------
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


_CACHE_LOCK = threading.Lock()
_CACHE: weakref.WeakKeyDictionary[Any, dict[tuple[Any, ...], Any]] = weakref.WeakKeyDictionary()


def _cached(kinematics: object, key: tuple[Any, ...]) -> Any:
    with _CACHE_LOCK:
        try:
            return _CACHE.get(kinematics, {}).get(key)
        except TypeError:  # not weak-referenceable: no caching
            return None


def _store(kinematics: object, key: tuple[Any, ...], value: Any) -> None:
    with _CACHE_LOCK, contextlib.suppress(TypeError):  # not weak-referenceable: no caching
        _CACHE.setdefault(kinematics, {})[key] = value


def arm_sphere_model(kinematics: ArmKinematics, group: JointGroup) -> SphereModel:
    """The sphere model of an arm group's links (cached per kinematics object and group)."""
    key = ("spheres", group)
    model: SphereModel | None = _cached(kinematics, key)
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
    _store(kinematics, key, model)
    return model


# --- robot body and mounted pairs ------------------------------------------------------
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
    cached: tuple[ConvexPiece, ...] | None = _cached(kinematics, key)
    if cached is None:
        cached = tuple(ConvexPiece.from_vertices(h) for h in kinematics.body_hulls(torso) if len(h) > 0)
        _store(kinematics, key, cached)
    return cached


def other_arm_group(group: JointGroup) -> JointGroup:
    """The other arm of an arm group."""
    if group not in ARMS:
        raise ValueError(f"{group.value} is not an arm group")
    return ARMS[1] if group is ARMS[0] else ARMS[0]


def _finite_limits(kinematics: ArmKinematics, group: JointGroup) -> tuple[FloatArray, FloatArray]:
    """Joint limits [rad] with continuous joints bounded to [-pi, pi]."""
    lower, upper = kinematics.joint_limits(group)
    return np.where(np.isfinite(lower), lower, -math.pi), np.where(np.isfinite(upper), upper, math.pi)


def _random_poses(kinematics: ArmKinematics, group: JointGroup, torso: float, seed: int) -> list[FloatArray]:
    """Stacked link poses at ``_ATTACHED_SAMPLES`` random configurations (fixed seed)."""
    lo, hi = _finite_limits(kinematics, group)
    model = arm_sphere_model(kinematics, group)
    qs = np.random.default_rng(seed).uniform(lo, hi, size=(_ATTACHED_SAMPLES, len(lo)))
    return [model.stack_poses(kinematics.link_poses(group, q, torso)) for q in qs]


def _hull_overlaps(
    model: SphereModel, poses: FloatArray, sphere_hits: BoolArray, target_of: IntArray, targets: Sequence[ConvexPiece]
) -> BoolArray:
    """(H_arm, targets) hull overlaps, tested where a sphere pair of ``sphere_hits``
    (S, columns; column j belongs to target ``target_of[j]``) overlaps."""
    out = np.zeros((len(model.hulls), len(targets)), dtype=bool)
    s, j = np.nonzero(sphere_hits)
    for hull, target in {(int(model.hull_index[a]), int(target_of[b])) for a, b in zip(s, j, strict=True)}:
        T = poses[model.hull_link[hull]]
        out[hull, target] = _hull_separation(model.hulls[hull], T, targets[target], 0.0) <= 0.0
    return out


def body_mounted_pairs(kinematics: ArmKinematics, group: JointGroup, torso: float) -> BoolArray:
    """(H_arm, H_body) True for (arm hull, body hull) pairs that overlap in almost every
    random configuration: parts mounted on the body (the shoulder); not checked (cached)."""
    key = ("body_mounted", group, round(float(torso), 4))
    cached: BoolArray | None = _cached(kinematics, key)
    if cached is not None:
        return cached
    model = arm_sphere_model(kinematics, group)
    pieces = body_pieces(kinematics, torso)
    planes = PlaneSet.of(pieces)
    columns = np.arange(len(pieces))
    overlaps = [
        _hull_overlaps(model, poses, planes.bounds(model.world_centers(poses)) <= model.radii[:, None], columns, pieces)
        for poses in _random_poses(kinematics, group, torso, seed=1)
    ]
    mounted = np.mean(overlaps, axis=0) >= _ATTACHED_FRACTION
    mounted = np.asarray(mounted).reshape(len(model.hulls), len(pieces))
    _log.debug(
        "%s: links mounted on the body, not checked against it: %s",
        group.value,
        sorted({model.link_names[model.hull_link[i]] for i in np.flatnonzero(mounted.any(axis=1))}),
    )
    _store(kinematics, key, mounted)
    return mounted


def arms_mounted_pairs(kinematics: ArmKinematics, group: JointGroup, torso: float) -> BoolArray:
    """(H_arm, H_other) True for hull pairs of the two arms that overlap in almost every pair
    of random configurations (mounted close together); not checked (cached)."""
    key = ("arms_mounted", group, round(float(torso), 4))
    cached: BoolArray | None = _cached(kinematics, key)
    if cached is not None:
        return cached
    other = other_arm_group(group)
    mine, theirs = arm_sphere_model(kinematics, group), arm_sphere_model(kinematics, other)
    reach = mine.radii[:, None] + theirs.radii[None, :]
    overlaps = []
    for pa, pb in zip(
        _random_poses(kinematics, group, torso, seed=2), _random_poses(kinematics, other, torso, seed=3), strict=True
    ):
        dist = np.linalg.norm(mine.world_centers(pa)[:, None, :] - theirs.world_centers(pb)[None, :, :], axis=-1)
        overlaps.append(_hull_overlaps(mine, pa, dist <= reach, theirs.hull_index, theirs.world_hulls(pb)))
    mounted = np.asarray(np.mean(overlaps, axis=0) >= _ATTACHED_FRACTION)
    _store(kinematics, key, mounted)
    return mounted


def single_joint_links(kinematics: ArmKinematics, group: JointGroup, torso: float) -> dict[int, int]:
    """Links of the sphere model moved by one joint only (the shoulder pan link): link
    index -> joint index, probed by perturbing each joint at a few configurations (cached)."""
    key = ("single_joint_links", group, round(float(torso), 4))
    cached: dict[int, int] | None = _cached(kinematics, key)
    if cached is not None:
        return cached
    model = arm_sphere_model(kinematics, group)
    lo, hi = _finite_limits(kinematics, group)
    moving: list[set[int]] = [set() for _ in model.link_names]
    for q in np.random.default_rng(7).uniform(lo, hi, size=(3, len(lo))):
        base = model.stack_poses(kinematics.link_poses(group, q, torso))
        for j in range(len(q)):
            dq = q.copy()
            dq[j] += 0.3 if dq[j] + 0.3 <= hi[j] else -0.3
            moved = np.abs(model.stack_poses(kinematics.link_poses(group, dq, torso)) - base).max(axis=(1, 2)) > 1e-9
            for link in np.flatnonzero(moved):
                moving[link].add(j)
    out = {link: next(iter(joints)) for link, joints in enumerate(moving) if len(joints) == 1}
    _store(kinematics, key, out)
    return out


def single_joint_sweep(
    kinematics: ArmKinematics, group: JointGroup, torso: float, link: int, joint: int
) -> tuple[FloatArray, FloatArray]:
    """Angles [rad] every ``_SWEEP_STEP`` over a joint's range and the poses (A, 4, 4) of a
    link that only this joint moves (other joints at mid-range; cached)."""
    key = ("sweep", group, round(float(torso), 4), link, joint)
    cached: tuple[FloatArray, FloatArray] | None = _cached(kinematics, key)
    if cached is not None:
        return cached
    model = arm_sphere_model(kinematics, group)
    lo, hi = _finite_limits(kinematics, group)
    angles = np.linspace(lo[joint], hi[joint], max(2, math.ceil((hi[joint] - lo[joint]) / _SWEEP_STEP) + 1))
    q = 0.5 * (lo + hi)
    poses = []
    for angle in angles:
        q[joint] = angle
        poses.append(kinematics.link_poses(group, q, torso)[model.link_names[link]])
    out = (angles, np.array(poses))
    _store(kinematics, key, out)
    return out


# --- the checker ----------------------------------------------------------------------
def _box_arrays(boxes: Sequence[OrientedBox]) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Centres (B, 3), half sizes (B, 3), cos (B,), sin (B,) of boxes' yaw."""
    if not boxes:
        return np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0), np.zeros(0)
    centers = np.array([b.center for b in boxes], dtype=float)
    half = 0.5 * np.array([b.size for b in boxes], dtype=float)
    yaw = np.array([b.yaw for b in boxes], dtype=float)
    return centers, half, np.cos(yaw), np.sin(yaw)


@dataclass(frozen=True, eq=False)
class _JointTable:
    """Precomputed validity of the links moved by one joint, on a grid of its angle."""

    link: int
    joint: int
    lower: float  # [rad] first grid angle
    step: float  # [rad]
    valid: BoolArray  # per grid angle
    continuous: bool

    def accepts(self, q: FloatArray) -> bool:
        angle = float(q[self.joint])
        if self.continuous:
            angle = (angle + math.pi) % (2.0 * math.pi) - math.pi
        i = min(max(round((angle - self.lower) / self.step), 0), len(self.valid) - 1)
        return bool(self.valid[i])


class ArmCollisionChecker:
    """``checker(q) -> bool``: True when an arm configuration [rad] is collision free.

    Args:
        kinematics: the robot's kinematic model.
        group: the arm to check.
        torso: torso lift [m] (fixed while the arm moves).
        obstacles: boxes in the base frame that no arm link may come within ``margin`` of.
        include_body: check against the robot's base, torso and head.
        other_arm_q: the other arm's joint positions [rad], held fixed; None: not checked.
        margin: required clearance [m] to obstacles and ``touchable``.
        self_margin: required clearance [m] to the robot's body and other arm; negative
            allows that much overlap of the (over-filling) convex hulls.
        ignore_links: links that may touch ``touchable`` (e.g. the finger links that
            straddle the edge of the board being grasped); they still avoid ``obstacles``.
        touchable: boxes in the base frame that every link except ``ignore_links`` avoids.
        tolerate_self_contacts_at: a configuration [rad]; the body pieces and other-arm
            hulls that the arm touches there, or comes within ``tolerance_distance`` [m] of
            its clearance to, are not checked at all (obstacles always are). Prefer
            :meth:`escaping`, which limits this to the neighbourhood of a start posture.

    ``min_clearance(q)`` gives a lower bound of the smallest clearance [m] to the boxes;
    ``colliding_links(q)`` names the links that violate their clearance.

    Targets (boxes, then body pieces) are stacked as face planes so that the broad phase for
    all of them is one matrix product. Links moved by a single joint (the shoulder pan link)
    are checked against everything once, at construction, on a 1-degree grid of that
    joint's angle; a check then looks the answer up. No mutable state: thread-safe if the
    kinematics is.
    """

    def __init__(
        self,
        kinematics: ArmKinematics,
        group: JointGroup,
        torso: float,
        obstacles: Sequence[OrientedBox],
        *,
        include_body: bool = True,
        other_arm_q: FloatArray | None = None,
        margin: float = 0.01,
        self_margin: float = -0.04,
        ignore_links: frozenset[str] = frozenset(),
        touchable: Sequence[OrientedBox] = (),
        tolerate_self_contacts_at: FloatArray | None = None,
        tolerance_distance: float = 0.05,
    ) -> None:
        if not math.isfinite(margin) or margin < 0.0:
            raise ValueError(f"margin must be >= 0 [m], got {margin}")
        if not math.isfinite(self_margin):
            raise ValueError(f"self_margin must be finite [m], got {self_margin}")
        self._arguments = {
            "obstacles": tuple(obstacles),
            "include_body": include_body,
            "other_arm_q": None if other_arm_q is None else np.array(other_arm_q, dtype=float),
            "margin": margin,
            "self_margin": self_margin,
            "ignore_links": ignore_links,
            "touchable": tuple(touchable),
        }
        self.kinematics = kinematics
        self.group = group
        self.torso = float(torso)
        self.margin = float(margin)
        self.self_margin = float(self_margin)
        self.model = model = arm_sphere_model(kinematics, group)
        unknown = set(ignore_links) - set(model.link_names)
        if unknown:
            raise ValueError(f"ignore_links not among {group.value}'s links: {sorted(unknown)}")
        radii = model.radii[:, None]
        # Boxes (obstacles, then touchable); unchecked pairs get reach -inf.
        boxes = [*obstacles, *touchable]
        self._n_boxes = len(boxes)
        self._box_c, self._box_h, self._box_cos, self._box_sin = _box_arrays(boxes)
        targets = [ConvexPiece.box(c, h, b.yaw) for c, h, b in zip(self._box_c, self._box_h, boxes, strict=True)]
        box_reach = np.repeat(radii + self.margin, len(boxes), axis=1)
        ignored = np.array([name in ignore_links for name in model.sphere_links()], dtype=bool)
        box_reach[np.ix_(ignored, np.arange(len(obstacles), len(boxes)))] = -np.inf
        self._box_checked = np.isfinite(box_reach)
        reaches = [box_reach]
        thresholds = [self.margin] * len(boxes)
        if include_body:
            pieces = body_pieces(kinematics, self.torso)
            mounted = body_mounted_pairs(kinematics, group, self.torso)[model.hull_index]
            targets.extend(pieces)
            reaches.append(np.where(mounted, -np.inf, radii + self.self_margin))
            thresholds.extend([self.self_margin] * len(pieces))
        self._n_planar = len(targets)
        self._planes = PlaneSet.of(targets)
        self._reach = np.hstack(reaches)
        # Other arm: fixed spheres (squared reach, -inf for mounted pairs) and hulls.
        self._other_c: FloatArray | None = None
        if other_arm_q is not None:
            other = other_arm_group(group)
            theirs = arm_sphere_model(kinematics, other)
            poses = theirs.stack_poses(kinematics.link_poses(other, np.asarray(other_arm_q, dtype=float), torso))
            self._other_c = theirs.world_centers(poses)
            self._other_c2 = np.einsum("ok,ok->o", self._other_c, self._other_c)
            self._other_t_m2 = np.ascontiguousarray(-2.0 * self._other_c.T)
            self._other_h = np.ascontiguousarray(np.r_[self._other_t_m2, self._other_c2[None, :]])
            self._other_hull = theirs.hull_index
            targets.extend(theirs.world_hulls(poses))
            thresholds.extend([self.self_margin] * len(theirs.hulls))
            mounted = arms_mounted_pairs(kinematics, group, self.torso)[np.ix_(model.hull_index, theirs.hull_index)]
            reach = np.maximum(radii + theirs.radii[None, :] + self.self_margin, 0.0)
            self._other_reach2 = np.where(mounted, -np.inf, reach**2)
        self._targets = tuple(targets)
        self._thresholds = np.array(thresholds, dtype=float)
        self.tolerated: tuple[int, ...] = ()  # indices of tolerated targets
        if tolerate_self_contacts_at is not None:
            self._tolerate_self_contacts(np.asarray(tolerate_self_contacts_at, dtype=float), tolerance_distance)
        self._tables = self._single_joint_tables()
        if self._other_c is not None:
            self._other_reach2_1 = self._other_reach2 + 1.0  # for homogeneous centres

    # --- construction ---------------------------------------------------------------
    def _tolerate_self_contacts(self, q: FloatArray, distance: float) -> None:
        """Stop checking the body pieces and other-arm hulls that the arm comes within
        ``distance`` [m] of its clearance to at ``q`` (for every link: an arm tucked
        against the other one needs all of its links to get out)."""
        poses = self._poses(q)
        targets = sorted(
            {
                target
                for hull, target in self._candidate_pairs(self.model.world_centers(poses), slack=distance)
                if target >= self._n_boxes
                and self._pair_separation(poses, hull, target, distance) <= self._thresholds[target] + distance
            }
        )
        for target in targets:
            if target < self._n_planar:
                self._reach[:, target] = -np.inf
            else:
                self._other_reach2[:, self._other_hull == target - self._n_planar] = -np.inf
        self.tolerated = tuple(targets)
        if targets:
            _log.info(
                "%s: not checking %d body pieces and %d other-arm hulls that it touches at the start",
                self.group.value,
                sum(t < self._n_planar for t in targets),
                sum(t >= self._n_planar for t in targets),
            )

    def _single_joint_tables(self) -> tuple[_JointTable, ...]:
        """Sweep each single-joint link over its joint's range, then take its spheres out of
        the per-check broad phase. A grid sample stands for angles up to half a step away,
        so the clearance it needs grows by what a hull vertex moves in half a step (URDF
        joint axes pass through the child link's origin). The body part of a table depends
        on the robot only and is cached."""
        model = self.model
        lower, upper = self.kinematics.joint_limits(self.group)
        n_body = self._n_planar - self._n_boxes
        box_columns = np.arange(self._n_planar) < self._n_boxes
        tables = []
        for link, joint in single_joint_links(self.kinematics, self.group, self.torso).items():
            angles, poses = single_joint_sweep(self.kinematics, self.group, self.torso, link, joint)
            spheres = np.flatnonzero(model.link_index == link)
            hulls = np.unique(model.hull_index[spheres])
            slack = 0.5 * _SWEEP_STEP * max(float(np.linalg.norm(model.hulls[h].vertices, axis=1).max()) for h in hulls)
            valid = self._sweep_valid(spheres, poses, box_columns, True, slack)
            if n_body:
                key = (
                    "body_table",
                    self.group,
                    round(self.torso, 4),
                    round(self.self_margin, 4),
                    link,
                    tuple(t - self._n_boxes for t in self.tolerated if t < self._n_planar),
                )
                body_valid: BoolArray | None = _cached(self.kinematics, key)
                if body_valid is None:
                    body_valid = self._sweep_valid(spheres, poses, ~box_columns, False, slack)
                    _store(self.kinematics, key, body_valid)
                valid = valid & body_valid
            continuous = not (math.isfinite(lower[joint]) and math.isfinite(upper[joint]))
            step = float(angles[1] - angles[0])
            tables.append(_JointTable(link, joint, float(angles[0]), step, valid, continuous))
            _log.debug(
                "%s: %s tabulated over joint %d: valid at %d of %d angles",
                self.group.value,
                model.link_names[link],
                joint,
                int(valid.sum()),
                len(valid),
            )
        for table in tables:
            spheres = np.flatnonzero(model.link_index == table.link)
            self._reach[spheres] = -np.inf
            if self._other_c is not None:
                self._other_reach2[spheres] = -np.inf
        return tuple(tables)

    def _sweep_valid(
        self, spheres: IntArray, link_poses: FloatArray, planar_columns: BoolArray, use_other: bool, slack: float
    ) -> BoolArray:
        """(A,) whether the link carrying ``spheres`` keeps its clearances (+ ``slack``) at
        each of its poses (A, 4, 4), against the planar targets selected by
        ``planar_columns`` and, if ``use_other``, the other arm."""
        model = self.model
        n_angles, k = len(link_poses), len(spheres)
        c = np.swapaxes(link_poses[:, :3, :] @ model._centers_h_t[:, spheres], 1, 2).reshape(-1, 3)
        row_sphere = np.tile(spheres, n_angles)
        row_angle = np.repeat(np.arange(n_angles), k)
        angle_list: list[IntArray] = []
        target_list: list[IntArray] = []
        if self._n_planar and planar_columns.any():
            reach = np.tile(np.where(planar_columns, self._reach[spheres], -np.inf) + slack, (n_angles, 1))
            r, t = np.nonzero(self._planes.bounds(c) <= reach)
            r, t = self._exact_box_hits(c, r, t, reach)
            angle_list.append(row_angle[r])
            target_list.append(model.hull_index[row_sphere[r]] * len(self._targets) + t)
        if use_other and self._other_c is not None:
            reach2 = self._other_reach2[spheres]
            reach2 = np.where(np.isfinite(reach2), (np.sqrt(np.maximum(reach2, 0.0)) + slack) ** 2, reach2)
            d2 = np.sum((c[:, None, :] - self._other_c[None, :, :]) ** 2, axis=-1)
            r, o = np.nonzero(d2 <= np.tile(reach2, (n_angles, 1)))
            angle_list.append(row_angle[r])
            target_list.append(
                model.hull_index[row_sphere[r]] * len(self._targets) + self._other_hull[o] + self._n_planar
            )
        valid = np.ones(n_angles, dtype=bool)
        if not angle_list:
            return valid
        triples = np.unique(np.c_[np.concatenate(angle_list), np.concatenate(target_list)], axis=0)
        for angle, key in triples.tolist():
            if not valid[angle]:
                continue
            hull, target = divmod(key, len(self._targets))
            threshold = self._thresholds[target] + slack
            if _hull_separation(model.hulls[hull], link_poses[angle], self._targets[target], threshold) <= threshold:
                valid[angle] = False
        return valid

    # --- phases -------------------------------------------------------------------
    def _poses(self, q: FloatArray) -> FloatArray:
        return self.model.stack_poses(self.kinematics.link_poses(self.group, np.asarray(q, dtype=float), self.torso))

    def sphere_centers(self, q: FloatArray) -> FloatArray:
        """(S, 3) sphere centres [m] of the arm at ``q`` [rad], base frame."""
        return self.model.world_centers(self._poses(q))

    def _exact_box_hits(
        self, c: FloatArray, rows: IntArray, targets: IntArray, reach: FloatArray
    ) -> tuple[IntArray, IntArray]:
        """The (sphere row, target) hits of the plane bounds, less those on boxes whose exact
        distance exceeds the reach (plane bounds are loose near box edges)."""
        box = np.flatnonzero(targets < self._n_boxes)
        if not len(box):
            return rows, targets
        far = self._box_distances(c[rows[box]], targets[box]) > reach[rows[box], targets[box]]
        keep = np.ones(len(rows), dtype=bool)
        keep[box[far]] = False
        return rows[keep], targets[keep]

    def _box_distances(self, c: FloatArray, boxes: IntArray) -> FloatArray:
        """Signed distance [m] of each point of ``c`` (K, 3) to box ``boxes`` (K,)."""
        d = c - self._box_c[boxes]
        cos, sin = self._box_cos[boxes], self._box_sin[boxes]
        local = np.stack([cos * d[:, 0] + sin * d[:, 1], -sin * d[:, 0] + cos * d[:, 1], d[:, 2]], axis=1)
        excess = np.abs(local) - self._box_h[boxes]
        return np.asarray(np.linalg.norm(np.maximum(excess, 0.0), axis=1) + np.minimum(excess.max(axis=1), 0.0))

    def _candidate_pairs(self, c: FloatArray, slack: float = 0.0) -> list[tuple[int, int]]:
        """(arm hull, target) pairs whose spheres (centres ``c``, (S, 3)) come within their
        clearance (+ ``slack``): plane bounds first, exact sphere-box distance for the boxes
        among them (broad phase)."""
        s_list: list[IntArray] = []
        t_list: list[IntArray] = []
        if self._n_planar:
            reach = self._reach + slack
            hit = self._planes.bounds(c) <= reach
            if hit.any():
                s, t = np.nonzero(hit)
                s, t = self._exact_box_hits(c, s, t, reach)
                s_list.append(s)
                t_list.append(t)
        if self._other_c is not None:
            d2 = np.einsum("sk,sk->s", c, c)[:, None] + (c @ self._other_t_m2 + self._other_c2)
            reach2 = self._other_reach2
            if slack:
                reach2 = np.where(reach2 >= 0.0, (np.sqrt(np.maximum(reach2, 0.0)) + slack) ** 2, reach2)
            hit = d2 <= reach2
            if hit.any():
                s, o = np.nonzero(hit)
                s_list.append(s)
                t_list.append(self._other_hull[o] + self._n_planar)
        if not s_list:
            return []
        s_all = np.concatenate(s_list)
        n = len(self._targets)
        keys = np.unique(self.model.hull_index[s_all] * n + np.concatenate(t_list))
        return [divmod(int(k), n) for k in keys]

    def _pair_separation(self, poses: FloatArray, hull: int, target: int, slack: float = 0.0) -> float:
        T = poses[self.model.hull_link[hull]]
        return _hull_separation(self.model.hulls[hull], T, self._targets[target], self._thresholds[target] + slack)

    def _failures(self, q: FloatArray, first_only: bool) -> list[int]:
        """Hulls violating their clearance at ``q`` (only the first found if ``first_only``)."""
        bad = []
        for table in self._tables:
            if not table.accepts(q):
                bad.extend(np.flatnonzero(self.model.hull_link == table.link).tolist())
                if first_only:
                    return bad
        poses = self._poses(q)
        for hull, target in self._candidate_pairs(self.model.world_centers(poses)):
            if self._pair_separation(poses, hull, target) <= self._thresholds[target]:
                bad.append(hull)
                if first_only:
                    return bad
        return bad

    # --- queries ------------------------------------------------------------------
    def __call__(self, q: FloatArray) -> bool:
        for table in self._tables:
            if not table.accepts(q):
                return False
        poses = self._poses(q)
        ch = self.model.world_centers_h(poses)
        # Fast path: no sphere comes near anything.
        near = bool(self._n_planar) and bool(np.any(self._planes.bounds(ch) <= self._reach))
        if not near and self._other_c is not None:
            d2 = (ch @ self._other_h) + np.einsum("sk,sk->s", ch, ch)[:, None]  # |c - o|^2 + 1
            near = bool(np.any(d2 <= self._other_reach2_1))
        if not near:
            return True
        c = ch[:, :3]
        for hull, target in self._candidate_pairs(c):
            if self._pair_separation(poses, hull, target) <= self._thresholds[target]:
                return False
        return True

    def escaping(self, start_q: FloatArray, *, radius: float = 1.0, tolerance_distance: float = 0.05) -> Validity:
        """A validity function for leaving ``start_q``: this checker, except within
        ``radius`` [rad] (largest joint difference) of ``start_q``, where the body pieces and
        other-arm hulls that the arm touches or nearly touches (within
        ``tolerance_distance`` [m] of its clearance) at ``start_q`` are not checked.

        The convex hulls over-fill the robot's concave meshes, so a posture nested against
        the robot itself (the tuck: the left hand under the right shoulder's hull) can be
        a near-trap for the planner or even invalid. Obstacles are always checked. Returns
        this checker itself when nothing is near at ``start_q``.
        """
        start = np.asarray(start_q, dtype=float)
        tolerant = ArmCollisionChecker(
            self.kinematics,
            self.group,
            self.torso,
            tolerate_self_contacts_at=start,
            tolerance_distance=tolerance_distance,
            **self._arguments,  # type: ignore[arg-type]
        )
        if not tolerant.tolerated:
            return self
        return _StartEscape(self, tolerant, start, radius)

    def colliding_links(self, q: FloatArray) -> list[str]:
        """Names of the links that violate their clearance at ``q`` [rad] (for messages)."""
        return sorted({self.model.link_names[self.model.hull_link[h]] for h in self._failures(q, first_only=False)})

    def min_clearance(self, q: FloatArray) -> float:
        """A lower bound of the smallest clearance [m] of the arm at ``q`` [rad] to the
        boxes (``touchable`` included, except for ``ignore_links``): <= 0 when touching,
        inf without boxes. Spheres bound it; hulls refine the pairs closer than
        ``margin``, so ``min_clearance(q) > margin`` agrees with the box part of
        ``checker(q)`` (single-joint links included here with their exact poses)."""
        if not self._n_boxes:
            return math.inf
        poses = self._poses(q)
        c = self.model.world_centers(poses)
        s, b = np.meshgrid(np.arange(len(c)), np.arange(self._n_boxes), indexing="ij")
        gap = self._box_distances(c[s.ravel()], b.ravel()).reshape(s.shape) - self.model.radii[:, None]
        gap = np.where(self._box_checked, gap, np.inf)
        bounds = np.minimum.reduceat(gap, self.model.hull_starts, axis=0)  # (H_arm, B)
        for hull, box in zip(*np.nonzero(bounds <= self.margin), strict=True):
            T = poses[self.model.hull_link[hull]]
            sep = _hull_separation(self.model.hulls[hull], T, self._targets[box], math.inf)
            bounds[hull, box] = max(bounds[hull, box], sep)
        return float(bounds.min())


class _StartEscape:
    """Valid where the strict checker says so, or near the start where the tolerant one does."""

    def __init__(
        self, strict: ArmCollisionChecker, tolerant: ArmCollisionChecker, start: FloatArray, radius: float
    ) -> None:
        self.strict, self.tolerant, self.start, self.radius = strict, tolerant, start, radius

    def __call__(self, q: FloatArray) -> bool:
        if self.strict(q):
            return True
        near = float(np.max(np.abs(np.asarray(q, dtype=float) - self.start))) <= self.radius
        return near and self.tolerant(q)
