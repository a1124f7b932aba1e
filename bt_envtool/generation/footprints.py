"""The PR2's physical outline, bare and carrying a board, as the fairness checks use it.

The shapes are the robot's real size, not any planner's inflated model:

* the base body, a ``PR2_BASE.body_length`` x ``body_width`` (0.668 m) square;
* a carried board, held by its near end ahead of the base as the project's grasp does it
  (:mod:`bt_envtool.skills.manipulation.grasp_geometry`): its near edge ``standoff`` ahead
  of the base centre, its length along the base's x; the hands outside its side edges, as
  :func:`~bt_envtool.skills.navigation.carry_planning.load_polygon` draws it. The standoff
  is :data:`STANDOFF` unless said otherwise: the farthest the robot may choose
  (``ReachConfig.standoffs``; 0.38 m for most boards, more for one resting high, by the
  arms' reach: :func:`~bt_envtool.skills.manipulation.grasp_reach.choose_standoff`), so
  that a building drawn fair is fair whichever the robot takes. With the nominal 0.38 m, a
  side room was drawn fair whose 0.86 m board, resting at 0.57 m, the robot holds 0.46 m
  ahead, 8 cm longer, and then cannot carry out of it (gen_s1_0012).

Moves are checked by what they sweep: a straight move at a fixed heading sweeps the convex
hull of the start and end outlines (exact for a convex outline); a turn sweeps a disc
around its centre. Units: metres, radians; poses are base-centre (x, y) and heading.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from shapely.geometry import MultiPoint, Point, Polygon

from bt_envtool.geometry import FloatArray, Pose2D, rectangle_corners
from bt_envtool.robot_model import PR2_BASE
from bt_envtool.scenario import SceneObject, Vec2
from bt_envtool.skills.manipulation.grasp_geometry import GraspConfig
from bt_envtool.skills.manipulation.grasp_reach import ReachConfig
from bt_envtool.skills.navigation.carry_planning import load_polygon

GRASP = GraspConfig()
STANDOFF = max(ReachConfig().standoffs)  # [m] base centre to the held board's near edge
BASE_HALF = (PR2_BASE.body_length / 2, PR2_BASE.body_width / 2)


def unit(yaw: float) -> FloatArray:
    return np.array([math.cos(yaw), math.sin(yaw)])


def placed(local: FloatArray, xy: tuple[float, float] | FloatArray, yaw: float) -> Polygon:
    """A base-frame outline ``local`` (N, 2) placed at base pose (``xy``, ``yaw``)."""
    return Polygon(Pose2D(float(xy[0]), float(xy[1]), yaw).to_world(local))


def swept(local: FloatArray, a: FloatArray, b: FloatArray, yaw: float) -> Polygon:
    """What the outline sweeps moving straight from ``a`` to ``b`` at heading ``yaw``."""
    pa, pb = (
        Pose2D(float(a[0]), float(a[1]), yaw).to_world(local),
        Pose2D(float(b[0]), float(b[1]), yaw).to_world(local),
    )
    hull = MultiPoint(np.vstack([pa, pb])).convex_hull
    return hull if isinstance(hull, Polygon) else Polygon(pa)


def disc(centre: tuple[float, float] | FloatArray, radius: float) -> Polygon:
    return Point(float(centre[0]), float(centre[1])).buffer(radius, quad_segs=16)


BASE_LOCAL = rectangle_corners((0.0, 0.0), (PR2_BASE.body_length, PR2_BASE.body_width), 0.0)


@dataclass(frozen=True)
class BoardAxis:
    """A board's top face as the grasp sees it: length >= width, ``yaw`` along the length."""

    centre: Vec2
    yaw: float
    length: float
    width: float
    standoff: float = STANDOFF

    @classmethod
    def of(cls, obj: SceneObject, standoff: float = STANDOFF) -> BoardAxis:
        sx, sy = obj.size[0], obj.size[1]
        yaw = obj.pose[3] if sx >= sy else obj.pose[3] + math.pi / 2
        return cls((obj.pose[0], obj.pose[1]), yaw, max(sx, sy), min(sx, sy), standoff)

    def stance(self, heading: float) -> FloatArray:
        """Base centre [m] for grasping at heading ``heading`` (one of the two along the
        length): ``standoff`` behind the near edge, as ``grasp_stance`` puts it."""
        return np.asarray(self.centre) - (self.standoff + self.length / 2) * unit(heading)

    def headings(self) -> tuple[float, float]:
        return (self.yaw, self.yaw + math.pi)


@dataclass(frozen=True)
class Carry:
    """The robot carrying a ``length`` x ``width`` board by its near end [m], ``standoff``
    [m] ahead of the base centre."""

    length: float
    width: float
    standoff: float = STANDOFF

    @cached_property
    def load(self) -> FloatArray:
        """The board and hands (base frame)."""
        return load_polygon(self.length, self.width, self.standoff + self.length / 2)

    @property
    def front(self) -> float:
        """x of the board's far edge ahead of the base centre [m]."""
        return self.standoff + self.length

    @property
    def half_width(self) -> float:
        """Half the loaded robot's width across its heading [m]."""
        return max(BASE_HALF[1], float(np.max(np.abs(self.load[:, 1]))))

    @property
    def length_along(self) -> float:
        """The loaded robot's extent along its heading, base back to board tip [m]."""
        return self.front + BASE_HALF[0]

    @property
    def middle(self) -> float:
        """x of the centre of that extent, ahead of the base centre [m]."""
        return (self.front - BASE_HALF[0]) / 2

    def _reach(self, x0: float, corners: FloatArray | None = None) -> float:
        pts = np.vstack([BASE_LOCAL, self.load]) if corners is None else corners
        return float(np.max(np.hypot(pts[:, 0] - x0, pts[:, 1])))

    @property
    def turn_radius(self) -> float:
        """Radius [m] of the disc swept turning on the spot about the base centre."""
        return self._reach(0.0)

    @property
    def pivot_radius(self) -> float:
        """Radius [m] of the disc swept turning about :attr:`middle` (the holonomic PR2
        base can turn about any point)."""
        return self._reach(self.middle)

    @property
    def pivot_base_radius(self) -> float:
        """Radius [m] of the disc the base alone sweeps turning about :attr:`middle`."""
        return self._reach(self.middle, BASE_LOCAL)

    def drop_base(self, centre: FloatArray, heading: float) -> FloatArray:
        """Base centre [m] that holds the board centred on ``centre`` at ``heading``."""
        return np.asarray(centre, dtype=float) - (self.standoff + self.length / 2) * unit(heading)
