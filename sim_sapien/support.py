"""Has the robot fallen? Ground truth for ending and scoring a run, never an input to decisions.

Two checks:

* **The fall (physical).** The base stands on its wheels (:mod:`sim_sapien.base_wheels`)
  with free z / roll / pitch joints, so a wheel over an open hole drops and the base tips.
  The robot has fallen when the base tilts more than :data:`FALL_TILT_DEG` from upright or
  its ``base_footprint`` sinks more than :data:`FALL_DROP` below the floor (z = 0).
* **The caster ray-cast (a second opinion).** A ray straight down along each caster's
  steering axis (``*_caster_rotation_link``), starting just under the caster's wheels (the
  ray must not hit the robot's own wheel spheres). A caster is supported when the ray hits
  something within :data:`SUPPORT_TOLERANCE` below the floor plane; the robot is supported
  when its whole-body centre of mass lies inside the polygon of supported casters.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import sapien

from bt_envtool.geometry import FloatArray, points_in_convex_polygon
from bt_envtool.robot_model import PR2_BASE
from sim_sapien.pr2 import CASTER_LINKS, PR2
from sim_sapien.pr2_description import WHEEL_RADIUS

SUPPORT_TOLERANCE = 0.03  # [m] below z = 0
FALL_TILT_DEG = 10.0  # [deg]
FALL_DROP = 0.05  # [m] below the floor
# Under a caster's axis its two wheel spheres (0.049 m either side) reach down to
# WHEEL_RADIUS - this below the axle; the ray starts 3 mm lower still.
_RAY_BELOW_AXLE = math.sqrt(WHEEL_RADIUS**2 - PR2_BASE.wheel_offset**2) + 0.003  # [m]


@dataclass(frozen=True)
class SupportState:
    supported: bool
    casters_supported: tuple[bool, ...]
    center_of_mass: FloatArray  # world xyz [m]
    hit_names: tuple[str, ...]


@dataclass(frozen=True)
class BaseAttitude:
    """The base's true height and tilt (simulator ground truth).

    Attributes:
        z: height of ``base_footprint`` above the floor plane [m] (0 on the floor, about
            0.03 on a 3 cm board, negative when sinking into a hole).
        tilt: angle between the base's up axis and the world's [rad].
    """

    z: float
    tilt: float

    @property
    def tilt_deg(self) -> float:
        return math.degrees(self.tilt)

    def fall(self) -> str | None:
        """Why the robot has fallen (a phrase), or None while it stands."""
        if self.tilt_deg > FALL_TILT_DEG:
            return f"the base tilted {self.tilt_deg:.1f} deg (more than {FALL_TILT_DEG:.0f})"
        if self.z < -FALL_DROP:
            return f"the base sank {100 * -self.z:.1f} cm below the floor (more than {100 * FALL_DROP:.0f})"
        return None


def base_attitude(pr2: PR2) -> BaseAttitude:
    m = pr2.links["base_footprint"].entity_pose.to_transformation_matrix()
    return BaseAttitude(float(m[2, 3]), math.acos(float(np.clip(m[2, 2], -1.0, 1.0))))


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
    """The caster ray-cast check (see the module docstring)."""
    system = scene.physx_system
    supported, names, points = [], [], []
    for name in CASTER_LINKS:
        p = np.asarray(pr2.links[name].entity_pose.p, dtype=float)
        start_z = p[2] - _RAY_BELOW_AXLE
        reach = start_z + SUPPORT_TOLERANCE
        hit = None
        if reach > 0.0:
            origin = np.array([p[0], p[1], start_z], dtype=np.float32)
            hit = system.raycast(origin, np.array([0, 0, -1], dtype=np.float32), reach)
        ok = hit is not None
        supported.append(ok)
        names.append(hit.component.entity.name if hit is not None else "")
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
