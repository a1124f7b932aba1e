"""What the robot knows about the world, in a Rerun recording: the costmap layers as
images (their meaning in the entity names), the relaxed plan with its violating stretches,
the obstructions with their ids and kinds, the candidate boxes with their verdicts and the
grasp, carry and drop targets. All from the blackboard.

3-D entities lie in ``world/`` (metres, z up; marks drawn slightly above the floor); the
2-D map view ``map/`` shows the layers in map pixels (one per cell, north up) with the
plan and the robot drawn over them.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import rerun as rr

from bt_envtool.app.candidate_verdicts import CandidateVerdict
from bt_envtool.app.map_figures import LAYERS, MARKS, layer_masks
from bt_envtool.geometry import FloatArray, Pose2D
from bt_envtool.skills.map.costmap import LayeredCostmap
from bt_envtool.skills.map.grid import GridSpec
from bt_envtool.skills.navigation.relaxed_planner import RelaxedPath
from bt_envtool.skills.perception.obstruction_tracking import TrackedObstruction

# Layer -> entity name, so the viewer's entity list is the legend.
LAYER_ENTITIES = {
    "static": "map/costmap/static_walls_and_furniture",
    "unscanned": "map/costmap/unscanned_not_seen_yet",
    "obstacle": "map/costmap/seen_obstacles",
    "obstruction": "map/costmap/obstructions_holes_and_spills",
    "traversable": "map/costmap/traversable_made_drivable",
}
PLAN_PATH, PLAN_VIOLATIONS = "world/plan/path", "world/plan/violating_stretch"
MAP_PLAN, MAP_VIOLATIONS, MAP_ROBOT = "map/plan/path", "map/plan/violating_stretch", "map/robot"
OBSTRUCTIONS = "world/obstructions"
CANDIDATES = "world/candidates"
TARGETS = "world/targets"
MARK_Z = 0.02  # [m] above the floor
VERDICT_RGB = {
    "target": (217, 26, 191),
    "suitable": (26, 153, 51),
    "rejected": (217, 38, 26),
    "excluded": (115, 115, 115),
    "not judged": (38, 89, 204),
}
KIND_RGB = {"hole": (250, 120, 20), "spill": (120, 70, 20)}


def _rgb255(colour: tuple[float, float, float]) -> tuple[int, int, int]:
    return (round(colour[0] * 255), round(colour[1] * 255), round(colour[2] * 255))


def map_pixels(grid: GridSpec, xy: FloatArray) -> FloatArray:
    """World xy (N, 2) [m] -> pixel (u, v) in the map images (v down, so north is up)."""
    p = np.asarray(xy, dtype=float).reshape(-1, 2)
    u = (p[:, 0] - grid.origin_x) / grid.resolution
    v = grid.height - (p[:, 1] - grid.origin_y) / grid.resolution
    return np.column_stack([u, v])


def log_costmap(stream: rr.RecordingStream, costmap: LayeredCostmap, last: dict[str, np.ndarray]) -> None:
    """Each layer as an RGBA image (its legend colour where set, transparent elsewhere),
    when it differs from ``last`` (the masks logged before; updated here). The static
    layer is logged once, as static data (it never changes)."""
    for layer, mask in layer_masks(costmap).items():
        entity = LAYER_ENTITIES.get(layer)
        if entity is None or (layer in last and (layer == "static" or np.array_equal(last[layer], mask))):
            continue
        last[layer] = mask.copy()
        rgba = np.zeros((*mask.shape, 4), dtype=np.uint8)
        rgba[mask[::-1]] = (*_rgb255(LAYERS[layer][0]), 255 if layer != "unscanned" else 160)
        order = float(list(LAYER_ENTITIES).index(layer))
        stream.log(entity, rr.Image(rgba, draw_order=order), static=layer == "static")


def _strip3d(xy: FloatArray) -> FloatArray:
    return np.column_stack([xy, np.full(len(xy), MARK_Z)])


def log_plan(stream: rr.RecordingStream, plan: RelaxedPath | None, grid: GridSpec) -> None:
    """The plan (blue) and each stretch inside an obstruction (red, labelled with its id)."""
    if plan is None:
        for entity in (PLAN_PATH, PLAN_VIOLATIONS, MAP_PLAN, MAP_VIOLATIONS):
            stream.log(entity, rr.Clear(recursive=False))
        return
    xy = np.array([(p.x, p.y) for p in plan.poses], dtype=float).reshape(-1, 2)
    label = "sound" if plan.is_sound else "crosses " + ", ".join(map(str, plan.obstruction_ids))
    blue, red = _rgb255(MARKS["plan"]), _rgb255(MARKS["violation"])
    stream.log(PLAN_PATH, rr.LineStrips3D([_strip3d(xy)], colors=[blue], radii=0.03, labels=[f"relaxed plan: {label}"]))
    stream.log(MAP_PLAN, rr.LineStrips2D([map_pixels(grid, xy)], colors=[blue], radii=1.0, draw_order=10.0))
    stretches = [xy[max(v.entry_index - 1, 0) : v.exit_index + 2] for v in plan.violations]
    labels = [f"crosses obstruction {v.obstruction_id}" for v in plan.violations]
    stream.log(
        PLAN_VIOLATIONS, rr.LineStrips3D([_strip3d(s) for s in stretches], colors=red, radii=0.06, labels=labels)
    )
    stream.log(
        MAP_VIOLATIONS,
        rr.LineStrips2D([map_pixels(grid, s) for s in stretches], colors=red, radii=2.0, draw_order=11.0),
    )


def log_obstructions(stream: rr.RecordingStream, reported: Sequence[TrackedObstruction]) -> None:
    """Closed outlines on the floor labelled ``hole 1`` / ``spill 2`` (kind and report id)."""
    strips = [_strip3d(np.vstack([t.polygon, t.polygon[:1]])) for t in reported]
    stream.log(
        OBSTRUCTIONS,
        rr.LineStrips3D(
            strips,
            colors=[KIND_RGB.get(t.kind, (250, 170, 60)) for t in reported],
            radii=0.03,
            labels=[f"{t.kind} {t.report_id}" for t in reported],
            class_ids=[int(t.report_id or 0) for t in reported],
        ),
    )


def log_candidates(
    stream: rr.RecordingStream, verdicts: Sequence[CandidateVerdict], top_heights: dict[int, float]
) -> None:
    """Candidate boxes (top face extents, 3 cm tall at the top height [m]) coloured and
    labelled by verdict (``#2 rejected: too_short``)."""
    stream.log(
        CANDIDATES,
        rr.Boxes3D(
            centers=[(*v.center_xy, top_heights.get(v.candidate_id, 0.0)) for v in verdicts],
            half_sizes=[(v.length / 2, v.width / 2, 0.015) for v in verdicts],
            rotation_axis_angles=[rr.RotationAxisAngle(axis=(0.0, 0.0, 1.0), radians=v.yaw) for v in verdicts],
            colors=[VERDICT_RGB[v.verdict] for v in verdicts],
            labels=[v.label for v in verdicts],
            radii=0.01,
        ),
    )


def _arrow(
    stream: rr.RecordingStream, entity: str, pose: Pose2D | None, colour: tuple[int, int, int], label: str
) -> None:
    if pose is None:
        stream.log(entity, rr.Clear(recursive=False))
        return
    vector = (0.4 * math.cos(pose.yaw), 0.4 * math.sin(pose.yaw), 0.0)
    stream.log(
        entity,
        rr.Arrows3D(origins=[(pose.x, pose.y, MARK_Z)], vectors=[vector], colors=[colour], labels=[label], radii=0.03),
    )


def log_targets(
    stream: rr.RecordingStream,
    grasp_stance: Pose2D | None,
    crossing: Pose2D | None,
    carry_route: Sequence[Pose2D] | None,
    drop: Pose2D | None,
) -> None:
    """Where the base stands to grasp, where the object's centre should end up (the
    crossing), the carry route and where the base drops the object."""
    _arrow(stream, f"{TARGETS}/grasp_stance", grasp_stance, (217, 26, 191), "grasp stance (base)")
    _arrow(stream, f"{TARGETS}/carry_crossing", crossing, (250, 200, 0), "carry target: object centre on the crossing")
    _arrow(stream, f"{TARGETS}/drop_pose", drop, (0, 200, 200), "drop pose (base)")
    if carry_route:
        xy = np.array([(p.x, p.y) for p in carry_route], dtype=float)
        stream.log(
            f"{TARGETS}/carry_route",
            rr.LineStrips3D([_strip3d(xy)], colors=[(250, 200, 0)], radii=0.02, labels=["carry route"]),
        )
    else:
        stream.log(f"{TARGETS}/carry_route", rr.Clear(recursive=False))


def log_robot_on_map(stream: rr.RecordingStream, grid: GridSpec, pose: Pose2D) -> None:
    uv = map_pixels(grid, np.array([[pose.x, pose.y]]))
    stream.log(
        MAP_ROBOT, rr.Points2D(uv, colors=[_rgb255(MARKS["robot"])], radii=4.0, draw_order=12.0, labels=["robot"])
    )
