"""Inverse affordance mapping (paper III-B, IV-C): from an obstruction the relaxed plan
must cross to the properties any object that resolves it must have.

The relaxed plan says which obstruction blocks the robot and where its path crosses it
(:class:`~bt_envtool.skills.navigation.relaxed_planner.Violation`: the first and last base
configurations whose wheel-support disc overlaps it). The crossing direction ``u`` runs
from ``entry_xy`` to ``exit_xy``; the crossing line is the line through them.

What the object must span (``crossing_length``): the extent along ``u`` of the part of the
obstruction polygon inside the *wheel lane*, the strip of width ``wheel_track +
2 width_margin`` centred on the crossing line. Every wheel rolls inside that lane, so the
object has to span the obstruction along each line a wheel follows, not only along the
centre line. When the polygon's edges cross the lane at right angles (a rectangular hole
crossed square-on) this equals the chord along the crossing line; for a slanted edge it is
longer by what the slant adds across the lane, which the chord would miss (a board of
chord length would leave one wheel over the hole). The projection extent of the whole
polygon is not used: it would demand the hole's full diagonal length for a long hole
crossed at its narrow part. The object's centre (``crossing_pose``) is the midpoint of
that extent on the crossing line (the chord's midpoint in the square-on case), its yaw the
crossing direction.

The per-class rules live in :data:`OBSTRUCTION_RULES` (one entry per obstruction kind):

=======  ================================================  =====================  =========
kind     min_length (along the crossing)                   min_width (across)     flat top
=======  ================================================  =====================  =========
hole     crossing_length + 2 bearing_margin: the object    wheel_track +          required
         must rest on firm floor beyond both edges         2 width_margin
spill    crossing_length + 2 spill_margin: it lies on the  wheel_track +          not
         floor and only has to cover the spill; the margin  2 width_margin         required
         absorbs drop placement error
=======  ================================================  =====================  =========

Limits common to all kinds come from :class:`AffordanceConfig`: the thickness the grippers
can pinch, the footprint and mass both arms can carry.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from types import MappingProxyType

import numpy as np

from bt_envtool.geometry import FloatArray, Pose2D, polygon_area
from bt_envtool.robot_model import PR2_BASE
from bt_envtool.skills.navigation.relaxed_planner import Violation

_AREA_EPS = 1e-9  # [m^2] below this a polygon is degenerate
_TOL = 1e-9  # [m], [kg]: limits are inclusive up to rounding


@dataclass(frozen=True)
class ObstructionInfo:
    """A detected ground obstruction.

    Attributes:
        id: its id in the costmap's obstruction layer.
        kind: its class, a key of :data:`OBSTRUCTION_RULES` (``"hole"``, ``"spill"``).
        polygon: its outline on the floor, (x, y) [m] in the world frame, either winding.
    """

    id: int
    kind: str
    polygon: tuple[tuple[float, float], ...]


@dataclass(frozen=True)
class AffordanceConfig:
    """Margins and robot limits of the mapping.

    Attributes:
        bearing_margin: floor [m] a bridging object must rest on beyond each hole edge.
        width_margin: extra width [m] each side of the wheel track (lateral placement error).
        spill_margin: extra length [m] each side of a spill a cover must reach.
        max_thickness: the thickest edge [m] the PR2 grippers can pinch.
        max_length: the longest object [m] both arms can carry across the front of the base
            (arbitrary but plausible: about twice the base length).
        max_width: the deepest object [m] both arms can carry (about the arms' reach forward).
        max_mass: the heaviest object [kg] both arms can lift.
        assumed_density: density [kg/m^3] for mass estimates from volume (wood-fibre board).
        wheel_track: outer distance [m] across the base's wheels.
    """

    bearing_margin: float = 0.15
    width_margin: float = 0.05
    spill_margin: float = 0.05
    max_thickness: float = 0.06
    max_length: float = 1.6
    max_width: float = 1.1
    max_mass: float = 8.0
    assumed_density: float = 120.0
    wheel_track: float = field(default=PR2_BASE.wheel_track)

    def __post_init__(self) -> None:
        for name in ("bearing_margin", "width_margin", "spill_margin"):
            if not getattr(self, name) >= 0.0:
                raise ValueError(f"AffordanceConfig.{name} must be >= 0, got {getattr(self, name)!r}")
        for name in ("max_thickness", "max_length", "max_width", "max_mass", "assumed_density", "wheel_track"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"AffordanceConfig.{name} must be > 0, got {getattr(self, name)!r}")

    @property
    def lane_width(self) -> float:
        """Width [m] of the strip the wheels roll in, margins included."""
        return self.wheel_track + 2.0 * self.width_margin


@dataclass(frozen=True)
class Requirement:
    """What one obstruction class asks of an object (lengths [m])."""

    min_length: float
    min_width: float
    require_flat_top: bool


ObstructionRule = Callable[[float, AffordanceConfig], Requirement]


def _bridge_hole(crossing_length: float, config: AffordanceConfig) -> Requirement:
    """A hole is bridged: the object rests on firm floor beyond both edges and is driven on."""
    return Requirement(crossing_length + 2.0 * config.bearing_margin, config.lane_width, require_flat_top=True)


def _cover_spill(crossing_length: float, config: AffordanceConfig) -> Requirement:
    """A spill is covered: the object lies on it, so it need not bear load beyond the edges."""
    return Requirement(crossing_length + 2.0 * config.spill_margin, config.lane_width, require_flat_top=False)


OBSTRUCTION_RULES: Mapping[str, ObstructionRule] = MappingProxyType({"hole": _bridge_hole, "spill": _cover_spill})
"""Obstruction kind -> rule; see the module docstring's table. A new class is one entry."""


@dataclass(frozen=True)
class AffordanceQuery:
    """The properties an object must have to resolve one obstruction (lengths [m], mass [kg]).

    ``length`` is the object's extent to be laid along the crossing, ``width`` across it.
    """

    kind: str
    obstruction_id: int
    min_length: float
    min_width: float
    max_thickness: float
    max_length: float
    max_width: float
    max_mass: float
    require_flat_top: bool
    crossing_pose: Pose2D
    crossing_length: float
    assumed_density: float

    def satisfiable(self) -> tuple[bool, str]:
        """Whether any object the robot can carry could meet the minima, and why not."""
        problems = []
        if self.min_length > self.max_length + _TOL:
            problems.append(f"required length {self.min_length:.2f} m > carriable {self.max_length:.2f} m")
        if self.min_width > self.max_width + _TOL:
            problems.append(f"required width {self.min_width:.2f} m > carriable {self.max_width:.2f} m")
        return (not problems, "; ".join(problems) or "ok")

    def estimate_mass(self, length: float, width: float, thickness: float) -> float:
        """Mass [kg] of a solid box of these extents [m] at the assumed density."""
        return length * width * thickness * self.assumed_density

    def accepts(
        self, length: float, width: float, thickness: float, mass_estimate: float | None = None
    ) -> tuple[bool, str]:
        """Whether an object of these extents [m] and mass [kg] resolves the obstruction.

        ``mass_estimate`` defaults to :meth:`estimate_mass`. Returns ``(True, "ok")`` or
        ``(False, reasons)``, every failed check named, e.g. ``"length 0.50 m < required
        0.80 m"``. The orientation is as given: a caller that can lay the object either
        way round calls it twice.
        """
        mass = self.estimate_mass(length, width, thickness) if mass_estimate is None else mass_estimate
        problems = []
        if length < self.min_length - _TOL:
            problems.append(f"length {length:.2f} m < required {self.min_length:.2f} m")
        if width < self.min_width - _TOL:
            problems.append(f"width {width:.2f} m < required {self.min_width:.2f} m")
        if thickness > self.max_thickness + _TOL:
            problems.append(f"thickness {thickness:.3f} m > grippable {self.max_thickness:.3f} m")
        if length > self.max_length + _TOL:
            problems.append(f"length {length:.2f} m > carriable {self.max_length:.2f} m")
        if width > self.max_width + _TOL:
            problems.append(f"width {width:.2f} m > carriable {self.max_width:.2f} m")
        if mass > self.max_mass + _TOL:
            problems.append(f"mass {mass:.1f} kg > liftable {self.max_mass:.1f} kg")
        return (not problems, "; ".join(problems) or "ok")


def inverse_affordance_query(
    obstruction: ObstructionInfo, violation: Violation, config: AffordanceConfig | None = None
) -> AffordanceQuery:
    """The object properties that resolve ``obstruction`` where the plan crosses it.

    Raises:
        ValueError: unknown kind, a polygon with fewer than 3 distinct points or no area,
            a violation of another obstruction, coincident entry and exit (no direction),
            or a wheel lane that misses the polygon.
    """
    config = config or AffordanceConfig()
    rule = OBSTRUCTION_RULES.get(obstruction.kind)
    if rule is None:
        raise ValueError(f"unknown obstruction kind {obstruction.kind!r} (known: {', '.join(OBSTRUCTION_RULES)})")
    if violation.obstruction_id != obstruction.id:
        raise ValueError(f"violation of obstruction {violation.obstruction_id} given for obstruction {obstruction.id}")
    polygon = _checked_polygon(obstruction)
    entry = np.asarray(violation.entry_xy, dtype=float)
    direction = np.asarray(violation.exit_xy, dtype=float) - entry
    norm = float(np.hypot(*direction))
    if norm < 1e-9:
        raise ValueError(
            f"obstruction {obstruction.id}: entry and exit coincide at {tuple(entry)}; no crossing direction"
        )
    u = direction / norm
    s_min, s_max = lane_extent(polygon, entry, u, 0.5 * config.lane_width)
    if s_max < s_min:
        raise ValueError(
            f"obstruction {obstruction.id}: the wheel lane from {violation.entry_xy} to "
            f"{violation.exit_xy} misses its polygon"
        )
    centre = entry + 0.5 * (s_min + s_max) * u
    crossing_length = s_max - s_min
    need = rule(crossing_length, config)
    return AffordanceQuery(
        kind=obstruction.kind,
        obstruction_id=obstruction.id,
        min_length=need.min_length,
        min_width=need.min_width,
        max_thickness=config.max_thickness,
        max_length=config.max_length,
        max_width=config.max_width,
        max_mass=config.max_mass,
        require_flat_top=need.require_flat_top,
        crossing_pose=Pose2D(float(centre[0]), float(centre[1]), math.atan2(u[1], u[0])),
        crossing_length=crossing_length,
        assumed_density=config.assumed_density,
    )


def with_direction(violation: Violation, poses: Sequence[Pose2D]) -> Violation:
    """``violation`` with distinct entry and exit points: a path that only grazes an
    obstruction (one configuration inside: the wheel support over the uncovered edge of a
    spill beside the board laid on it, generated gen_s1_0031) gives the crossing no
    direction, so it is taken from the path's configurations on either side of it (or,
    at the path's ends, along the heading there). Unchanged when they are distinct."""
    if math.dist(violation.entry_xy, violation.exit_xy) > 1e-6 or not poses:
        return violation
    before = poses[max(violation.entry_index - 1, 0)]
    after = poses[min(violation.exit_index + 1, len(poses) - 1)]
    a, b = (before.x, before.y), (after.x, after.y)
    if math.dist(a, b) <= 1e-6:  # turning in place there: along its heading
        b = (a[0] + 0.05 * math.cos(after.yaw), a[1] + 0.05 * math.sin(after.yaw))
    return replace(violation, entry_xy=a, exit_xy=b)


def _checked_polygon(obstruction: ObstructionInfo) -> FloatArray:
    polygon = np.asarray(obstruction.polygon, dtype=float).reshape(-1, 2) if obstruction.polygon else np.empty((0, 2))
    distinct = np.unique(np.round(polygon, 9), axis=0)
    if len(distinct) < 3:
        raise ValueError(f"obstruction {obstruction.id}: polygon has {len(distinct)} distinct points, needs >= 3")
    if abs(polygon_area(polygon)) < _AREA_EPS:
        raise ValueError(f"obstruction {obstruction.id}: polygon has zero area")
    return polygon


def lane_extent(polygon: FloatArray, origin: FloatArray, u: FloatArray, half_width: float) -> tuple[float, float]:
    """Extent ``(s_min, s_max)`` [m] along unit ``u`` from ``origin`` of the polygon's part
    within ``half_width`` [m] of the line through ``origin`` along ``u``; ``s_min > s_max``
    when the strip misses the polygon.

    The extreme points of a polygon cut by a strip lie on its boundary: they are vertices
    inside the strip or crossings of its edges with the strip's sides (any polygon, convex
    or not; a strip lying wholly inside the polygon is impossible for a bounded polygon).
    """
    rel = polygon - origin
    s = rel @ u
    t = rel @ np.array([-u[1], u[0]])
    candidates = list(s[np.abs(t) <= half_width])
    s_next, t_next = np.roll(s, -1), np.roll(t, -1)
    for side in (-half_width, half_width):
        crossing = (t - side) * (t_next - side) < 0.0
        frac = (side - t[crossing]) / (t_next[crossing] - t[crossing])
        candidates.extend(s[crossing] + frac * (s_next[crossing] - s[crossing]))
    if not candidates:
        return (math.inf, -math.inf)
    return (float(min(candidates)), float(max(candidates)))
