"""Which arm-link pairs an arm collision checker need not test every time.

* Links mounted on the body (the shoulder) overlap it in every configuration; such (link,
  body hull) pairs (:func:`body_mounted_pairs`) and (link, other-arm link) pairs
  (:func:`arms_mounted_pairs`) are found once by sampling random configurations and are
  not checked.
* A link moved by one joint only (:func:`single_joint_links`: the PR2's shoulder pan link,
  whose hull is large and whose spheres are fat) is checked once per checker on a
  1-degree grid of that joint (:func:`single_joint_sweep`) and looked up afterwards.

Everything here is cached per kinematics object.

Units: metres, radians. Frame: the robot's base frame.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from bt_envtool.geometry import BoolArray, FloatArray, IntArray
from bt_envtool.robot import ARMS, ArmKinematics, JointGroup
from bt_envtool.skills.manipulation.arm_spheres import SphereModel, arm_sphere_model
from bt_envtool.skills.manipulation.convex_pieces import ConvexPiece, PlaneSet, body_pieces, hull_separation
from bt_envtool.skills.manipulation.kinematics_cache import cache_get, cache_put

_log = logging.getLogger(__name__)


# A (link hull, body hull) or (link hull, other-arm hull) pair that overlaps in at least
# this share of random configurations is "mounted together" and not checked.
_ATTACHED_FRACTION = 0.98
_ATTACHED_SAMPLES = 200
SWEEP_STEP = math.radians(1.0)  # [rad]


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
        out[hull, target] = hull_separation(model.hulls[hull], T, targets[target], 0.0) <= 0.0
    return out


def body_mounted_pairs(kinematics: ArmKinematics, group: JointGroup, torso: float) -> BoolArray:
    """(H_arm, H_body) True for (arm hull, body hull) pairs that overlap in almost every
    random configuration: parts mounted on the body (the shoulder); not checked (cached)."""
    key = ("body_mounted", group, round(float(torso), 4))
    cached: BoolArray | None = cache_get(kinematics, key)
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
    cache_put(kinematics, key, mounted)
    return mounted


def arms_mounted_pairs(kinematics: ArmKinematics, group: JointGroup, torso: float) -> BoolArray:
    """(H_arm, H_other) True for hull pairs of the two arms that overlap in almost every pair
    of random configurations (mounted close together); not checked (cached)."""
    key = ("arms_mounted", group, round(float(torso), 4))
    cached: BoolArray | None = cache_get(kinematics, key)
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
    cache_put(kinematics, key, mounted)
    return mounted


def single_joint_links(kinematics: ArmKinematics, group: JointGroup, torso: float) -> dict[int, int]:
    """Links of the sphere model moved by one joint only (the shoulder pan link): link
    index -> joint index, probed by perturbing each joint at a few configurations (cached)."""
    key = ("single_joint_links", group, round(float(torso), 4))
    cached: dict[int, int] | None = cache_get(kinematics, key)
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
    cache_put(kinematics, key, out)
    return out


def single_joint_sweep(
    kinematics: ArmKinematics, group: JointGroup, torso: float, link: int, joint: int
) -> tuple[FloatArray, FloatArray]:
    """Angles [rad] every ``SWEEP_STEP`` over a joint's range and the poses (A, 4, 4) of a
    link that only this joint moves (other joints at mid-range; cached)."""
    key = ("sweep", group, round(float(torso), 4), link, joint)
    cached: tuple[FloatArray, FloatArray] | None = cache_get(kinematics, key)
    if cached is not None:
        return cached
    model = arm_sphere_model(kinematics, group)
    lo, hi = _finite_limits(kinematics, group)
    angles = np.linspace(lo[joint], hi[joint], max(2, math.ceil((hi[joint] - lo[joint]) / SWEEP_STEP) + 1))
    q = 0.5 * (lo + hi)
    poses = []
    for angle in angles:
        q[joint] = angle
        poses.append(kinematics.link_poses(group, q, torso)[model.link_names[link]])
    out = (angles, np.array(poses))
    cache_put(kinematics, key, out)
    return out


@dataclass(frozen=True, eq=False)
class JointTable:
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
