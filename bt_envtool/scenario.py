"""The scenario model: what the simulator builds and what the robot is told beforehand.

Follows ``shared/scenario-format.md`` (version 1). Everything under :class:`StaticMap`
is known to the robot a priori; everything under :class:`UnknownWorld` exists in the
simulated world only and must never be handed to the robot's decision making, nor must
the ``faults`` the world injects (:mod:`bt_envtool.faults`).

Units: metres, radians, kilograms. Frame: world, x/y on the floor, z up.

The loader (:func:`load_scenario`) lives in :mod:`bt_envtool.scenario_loader`; this module
is only the typed model so that every layer can import it cheaply.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from bt_envtool.faults import FaultSpec

Vec2 = tuple[float, float]
Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class Wall:
    """A static wall segment from ``start`` to ``end`` [m], ``thickness`` [m] wide."""

    start: Vec2
    end: Vec2
    thickness: float = 0.1


@dataclass(frozen=True)
class MapBox:
    """Static furniture in the map: a box centred at ``center`` [m] on the floor."""

    center: Vec2
    size: Vec3  # x, y, z extents [m]
    yaw: float = 0.0


@dataclass(frozen=True)
class StaticMap:
    """The static building, known to the robot (the paper's SLAM map)."""

    size: Vec2  # floor covers [0, sx] x [0, sy] [m]
    walls: tuple[Wall, ...]
    resolution: float = 0.05  # occupancy-grid cell size [m]
    wall_height: float = 1.2  # [m]
    boxes: tuple[MapBox, ...] = ()


@dataclass(frozen=True)
class RobotStart:
    """Where the robot starts: base x, y [m], yaw [rad], and torso lift [m]."""

    x: float
    y: float
    yaw: float = 0.0
    torso: float = 0.0


@dataclass(frozen=True)
class Goal:
    """Where the base centre must get to, within ``tolerance`` [m]."""

    position: Vec2
    tolerance: float = 0.3


@dataclass(frozen=True)
class Hole:
    """An opening in the floor over a closed pit ``depth`` [m] deep. Convex polygon [m]."""

    polygon: tuple[Vec2, ...]
    depth: float = 1.0


@dataclass(frozen=True)
class Spill:
    """Slippery liquid on the floor. Convex polygon [m]; friction coefficient; RGB colour."""

    polygon: tuple[Vec2, ...]
    friction: float = 0.02
    color: Vec3 = (0.08, 0.07, 0.03)


@dataclass(frozen=True)
class SceneObject:
    """A loose box in the world.

    ``pose`` is x, y, z of the bottom face centre [m] and yaw [rad]; ``size`` the x, y, z
    extents [m] in the object's own frame.
    """

    name: str
    size: Vec3
    pose: tuple[float, float, float, float]
    shape: str = "box"
    mass: float = 2.0  # [kg], ignored when static
    friction: float = 1.0
    color: Vec3 = (0.70, 0.55, 0.35)
    static: bool = False


@dataclass(frozen=True)
class UnknownWorld:
    """Present in the world, absent from the map: discovered with the head camera only."""

    holes: tuple[Hole, ...] = ()
    spills: tuple[Spill, ...] = ()
    objects: tuple[SceneObject, ...] = ()


@dataclass(frozen=True)
class Scenario:
    """One scenario file, validated."""

    name: str
    map: StaticMap
    robot: RobotStart
    goal: Goal
    unknown: UnknownWorld = field(default_factory=UnknownWorld)
    seed: int = 0
    description: str = ""
    format: int = 1
    source: str = "<memory>"  # the file it was loaded from, for messages
    faults: tuple[FaultSpec, ...] = ()  # injected by the world, never told to the robot
