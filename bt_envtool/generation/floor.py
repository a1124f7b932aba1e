"""A scenario's floor as shapely shapes, for the generator's fairness checks.

Everything is read from the :class:`~bt_envtool.scenario.Scenario` alone (what a file
says), in the world frame. Obstacles are the footprints of walls, map boxes and objects,
and the holes and spills; a *resolved* obstruction (bridged or covered by a board) and a
*used* board (lying on it) are left out, because the robot drives over them.

Units: metres.
"""

from __future__ import annotations

from collections.abc import Collection, Mapping
from dataclasses import dataclass
from functools import cached_property

import shapely
from shapely.geometry import LineString, Point, Polygon, box
from shapely.geometry.base import BaseGeometry

from bt_envtool.geometry import rectangle_corners
from bt_envtool.scenario import Scenario, SceneObject
from bt_envtool.skills.map.static_map import box_corners, wall_corners

BOARD_MAX_THICKNESS = 0.06  # [m]: a loose object this thin or thinner is a board
_Z_TOL = 1e-3  # [m]: a board rests on a pedestal whose top is this close to its bottom

Obstruction = tuple[str, int]  # ("hole" | "spill", index)


def object_polygon(obj: SceneObject) -> Polygon:
    """The object's footprint on the floor."""
    return Polygon(rectangle_corners(obj.pose[:2], obj.size[:2], obj.pose[3]))


def is_board(obj: SceneObject) -> bool:
    """A loose, thin box: something the robot could use as a bridge or a cover."""
    return not obj.static and obj.size[2] <= BOARD_MAX_THICKNESS


@dataclass(frozen=True)
class Floor:
    """The floor of one scenario, as shapes."""

    scenario: Scenario

    @cached_property
    def area(self) -> Polygon:
        sx, sy = self.scenario.map.size
        return box(0.0, 0.0, sx, sy)

    @cached_property
    def walls(self) -> tuple[Polygon, ...]:
        return tuple(Polygon(wall_corners(w)) for w in self.scenario.map.walls)

    @cached_property
    def boxes(self) -> tuple[Polygon, ...]:
        return tuple(Polygon(box_corners(b)) for b in self.scenario.map.boxes)

    @cached_property
    def static(self) -> BaseGeometry:
        """Walls and map boxes: the map the robot is given."""
        return shapely.union_all([*self.walls, *self.boxes])

    @cached_property
    def objects(self) -> Mapping[str, Polygon]:
        return {o.name: object_polygon(o) for o in self.scenario.unknown.objects}

    @cached_property
    def defs(self) -> Mapping[str, SceneObject]:
        return {o.name: o for o in self.scenario.unknown.objects}

    @cached_property
    def boards(self) -> tuple[str, ...]:
        return tuple(o.name for o in self.scenario.unknown.objects if is_board(o))

    @cached_property
    def holes(self) -> tuple[Polygon, ...]:
        return tuple(Polygon(h.polygon) for h in self.scenario.unknown.holes)

    @cached_property
    def spills(self) -> tuple[Polygon, ...]:
        return tuple(Polygon(s.polygon) for s in self.scenario.unknown.spills)

    def obstruction(self, which: Obstruction) -> Polygon:
        kind, index = which
        return (self.holes if kind == "hole" else self.spills)[index]

    def obstructions(self) -> tuple[Obstruction, ...]:
        return tuple(("hole", i) for i in range(len(self.holes))) + tuple(("spill", i) for i in range(len(self.spills)))

    def pedestal_of(self, board: str) -> str | None:
        """The static object the board rests on (top at the board's bottom, under it), if any."""
        b = self.defs[board]
        for name, obj in self.defs.items():
            if (
                obj.static
                and abs(obj.size[2] - b.pose[2]) < _Z_TOL
                and self.objects[name].intersects(self.objects[board])
            ):
                return name
        return None

    def obstacles(
        self,
        skip_objects: Collection[str] = (),
        resolved: Collection[Obstruction] = (),
        with_objects: bool = True,
        with_obstructions: bool = True,
    ) -> BaseGeometry:
        """The union of what the base may not touch."""
        parts = [self.static]
        if with_objects:
            parts += [p for name, p in self.objects.items() if name not in skip_objects]
        if with_obstructions:
            parts += [self.obstruction(o) for o in self.obstructions() if o not in resolved]
        return shapely.union_all(parts)

    def free(self, obstacles: BaseGeometry) -> BaseGeometry:
        """The floor minus ``obstacles``."""
        return self.area.difference(obstacles)


def component_of(region: BaseGeometry, point: tuple[float, float]) -> BaseGeometry | None:
    """The connected piece of ``region`` that holds ``point``, or None."""
    p = Point(point)
    for piece in getattr(region, "geoms", (region,)):
        if not piece.is_empty and piece.covers(p):
            return piece
    return None


def chord(free: BaseGeometry, point: tuple[float, float], direction: tuple[float, float], reach: float = 4.0) -> float:
    """Length [m] of the free segment through ``point`` along ``direction`` (a unit vector):
    how wide the free floor is there, measured that way. 0 when ``point`` is not free."""
    (px, py), (dx, dy) = point, direction
    line = LineString([(px - reach * dx, py - reach * dy), (px + reach * dx, py + reach * dy)])
    hit = free.intersection(line)
    p = Point(point)
    for piece in getattr(hit, "geoms", (hit,)):
        if piece.length > 0 and piece.distance(p) < 1e-6:
            return float(piece.length)
    return 0.0
