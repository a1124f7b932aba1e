"""Deterministic inputs for the run pictures, built without a simulator: a 12 x 8 m
room-and-corridor costmap (the damaged_building layout), a relaxed plan crossing a hole,
a trajectory, candidates with verdicts and a synthetic head frame of the hole."""

from __future__ import annotations

import functools
import itertools
import math

import numpy as np
from synthetic_frames import Pit, Scene, head_view, room_walls

from bt_envtool.app.candidate_verdicts import VerdictSnapshot, judge_candidates
from bt_envtool.app.report import DetectionSnapshot, PlanSnapshot, RunRecorder
from bt_envtool.geometry import Pose2D
from bt_envtool.skills.affordance.inverse_affordance import AffordanceQuery
from bt_envtool.skills.map.costmap import LayeredCostmap
from bt_envtool.skills.map.grid import GridSpec
from bt_envtool.skills.navigation.relaxed_planner import RelaxedPath, Violation
from bt_envtool.skills.perception.observations import Candidate
from bt_envtool.skills.perception.obstruction_tracking import TrackedObstruction

GOAL = (11.2, 6.0)
HOLE = np.array([[9.0, 5.0], [9.5, 5.0], [9.5, 7.0], [9.0, 7.0]])
SCENARIO = "damaged_building"


def _fill(grid: GridSpec, layer: np.ndarray, x0: float, y0: float, x1: float, y1: float, value: object = True) -> None:
    r0, c0 = grid.world_to_cell(x0, y0)
    r1, c1 = grid.world_to_cell(x1, y1)
    layer[max(r0, 0) : r1, max(c0, 0) : c1] = value


def costmap(traversable: bool = False) -> LayeredCostmap:
    """Walls of the room [0, 7] x [0, 8] and the corridor [7, 12] x [5, 7]; the room and the
    corridor scanned, a crate seen as an obstacle, the hole as obstruction 1."""
    grid = GridSpec.covering(12.0, 8.0, 0.05)
    static = np.zeros(grid.shape, dtype=bool)
    for x0, y0, x1, y1 in [
        (0, 0, 12, 0.1),
        (0, 7.9, 12, 8),
        (0, 0, 0.1, 8),
        (11.9, 0, 12, 8),
        (6.95, 0, 7.05, 5.0),
        (6.95, 7.0, 7.05, 8),
        (7, 4.95, 12, 5.0),
        (7, 7.0, 12, 7.05),
        (4.4, 0.7, 5.6, 1.3),
    ]:
        _fill(grid, static, x0, y0, x1, y1)
    cm = LayeredCostmap(grid, static)
    _fill(grid, cm.scanned, 0.1, 0.1, 6.95, 7.9)
    _fill(grid, cm.scanned, 7.0, 5.0, 9.0, 7.0)
    _fill(grid, cm.scanned, 9.5, 5.0, 11.9, 7.0)
    _fill(grid, cm.scanned, 3.0, 0.1, 4.0, 1.0, False)
    _fill(grid, cm.obstacles, 2.0, 4.0, 2.4, 4.4)
    _fill(grid, cm.obstructions, 9.0, 5.0, 9.5, 7.0, 1)
    if traversable:
        _fill(grid, cm.traversable, 9.0, 5.6, 9.5, 6.4)
    return cm


def plan_snapshot() -> PlanSnapshot:
    xs = np.concatenate([np.linspace(1.5, 6.0, 10), np.linspace(6.5, 11.2, 12)])
    ys = np.concatenate([np.linspace(2.0, 6.0, 10), np.full(12, 6.0)])
    poses = tuple(Pose2D(float(x), float(y), 0.0) for x, y in zip(xs, ys, strict=True))
    inside = [i for i, p in enumerate(poses) if 9.0 <= p.x <= 9.5]
    violation = Violation(1, inside[0], inside[-1], (poses[inside[0]].x, 6.0), (poses[inside[-1]].x, 6.0))
    length = float(sum(a.distance_to(b) for a, b in itertools.pairwise(poses)))
    plan = RelaxedPath(poses, length + 10.0, length, (1,), (violation,), 0.5)
    return PlanSnapshot(42.5, plan, costmap())


def query() -> AffordanceQuery:
    return AffordanceQuery("hole", 1, 0.8, 0.6, 0.06, 1.3, 1.1, 8.0, True, Pose2D(9.25, 6.0, 0.0), 0.5, 300.0)


def candidates() -> list[Candidate]:
    def cand(cid: int, xy: tuple[float, float], size: tuple[float, float, float], yaw: float, flat: float) -> Candidate:
        return Candidate(
            cid,
            xy,
            yaw,
            size[0],
            size[1],
            size[2],
            size[2] + 0.45,
            flat,
            "support",
            0.45,
            np.zeros((0, 2)),
            3,
            "present",
            0,
            10.0,
            40.0,
        )

    return [
        cand(1, (3.5, 5.5), (1.0, 0.8, 0.03), 0.0, 0.001),
        cand(2, (2.2, 4.2), (0.35, 0.35, 0.3), 0.4, 0.002),
        cand(3, (5.5, 6.5), (0.9, 0.7, 0.02), math.pi / 6, 0.02),
        cand(4, (1.0, 6.0), (1.2, 0.9, 0.03), 0.0, 0.001),
        cand(5, (4.5, 3.0), (0.9, 0.7, 0.03), 0.0, 0.001),
    ]


def verdicts() -> VerdictSnapshot:
    return VerdictSnapshot(55.0, judge_candidates(candidates(), query(), target_id=1, excluded={4}), query())


def recorder() -> RunRecorder:
    rec = RunRecorder()
    t = np.linspace(0.0, 120.0, 241)
    xs = np.interp(t, [0, 40, 80, 120], [1.5, 3.0, 7.5, 11.2])
    ys = np.interp(t, [0, 40, 80, 120], [2.0, 4.8, 6.0, 6.0])
    rec.trajectory = [(float(a), float(x), float(y), 0.0) for a, x, y in zip(t, xs, ys, strict=True)]
    rec.candidate_track = [
        (float(s), c.candidate_id, c.center_xy[0] + 0.01 * k, c.center_xy[1])
        for k, s in enumerate((10.0, 30.0, 50.0))
        for c in candidates()
    ]
    rec.candidate_track += [(90.0, 1, 9.25, 6.0)]
    rec.first_blocked_plan = plan_snapshot()
    rec.candidate_verdicts = verdicts()
    return rec


@functools.cache
def detection_snapshot() -> DetectionSnapshot:
    """The hole seen from 2.5 m before it, looking down the corridor (synthetic frame)."""
    scene = Scene(pits=[Pit((9.25, 6.0), (0.5, 2.0))], boxes=room_walls(12.0, 8.0))
    frame = head_view(scene, (7.2, 6.0), (9.5, 6.0, 0.0), stamp=38.4)
    track = TrackedObstruction(
        1, "hole", HOLE.astype(float), 1.0, np.array([9.0, 5.0, 9.5, 7.0]), 6, 3, True, 1, 2, 0.9, 37.0, 38.4
    )
    return DetectionSnapshot(38.4, frame, track)
