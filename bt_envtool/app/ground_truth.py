"""Scoring a run from the simulator's ground truth: what the report's ``ground_truth``
section holds. Read once, after the episode ended; nothing here feeds back into the
robot's decisions.

Units: metres, radians.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from bt_envtool.app.report import RunRecorder
from bt_envtool.behaviours import keys
from bt_envtool.geometry import points_in_convex_polygon
from bt_envtool.robot_model import PR2_BASE
from bt_envtool.scenario import Scenario
from bt_envtool.skills.affordance.inverse_affordance import lane_extent

if TYPE_CHECKING:
    from sim_sapien.world import SapienWorld


def ground_truth(world: SapienWorld, scenario: Scenario, recorder: RunRecorder) -> dict[str, Any]:
    """The report's ``ground_truth``: the base's final pose and distance to the goal,
    whether it stands supported, the obstructions a wheel entered, the last used object's
    final pose (None when no object was used), and every placed object's
    (``objects_placed``, in the order they were placed)."""
    pose = world.pr2.base_pose()
    goal = scenario.goal
    distance = math.hypot(goal.position[0] - pose.x, goal.position[1] - pose.y)
    return {
        "final_pose": [round(pose.x, 4), round(pose.y, 4), round(pose.yaw, 4)],
        "distance_to_goal_m": round(distance, 4),
        "within_goal_tolerance": distance <= goal.tolerance,
        "supported": bool(world.support().supported),
        "obstructions_crossed": crossed_obstructions(scenario, recorder.trajectory),
        "object": _object_truth(world, scenario, recorder),
        "objects_placed": _placed_truth(world, scenario, recorder),
    }


def _object_truth(world: SapienWorld, scenario: Scenario, recorder: RunRecorder) -> dict[str, Any] | None:
    """The scenario object nearest where the used candidate was first seen: its final pose
    (x, y, z, yaw) and whether it lies across an obstruction."""
    used_id = recorder.get(keys.OBJECT_USED)
    return None if used_id is None else _candidate_truth(world, scenario, recorder, int(used_id))


def _placed_truth(world: SapienWorld, scenario: Scenario, recorder: RunRecorder) -> list[dict[str, Any]]:
    """Per placement (``/manipulation/placements``): the candidate and obstruction ids the
    robot knew, and the scenario object's truth as :func:`_candidate_truth` gives it."""
    out = []
    for placement in tuple(recorder.get(keys.PLACEMENTS, ())):
        if placement.candidate_id is None:
            continue
        truth = _candidate_truth(world, scenario, recorder, int(placement.candidate_id))
        out.append(
            {"candidate_id": placement.candidate_id, "obstruction_id": placement.obstruction_id, **(truth or {})}
        )
    return out


def _candidate_truth(
    world: SapienWorld, scenario: Scenario, recorder: RunRecorder, candidate_id: int
) -> dict[str, Any] | None:
    """The loose scenario object nearest where candidate ``candidate_id`` lay when it was
    first targeted: its name, final pose (x, y, z, yaw), whether it lies across an
    obstruction and which (``hole 0``, ``spill 1``; None when it lies across none)."""
    target = recorder.targets.get(candidate_id)
    if target is None:
        return None
    movable = [o for o in scenario.unknown.objects if not o.static]
    if not movable:
        return None
    obj = min(movable, key=lambda o: math.hypot(o.pose[0] - target.center_xy[0], o.pose[1] - target.center_xy[1]))
    pose = world.object_pose(obj.name)
    yaw = math.atan2(pose[1, 0], pose[0, 0])
    under = obstruction_under(scenario, pose, obj.size)
    return {
        "name": obj.name,
        "final_pose": [
            round(float(pose[0, 3]), 4),
            round(float(pose[1, 3]), 4),
            round(float(pose[2, 3]), 4),
            round(yaw, 4),
        ],
        "across_obstruction": under is not None,
        "lies_across": under,
    }


def crossed_obstructions(scenario: Scenario, trajectory: list[tuple[float, float, float, float]]) -> list[str]:
    """Holes and spills (``hole 0``, ``spill 1``) any wheel contact of the base entered (ground truth)."""
    contacts = PR2_BASE.wheel_contacts()
    out: list[str] = []
    named = [(f"hole {i}", h.polygon) for i, h in enumerate(scenario.unknown.holes)]
    named += [(f"spill {i}", s.polygon) for i, s in enumerate(scenario.unknown.spills)]
    if not trajectory:
        return out
    traj = np.asarray(trajectory, dtype=float)[::2]
    c, s = np.cos(traj[:, 3]), np.sin(traj[:, 3])
    wx = traj[:, 1, None] + c[:, None] * contacts[:, 0] - s[:, None] * contacts[:, 1]
    wy = traj[:, 2, None] + s[:, None] * contacts[:, 0] + c[:, None] * contacts[:, 1]
    points = np.column_stack([wx.ravel(), wy.ravel()])
    for name, polygon in named:
        if points_in_convex_polygon(points, np.asarray(polygon, dtype=float), margin=-0.01).any():
            out.append(name)
    return out


def obstruction_under(scenario: Scenario, pose: np.ndarray, size: tuple[float, float, float]) -> str | None:
    """The hole or spill (``hole 0``, ``spill 1``) a box lying flat at ``pose`` (4x4) spans
    along its own long axis, across a strip as wide as the base's wheel track, or None
    (ground truth)."""
    length_axis = 0 if size[0] >= size[1] else 1
    length, width = max(size[0], size[1]), min(size[0], size[1])
    axis = np.asarray(pose[:2, length_axis], dtype=float)
    axis /= max(float(np.hypot(*axis)), 1e-9)
    centre = np.asarray(pose[:2, 3], dtype=float)
    if abs(float(pose[2, 2])) < 0.95:  # not lying flat
        return None
    half = 0.5 * min(width, PR2_BASE.wheel_track)
    named = [(f"hole {i}", h.polygon) for i, h in enumerate(scenario.unknown.holes)]
    named += [(f"spill {i}", s.polygon) for i, s in enumerate(scenario.unknown.spills)]
    for name, polygon in named:
        s_min, s_max = lane_extent(np.asarray(polygon, dtype=float), centre, axis, half)
        if s_min <= s_max and s_min >= -0.5 * length and s_max <= 0.5 * length:
            return name
    return None
