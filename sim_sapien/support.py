"""The fall check: does the robot stand on something?

A ray straight down from each caster (``*_caster_rotation_link``) starts at z = 0.045 m
(below the base collision at 0.051 m, above a 3 cm board). A caster is supported when it
hits something within ``support_tolerance`` below the floor plane; the robot is supported
when its whole-body centre of mass lies inside the polygon of supported casters. This is
ground truth for ending a run with outcome ``fell``, never an input to decisions.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import sapien

from bt_envtool.geometry import FloatArray, points_in_convex_polygon
from sim_sapien.pr2 import CASTER_LINKS, PR2

RAY_START_Z = 0.045  # [m]
SUPPORT_TOLERANCE = 0.03  # [m] below z = 0


@dataclass(frozen=True)
class SupportState:
    supported: bool
    casters_supported: tuple[bool, ...]
    center_of_mass: FloatArray  # world xyz [m]
    hit_names: tuple[str, ...]


def center_of_mass(pr2: PR2) -> FloatArray:
    total, acc = 0.0, np.zeros(3)
    for link in pr2.articulation.links:
        m = float(link.mass)
        if m <= 0:
            continue
        pose = link.entity_pose * link.cmass_local_pose
        acc += m * np.asarray(pose.p, dtype=float)
        total += m
    return acc / max(total, 1e-9)


def check_support(scene: sapien.Scene, pr2: PR2) -> SupportState:
    system = scene.physx_system
    supported, names, points = [], [], []
    for name in CASTER_LINKS:
        p = np.asarray(pr2.links[name].entity_pose.p, dtype=float)
        origin = np.array([p[0], p[1], RAY_START_Z], dtype=np.float32)
        hit = system.raycast(origin, np.array([0, 0, -1], dtype=np.float32), RAY_START_Z + SUPPORT_TOLERANCE)
        ok = hit is not None
        supported.append(ok)
        names.append(hit.component.entity.name if ok else "")
        if ok:
            points.append(p[:2])
    com = center_of_mass(pr2)
    inside = len(points) >= 3 and bool(points_in_convex_polygon(com[:2], _hull(np.array(points)))[0])
    return SupportState(inside, tuple(supported), com, tuple(names))


def _hull(points: FloatArray) -> FloatArray:
    """Convex hull of a few 2-D points (counter-clockwise)."""
    c = points.mean(axis=0)
    order = np.argsort(np.arctan2(points[:, 1] - c[1], points[:, 0] - c[0]))
    return points[order]
