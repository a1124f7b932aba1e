"""The box of ``crate@path``: where it may appear ahead of the driving robot, and the box
itself.

It appears ``AHEAD_M`` ahead of the base centre in its direction of travel, where the
floor is clear (no wall or furniture within ``CLEARANCE_M``; no hole, spill or loose
object within ``TASK_CLEARANCE_M``, where the robot must stand to grasp, carry and drop;
not near the goal) and where a robot can go round it: on at least one side a lane
``DETOUR_M`` wide beside it is clear too. A box that would leave no way past, or that
would stand where the only grasp stance is, is not a fault the robot could survive but
a different building. Ground truth: the world's own use only.
"""

from __future__ import annotations

import logging
import math

import numpy as np
import sapien

from bt_envtool.geometry import FloatArray, points_in_convex_polygon, rectangle_corners
from bt_envtool.scenario import Scenario
from bt_envtool.skills.map.static_map import build_occupancy
from sim_sapien.fault_watch import WorldSnapshot, obstruction_polygons

_log = logging.getLogger(__name__)

AHEAD_M = 1.6  # [m] from the base centre to the box centre
CRATE_SIZE_M = 0.4  # [m] edge of the cube
CRATE_MASS_KG = 8.0
DETOUR_M = 1.0  # [m] clear lane width beside the box, on one side at least
CLEARANCE_M = 0.15  # [m] the box keeps this far from walls and furniture
TASK_CLEARANCE_M = 1.5  # [m] and this far from holes, spills and loose objects (stances, drops)
CRATE_COLOR = (0.30, 0.45, 0.60)


class CratePlacer:
    """Finds a place ahead and puts the box there (once per episode)."""

    size = CRATE_SIZE_M

    def __init__(self, scenario: Scenario, scene: sapien.Scene) -> None:
        self._scenario, self._scene = scenario, scene
        self._grid, self._occupied = build_occupancy(scenario.map)
        self._obstructions = obstruction_polygons(scenario)
        self.entity: sapien.Entity | None = None

    def _clear(self, points: FloatArray, keep_out: list[FloatArray], margin: float) -> bool:
        """No point (N, 2) [m] on a wall, furniture or outside the floor, nor within
        ``margin`` of a ``keep_out`` polygon (holes, spills, loose objects' footprints)."""
        rows, cols, ok = self._grid.points_to_cells(points)
        if not ok.all() or self._occupied[rows, cols].any():
            return False
        return not any(points_in_convex_polygon(points, poly, margin=margin).any() for poly in keep_out)

    def _samples(self, center: FloatArray, along: FloatArray, offsets: tuple[float, float], width: float) -> FloatArray:
        """Points (N, 2) every 5 cm over a rectangle: ``offsets`` (from, to) across the travel
        direction ``along`` from ``center``, and ``width`` along it."""
        across = np.array([-along[1], along[0]])
        a = np.arange(offsets[0], offsets[1] + 1e-9, 0.05)
        b = np.arange(-width / 2, width / 2 + 1e-9, 0.05)
        aa, bb = np.meshgrid(a, b)
        return np.asarray(center + aa.reshape(-1, 1) * across + bb.reshape(-1, 1) * along)

    def where_ahead(self, snap: WorldSnapshot) -> FloatArray | None:
        """The box centre (2,) [m] ahead of the driving base, or None where it cannot go."""
        speed = snap.base_speed
        if speed < 1e-3:
            return None
        along = snap.base_velocity[:2] / speed
        center = np.asarray(snap.base.xy) + AHEAD_M * along
        goal = np.asarray(self._scenario.goal.position)
        if math.dist(center, goal) < 1.0 + self._scenario.goal.tolerance:
            return None
        footprints = [
            rectangle_corners(b.center[:2], b.size[:2], math.atan2(b.rotation[1, 0], b.rotation[0, 0]))
            for b in snap.bodies
        ]
        keep_out = self._obstructions + footprints
        half = 0.5 * CRATE_SIZE_M + CLEARANCE_M
        if not self._clear(self._samples(center, along, (-half, half), 2 * half), keep_out, TASK_CLEARANCE_M):
            return None
        for side in (1.0, -1.0):
            lane = (0.5 * CRATE_SIZE_M, 0.5 * CRATE_SIZE_M + DETOUR_M)
            offsets = (lane[0], lane[1]) if side > 0 else (-lane[1], -lane[0])
            if self._clear(self._samples(center, along, offsets, CRATE_SIZE_M + 1.0), keep_out, 0.05):
                return center
        return None

    def place_ahead(self, snap: WorldSnapshot) -> FloatArray | None:
        """Put the box ahead of the base (see the module docstring); its centre, or None."""
        if self.entity is not None:
            return None
        center = self.where_ahead(snap)
        if center is None:
            return None
        half = [0.5 * CRATE_SIZE_M] * 3
        yaw = math.atan2(snap.base_velocity[1], snap.base_velocity[0])
        builder = self._scene.create_actor_builder()
        material = self._scene.create_physical_material(0.8, 0.8, 0.0)
        builder.add_box_collision(half_size=half, material=material, density=CRATE_MASS_KG / CRATE_SIZE_M**3)
        builder.add_box_visual(
            half_size=half,
            material=sapien.render.RenderMaterial(base_color=[*CRATE_COLOR, 1.0], roughness=0.7, metallic=0.0),
        )
        quat = [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]
        builder.set_initial_pose(sapien.Pose([float(center[0]), float(center[1]), 0.5 * CRATE_SIZE_M + 0.002], quat))
        self.entity = builder.build(name="fault_crate")
        _log.debug("crate@path: box at (%.2f, %.2f)", center[0], center[1])
        return center

    def remove(self) -> None:
        """Take the box out of the scene (a new episode)."""
        if self.entity is not None:
            self._scene.remove_entity(self.entity)
            self.entity = None
