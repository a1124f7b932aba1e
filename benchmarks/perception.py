"""Benchmark: the perception skills on SAPIEN frames, against the paper's runtimes (V-A).

Run from the repository root::

    .venv/bin/python benchmarks/perception.py [--json PATH] [--frames N]

The PR2 is placed (``world.pr2.reset``) at ``N`` poses (default 24) spread along a
plausible route through ``damaged_building``: from the start round the room past the
board on its pedestal, through the doorway and down the corridor towards the hole. At
each pose the head is aimed at the board while the robot is in the room and at the hole
from the doorway on, and one 640x480 frame is rendered after the head has settled.

What is timed, per frame (each skill three times, the median kept; the table shows the
median over frames):

* render: ``SapienRobot.capture_head`` (scene sync, render, colour + position read-back,
  world point cloud), the first frame excluded (shader compilation);
* obstruction detection: :func:`detect_obstructions` with the robot's self filter (paper:
  74 ms per frame; target <= 10 ms);
* candidate evaluation: :func:`find_object_clusters` + :func:`evaluate_candidates`
  against the query for the hole (inverse affordance mapping of its true polygon crossed
  along the corridor) (paper: 2.72 s per exploration pose; target <= 50 ms);
* scanned space: :func:`update_scanned_space` (not in the paper; for the frame budget);
* frame points: :func:`prepare_frame_points`, the cells and self-filter hits the three
  skills above share (computed once a frame, as the robot does, and handed to each).

The head camera has the Kinect's noise (``--sensor-noise kinect``, the default; ``none``
for the renderer's exact depth), and every frame is cleaned as the robot cleans it
(``filter_depth_frame``, timed too). Then accuracy (``benchmarks/perception_accuracy.py``):
the hole's and spill's edges and the board's size, centre and yaw, per view of
``tests/sim/test_perception.py`` over ``--seeds`` noise seeds (targets: 3 cm, 3 cm, 3 cm
and 3 degrees).

``--json`` writes {"sensor_noise", "detect_ms_median", "candidates_ms_median",
"render_ms_median", "filter_ms_median", "scan_ms_median", "frame_points_ms_median", "frames",
"accuracy": {...}}. The paper's figures
come from a 2013 PC running ROS/PCL on Kinect data; ours from this machine; they are
beside each other for scale, not as a like-for-like race.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks.perception_accuracy import measure_accuracy
from bt_envtool.errors import RenderingUnavailable
from bt_envtool.geometry import Pose2D
from bt_envtool.robot import JointGroup
from bt_envtool.robot_model import SENSOR_NOISE_MODELS
from bt_envtool.scenario_loader import load_scenario, resolve_scenario
from bt_envtool.skills.affordance.inverse_affordance import AffordanceQuery, ObstructionInfo, inverse_affordance_query
from bt_envtool.skills.map.costmap import LayeredCostmap
from bt_envtool.skills.map.static_map import build_occupancy
from bt_envtool.skills.navigation.head_scan import head_angles_to_look_at
from bt_envtool.skills.navigation.relaxed_planner import Violation
from bt_envtool.skills.perception.candidate_evaluation import CandidateEvaluation, evaluate_candidates
from bt_envtool.skills.perception.clusters import find_object_clusters
from bt_envtool.skills.perception.depth_filter import filter_depth_frame
from bt_envtool.skills.perception.frame_points import prepare_frame_points
from bt_envtool.skills.perception.observations import ObjectCluster
from bt_envtool.skills.perception.obstruction_detection import detect_obstructions
from bt_envtool.skills.perception.scanned_space import update_scanned_space
from bt_envtool.skills.perception.self_filter import robot_self_filter
from sim_sapien.robot import SapienRobot
from sim_sapien.world import SapienWorld, WorldConfig

PAPER_DETECT_MS = 74.0
PAPER_CANDIDATES_MS = 2720.0
TARGET_DETECT_MS = 10.0
TARGET_CANDIDATES_MS = 50.0
REPEATS = 3
# The route [m]: round the room (clear of the crate at (2.2, 4.2) and the board at
# (3.5, 5.5)), through the doorway at x = 7 and down the corridor to the hole (x 9.0..9.5).
ROUTE = [
    *((1.5, 2.0), (3.0, 2.4), (4.6, 3.6), (5.0, 5.2), (4.6, 6.6), (2.9, 6.9), (1.9, 6.1), (3.0, 4.6)),
    *((5.0, 4.4), (6.2, 5.8), (7.0, 6.2), (7.6, 5.7), (8.1, 6.1), (8.4, 5.8)),
]
BOARD = (3.5, 5.5, 0.45)
HOLE = (9.25, 6.0, 0.0)
T = TypeVar("T")


def route_poses(n: int) -> list[tuple[Pose2D, tuple[float, float, float]]]:
    """``n`` base poses evenly spaced along :data:`ROUTE`, facing along it, each with what
    the head looks at: the board in the room, the hole from the doorway on."""
    pts = np.asarray(ROUTE, dtype=float)
    seg = np.hypot(*np.diff(pts, axis=0).T)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    out = []
    for d in np.linspace(0.0, s[-1], n):
        k = min(int(np.searchsorted(s, d, side="right")) - 1, len(seg) - 1)
        a, b = pts[k], pts[k + 1]
        xy = a + (d - s[k]) / seg[k] * (b - a)
        yaw = math.atan2(b[1] - a[1], b[0] - a[0])
        target = HOLE if xy[0] > 5.5 else BOARD
        out.append((Pose2D(float(xy[0]), float(xy[1]), yaw), target))
    return out


def timed(fn: Callable[[], T]) -> tuple[T, float]:
    """(result, median wall time [ms]) of ``REPEATS`` calls."""
    times = []
    for _ in range(REPEATS):
        t0 = time.perf_counter()
        result = fn()
        times.append(1000.0 * (time.perf_counter() - t0))
    return result, statistics.median(times)


def hole_query(world: SapienWorld) -> AffordanceQuery:
    """The object search query for the scenario's hole, crossed along the corridor."""
    hole = world.scenario.unknown.holes[0]
    info = ObstructionInfo(1, "hole", tuple((float(x), float(y)) for x, y in hole.polygon))
    return inverse_affordance_query(info, Violation(1, 0, 1, (8.7, 6.0), (9.8, 6.0)))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", type=Path, help="write the medians to this file")
    ap.add_argument("--frames", type=int, default=24, help="frames to render along the route (default 24)")
    ap.add_argument("--sensor-noise", choices=SENSOR_NOISE_MODELS, default="kinect", help="default: kinect")
    ap.add_argument("--seeds", type=int, default=3, help="noise seeds for the accuracy views (default 3)")
    args = ap.parse_args()
    if args.frames < 1:
        print(f"--frames must be at least 1, got {args.frames}", file=sys.stderr)
        return 2
    try:
        scenario = load_scenario(resolve_scenario("damaged_building"))
        world = SapienWorld(scenario, WorldConfig(sensor_noise=args.sensor_noise))
    except RenderingUnavailable as exc:
        print(exc, file=sys.stderr)
        return 2
    robot = SapienRobot(world)
    grid, occupied = build_occupancy(world.scenario.map)
    query = hole_query(world)
    costmap = LayeredCostmap(grid, occupied)
    robot.capture_head()  # the first frame compiles the shaders
    render, detect, candidates, scan, cleaning, preparing = [], [], [], [], [], []
    holes_seen = boards_seen = boards_accepted = 0
    for base, target in route_poses(args.frames):
        world.pr2.reset(base)
        robot.set_joint_targets(JointGroup.HEAD, np.array(head_angles_to_look_at(base, target)))
        robot.step(1.0)
        t0 = time.perf_counter()
        captured = robot.capture_head()
        render.append(1000.0 * (time.perf_counter() - t0))
        assert captured is not None, "no faults in this world"
        frame, ms = timed(lambda: filter_depth_frame(captured))  # noqa: B023
        cleaning.append(ms)
        exclude = robot_self_filter(base)
        # As the robot does: the frame's cells and self-filter hits once, for all three skills.
        points, ms = timed(lambda: prepare_frame_points(frame, grid, exclude))  # noqa: B023
        preparing.append(ms)
        found, ms = timed(lambda: detect_obstructions(frame, exclude=exclude, points=points))  # noqa: B023
        detect.append(ms)
        holes_seen += any(o.kind == "hole" for o in found)

        def evaluate() -> CandidateEvaluation[ObjectCluster]:
            clusters = find_object_clusters(frame, grid, occupied, exclude=exclude, points=points)  # noqa: B023
            return evaluate_candidates(clusters, query, robot_xy=(base.x, base.y))  # noqa: B023

        evaluation, ms = timed(evaluate)
        candidates.append(ms)
        measured = [c.item for c in evaluation.accepted] + [c.item for c in evaluation.rejected]
        boards_seen += any(math.dist(c.center_xy, BOARD[:2]) < 0.3 for c in measured)
        boards_accepted += any(math.dist(c.item.center_xy, BOARD[:2]) < 0.3 for c in evaluation.accepted)
        _, ms = timed(lambda: update_scanned_space(costmap.copy(), frame, exclude=exclude, points=points))  # noqa: B023
        scan.append(ms)

    out: dict[str, object] = {
        "sensor_noise": args.sensor_noise,
        "detect_ms_median": round(statistics.median(detect), 2),
        "candidates_ms_median": round(statistics.median(candidates), 2),
        "render_ms_median": round(statistics.median(render), 2),
        "filter_ms_median": round(statistics.median(cleaning), 2),
        "scan_ms_median": round(statistics.median(scan), 2),
        "frame_points_ms_median": round(statistics.median(preparing), 2),
        "frames": len(render),
    }
    scan_ms = statistics.median(scan)

    def p90(xs: list[float]) -> float:
        return float(np.percentile(xs, 90))

    print(
        f"perception on damaged_building, sensor noise {args.sensor_noise}: {len(render)} frames 640x480 "
        f"along the route, {REPEATS} runs each"
    )
    print(
        f"  the hole detected in {holes_seen} frames; the board seen in {boards_seen}, accepted for the hole in "
        f"{boards_accepted}"
    )
    print(f"  {'':38s} {'paper':>9s} {'ours med':>9s} {'ours p90':>9s} {'target':>8s}")
    rows = [
        (
            "obstruction detection / frame [ms]",
            f"{PAPER_DETECT_MS:.0f}",
            out["detect_ms_median"],
            p90(detect),
            f"<= {TARGET_DETECT_MS:.0f}",
        ),
        (
            "candidate evaluation / view [ms]",
            f"{PAPER_CANDIDATES_MS:.0f}",
            out["candidates_ms_median"],
            p90(candidates),
            f"<= {TARGET_CANDIDATES_MS:.0f}",
        ),
        ("scanned-space update / frame [ms]", "-", scan_ms, p90(scan), "-"),
        ("frame points (shared) / frame [ms]", "-", statistics.median(preparing), p90(preparing), "-"),
        ("render 640x480 / frame [ms]", "-", out["render_ms_median"], p90(render), "-"),
        ("depth cleaning / frame [ms]", "-", out["filter_ms_median"], p90(cleaning), "-"),
    ]
    for name, paper, med, high, goal in rows:
        print(f"  {name:38s} {paper:>9s} {med:9.1f} {high:9.1f} {goal:>8s}")
    accuracy = measure_accuracy(args.sensor_noise, args.seeds)
    out["accuracy"] = accuracy
    print(f"  accuracy per view ({args.seeds if args.sensor_noise != 'none' else 1} seed(s)): median / max")
    for label, key, scale, unit, target in (
        ("hole edges", "hole_edge_m", 100.0, "cm", 3.0),
        ("spill edges", "spill_edge_m", 100.0, "cm", 3.0),
        ("board size (worse side)", "board_size_m", 100.0, "cm", 3.0),
        ("board centre", "board_center_m", 100.0, "cm", 3.0),
        ("board yaw", "board_yaw_deg", 1.0, "deg", 3.0),
    ):
        med, high = accuracy[f"{key}_median"], accuracy[f"{key}_max"]
        shown = "-" if med is None or high is None else f"{float(med) * scale:5.2f} / {float(high) * scale:5.2f}"
        print(f"    {label:26s} {shown:>15s} {unit:3s} (target <= {target:g})")
    print(f"    views where the thing was not found alone: {accuracy['missed_views']}")
    if args.json:
        args.json.write_text(json.dumps(out, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
