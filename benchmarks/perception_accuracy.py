"""Perception's accuracy on SAPIEN frames, for ``benchmarks/perception.py``: the hole's edges
(the tracker's first report and its final track over four views), the spill's edges and
the board's size and pose (per view), against the scenario's ground truth, over several
noise seeds. The views are those of ``tests/sim/test_perception.py``
(whose asserts are the targets: edges within 3 cm, size within 3 cm, pose within 3 cm and
3 degrees). Every frame is cleaned as the robot's ``CaptureHeadFrame`` cleans it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from bt_envtool.geometry import Pose2D, rectangle_corners, wrap_angle
from bt_envtool.robot import CameraFrame, JointGroup
from bt_envtool.robot_model import SensorNoise
from bt_envtool.scenario_loader import load_scenario, resolve_scenario
from bt_envtool.skills.map.static_map import build_occupancy
from bt_envtool.skills.navigation.head_scan import head_angles_to_look_at
from bt_envtool.skills.perception.clusters import find_object_clusters
from bt_envtool.skills.perception.depth_filter import filter_depth_frame
from bt_envtool.skills.perception.obstruction_detection import detect_obstructions
from bt_envtool.skills.perception.obstruction_tracking import ObstructionTracker
from bt_envtool.skills.perception.polygons import polygon_extent
from bt_envtool.skills.perception.self_filter import robot_self_filter
from sim_sapien.robot import SapienRobot
from sim_sapien.world import SapienWorld, WorldConfig
from tests.skills.synthetic_frames import polygon_edge_error

HOLE_VIEWS = [
    (Pose2D(6.5, 6.0, 0.0), (0.0, 0.55)),
    (Pose2D(7.5, 6.0, 0.0), (0.0, 0.7)),
    (Pose2D(8.0, 5.6, 0.0), (0.0, 0.7)),
    (Pose2D(7.8, 6.3, 0.0), (-0.2, 0.8)),
]
SPILL_VIEWS = [(Pose2D(7.5, 6.0, 0.0), (0.0, 0.7)), (Pose2D(7.2, 5.7, 0.15), (0.0, 0.6))]
WALL_FACES = (5.05, 6.95)  # the corridor walls hide the obstruction's ends beyond these
BOARD_TOP = (3.5, 5.5, 0.48)


def _facing(x: float, y: float, target: tuple[float, float, float]) -> Pose2D:
    return Pose2D(x, y, math.atan2(target[1] - y, target[0] - x))


BOARD_VIEWS = [
    (_facing(1.9, 5.6, BOARD_TOP), BOARD_TOP),
    (_facing(3.5 + 2.0 * math.cos(-0.9), 5.5 + 2.0 * math.sin(-0.9), BOARD_TOP), BOARD_TOP),
    (_facing(3.5 + 1.7 * math.cos(2.4), 5.5 + 1.7 * math.sin(2.4), BOARD_TOP), BOARD_TOP),
]


@dataclass
class Accuracy:
    """Per-view errors [m, deg] of one sensor setting, and how many views missed the thing."""

    hole_edge_m: list[float] = field(default_factory=list)
    spill_edge_m: list[float] = field(default_factory=list)
    board_size_m: list[float] = field(default_factory=list)
    board_center_m: list[float] = field(default_factory=list)
    board_yaw_deg: list[float] = field(default_factory=list)
    missed: int = 0

    def summary(self) -> dict[str, float | int | None]:
        out: dict[str, float | int | None] = {"missed_views": self.missed}
        for name in ("hole_edge_m", "spill_edge_m", "board_size_m", "board_center_m", "board_yaw_deg"):
            values = getattr(self, name)
            out[f"{name}_median"] = round(float(np.median(values)), 4) if values else None
            out[f"{name}_max"] = round(float(np.max(values)), 4) if values else None
        return out


_ALIVE: list[SapienWorld] = []  # a world freed frees the renderer's shaders: the next would compile them again


def _world(name: str, noise: SensorNoise, seed: int) -> SapienWorld:
    world = SapienWorld(load_scenario(resolve_scenario(name)), WorldConfig(sensor_noise=noise), seed)
    _ALIVE.append(world)
    return world


def _view(world: SapienWorld, base: Pose2D, head: tuple[float, float]) -> CameraFrame:
    world.pr2.reset(base)
    robot = SapienRobot(world)
    robot.set_joint_targets(JointGroup.HEAD, np.array(head))
    robot.step(1.0)
    frame = robot.capture_head()
    assert frame is not None, "no faults in this world"
    return filter_depth_frame(frame)


def _corridor_truth(polygon: np.ndarray, x0: float, x1: float) -> np.ndarray:
    """The corridor obstruction x0..x1 with its ends where the estimate put them, within the
    span between the wall faces and the pit walls under them (either is a correct end)."""
    _, ymin, _, ymax = polygon_extent(polygon)
    y0, y1 = min(max(ymin, 5.0), WALL_FACES[0]), min(max(ymax, WALL_FACES[1]), 7.0)
    return rectangle_corners(((x0 + x1) / 2, (y0 + y1) / 2), (x1 - x0, y1 - y0), 0.0)


def _hole(acc: Accuracy, noise: SensorNoise, seed: int) -> None:
    """As the test does: the four views into a tracker; the polygon it first reports (what
    planning hears of first) and the final track, against the truth."""
    world = _world("damaged_building", noise, seed)
    tracker = ObstructionTracker()
    first: np.ndarray | None = None
    for base, head in HOLE_VIEWS:
        frame = _view(world, base, head)
        found = detect_obstructions(frame, exclude=robot_self_filter(base))
        if [o.kind for o in found] not in ([], ["hole"]):
            acc.missed += 1
        tracker.update([o for o in found if o.kind == "hole"], base.xy, frame.stamp)
        if first is None and tracker.reported():
            first = tracker.reported()[0].polygon
    reported = tracker.reported()
    if first is None or len(reported) != 1:
        acc.missed += 1
        return
    for polygon in (first, reported[0].polygon):
        acc.hole_edge_m.append(polygon_edge_error(polygon, _corridor_truth(polygon, 9.0, 9.5)))


def _spill(acc: Accuracy, noise: SensorNoise, seed: int) -> None:
    """Per view, as the test does (each view shows all of the spill between the walls)."""
    world = _world("oil_spill", noise, seed)
    for base, head in SPILL_VIEWS:
        found = detect_obstructions(_view(world, base, head), exclude=robot_self_filter(base))
        if [o.kind for o in found] != ["spill"]:
            acc.missed += 1
            continue
        acc.spill_edge_m.append(polygon_edge_error(found[0].polygon, _corridor_truth(found[0].polygon, 9.0, 9.5)))


def _board(acc: Accuracy, noise: SensorNoise, seed: int) -> None:
    world = _world("damaged_building", noise, seed)
    grid, occupied = build_occupancy(world.scenario.map)
    pose = world.object_pose("board_a")
    center = (float(pose[0, 3]), float(pose[1, 3]))
    yaw = math.atan2(pose[1, 0], pose[0, 0]) + math.pi / 2  # its 1.0 m side runs along its y
    for base, target in BOARD_VIEWS:
        frame = _view(world, base, head_angles_to_look_at(base, target))
        near = [c for c in find_object_clusters(frame, grid, occupied, exclude=robot_self_filter(base))]
        near = [c for c in near if math.dist(c.center_xy, center) < 0.6]
        if len(near) != 1:
            acc.missed += 1
            continue
        board = near[0]
        acc.board_size_m.append(max(abs(board.length - 1.0), abs(board.width - 0.8)))
        acc.board_center_m.append(math.dist(board.center_xy, center))
        acc.board_yaw_deg.append(math.degrees(abs(wrap_angle(2.0 * (board.yaw - yaw)) / 2.0)))


def measure_accuracy(noise: SensorNoise, seeds: int) -> dict[str, float | int | None]:
    """Errors over every view and ``seeds`` noise seeds (one without noise: it has none)."""
    acc = Accuracy()
    for seed in range(seeds if noise != "none" else 1):
        _hole(acc, noise, seed)
        _spill(acc, noise, seed)
        _board(acc, noise, seed)
    return acc.summary()
