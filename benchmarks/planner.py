"""Benchmark: constraint-relaxed planning against the paper's figures and a plain A* baseline.

Run from the repository root::

    .venv/bin/python benchmarks/planner.py [--json PATH] [--repeats N]

Maps (all cells scanned, 5 cm cells): a building of ``size`` x ``size`` metres with
outer walls, a room on the left (a partition wall with a gap and two boxes), a door to a
1.6 m wide corridor that runs to the right edge, and the goal at the corridor's end.
"open": a hole lies in the room's far corner, off every path; "blocked": a 0.5 m hole
spans the corridor's whole width, so every path must cross it. 10 m gives 200x200 cells,
20 m 400x400.

What is timed: one :func:`plan_relaxed` call, configuration-space layers included (the
costmap is built before the clock starts). The baseline is timed the same way (same
layers, :func:`build_config_space`). Both must return the same cost to 1e-6.

The footprint planner (the PR2's 0.668 m square grown by the behaviours' margin, over
(cell, 16 headings)) is timed beside the disc planner on the same maps, alternating
(``footprint_<case>_<cells>_ms``; target: at most 60 ms on 200x200; ``..._cpu_ms`` is the
same call's CPU time, which other processes on a shared machine do not inflate). ``footprint_gap_passed``:
a 0.75 m doorway is passed aligned by the footprint planner and refused by the disc planner.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import time
from collections.abc import Callable
from functools import partial
from pathlib import Path
from typing import TypeVar

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks.baseline_astar import plan_baseline
from bt_envtool.errors import NoPathFound
from bt_envtool.geometry import Pose2D
from bt_envtool.skills.map.costmap import LayeredCostmap
from bt_envtool.skills.map.footprint import bare_base
from bt_envtool.skills.map.grid import GridSpec
from bt_envtool.skills.navigation.relaxed_planner import PlannerConfig, plan_relaxed

BASE_MARGIN = 0.03  # [m] as bt_envtool.behaviours.navigation.BASE_MARGIN (behaviours are not imported here)

PAPER_OPEN_MS = 1700.0
PAPER_BLOCKED_MS = 14600.0
RESOLUTION = 0.05  # [m]
HOLE_ID = 1
A = TypeVar("A")
B = TypeVar("B")


def building_map(
    size: float, blocked: bool, resolution: float = RESOLUTION
) -> tuple[LayeredCostmap, Pose2D, tuple[float, float]]:
    """The benchmark building (see the module docstring): costmap, start pose, goal [m]."""
    grid = GridSpec.covering(size, size, resolution)
    gx, gy = grid.cell_centers()
    wall = 0.1

    def box(x0: float, x1: float, y0: float, y1: float) -> np.ndarray:
        return (gx >= x0) & (gx < x1) & (gy >= y0) & (gy < y1)

    static = np.zeros(grid.shape, dtype=bool)
    static |= ~box(wall, size - wall, wall, size - wall)  # outer walls
    room_x = 0.5 * size
    corridor_y = 0.45 * size
    half = 0.8  # corridor half-width [m]
    # Room's right wall with a 1.2 m door into the corridor.
    static |= box(room_x, room_x + wall, 0.0, size) & ~box(room_x, room_x + wall, corridor_y - 0.6, corridor_y + 0.6)
    # Corridor walls, from the room to the right edge.
    static |= box(room_x, size, corridor_y - half - wall, corridor_y - half)
    static |= box(room_x, size, corridor_y + half, corridor_y + half + wall)
    # A partition across the lower room with a 1.5 m gap near its right end, and furniture.
    static |= box(0.0, room_x - 1.6, 0.3 * size, 0.3 * size + wall)
    static |= box(0.2 * size, 0.2 * size + 0.8, 0.6 * size, 0.6 * size + 0.5)
    static |= box(0.3 * size, 0.3 * size + 0.6, 0.12 * size, 0.12 * size + 0.6)

    costmap = LayeredCostmap(grid, static)
    costmap.scanned[:] = True
    if blocked:
        hole = box(0.75 * size, 0.75 * size + 0.5, corridor_y - half, corridor_y + half)
    else:
        hole = box(0.05 * size, 0.05 * size + 0.6, 0.85 * size, 0.85 * size + 0.5)
    costmap.obstructions[hole] = HOLE_ID
    start = Pose2D(0.15 * size, 0.15 * size, 0.0)
    goal = (size - 0.7, corridor_y)
    return costmap, start, goal


def _interleaved_medians_ms(
    fns: tuple[Callable[[], A], Callable[[], B]], repeats: int, cpu: list[float] | None = None
) -> tuple[float, float, A, B]:
    """Median wall times [ms] of two functions called alternately ``repeats`` times each
    (so that load from elsewhere hits both alike), and their last results; with ``cpu``,
    the second function's median CPU time [ms] (this process only) is appended to it."""
    times: tuple[list[float], list[float]] = ([], [])
    cpu_times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        a = fns[0]()
        t1 = time.perf_counter()
        c1 = time.process_time()
        b = fns[1]()
        c2 = time.process_time()
        t2 = time.perf_counter()
        times[0].append(1e3 * (t1 - t0))
        times[1].append(1e3 * (t2 - t1))
        cpu_times.append(1e3 * (c2 - c1))
    if cpu is not None:
        cpu.append(statistics.median(cpu_times))
    return statistics.median(times[0]), statistics.median(times[1]), a, b


def door_map(width: float, resolution: float = RESOLUTION) -> tuple[LayeredCostmap, Pose2D, tuple[float, float]]:
    """8 x 4 m, all scanned, a 0.2 m wall across x = 4 with a cell-aligned door of ``width`` [m]."""
    grid = GridSpec.covering(8.0, 4.0, resolution)
    gx, gy = grid.cell_centers()
    static = ~((gx > 0.1) & (gx < 7.9) & (gy > 0.1) & (gy < 3.9))
    static |= (np.abs(gx - 4.0) < 0.1) & (np.abs(gy - 2.0) > width / 2)
    costmap = LayeredCostmap(grid, static)
    costmap.scanned[:] = True
    return costmap, Pose2D(1.5, 2.0, 0.0), (6.5, 2.0)


def gap_passed(footprint_config: PlannerConfig, disc_config: PlannerConfig) -> bool:
    """True when the 0.75 m doorway is passed aligned by the footprint planner (sound, the
    base square to the door inside it) and refused by the disc planner."""
    costmap, start, goal = door_map(0.75)
    try:
        plan_relaxed(costmap, start, goal, disc_config)
        return False
    except NoPathFound:
        pass
    plan = plan_relaxed(costmap, start, goal, footprint_config)
    in_door = [p for p in plan.poses if abs(p.x - 4.0) <= 0.1]
    aligned = all(abs(math.remainder(p.yaw, math.pi / 2)) < 1e-6 for p in in_door)
    return plan.is_sound and bool(in_door) and aligned


def run(repeats: int) -> dict[str, float | bool]:
    """Time every case; assert the planner and the baseline agree; return the figures [ms]."""
    config = PlannerConfig(time_budget_s=60.0)
    footprint = PlannerConfig(footprint=bare_base(BASE_MARGIN), time_budget_s=60.0)
    figures: dict[str, float | bool] = {}
    rows = []
    for cells, size in ((200, 10.0), (400, 20.0)):
        for case in ("open", "blocked"):
            costmap, start, goal = building_map(size, blocked=case == "blocked")
            assert costmap.grid.shape == (cells, cells)
            relaxed = partial(plan_relaxed, costmap, start, goal, config)
            reference = partial(plan_baseline, costmap, start, goal, config)
            ours_ms, base_ms, plan, base = _interleaved_medians_ms((relaxed, reference), repeats)
            assert base is not None, f"baseline found no path on {case} {cells}"
            assert abs(plan.cost - base.cost) <= 1e-6, f"{case} {cells}: planner {plan.cost} != baseline {base.cost}"
            assert plan.is_sound == (case == "open"), f"{case} {cells}: crossed {plan.obstruction_ids}"
            with_footprint = partial(plan_relaxed, costmap, start, goal, footprint)
            cpu: list[float] = []
            _, foot_ms, _, foot = _interleaved_medians_ms((relaxed, with_footprint), repeats, cpu)
            assert foot.is_sound == (case == "open"), f"footprint {case} {cells}: crossed {foot.obstruction_ids}"
            figures[f"{case}_{cells}_ms"] = ours_ms
            figures[f"footprint_{case}_{cells}_ms"] = foot_ms
            figures[f"footprint_{case}_{cells}_cpu_ms"] = cpu[0]
            if case == "blocked":
                figures[f"blocked_{cells}_baseline_ms"] = base_ms
            paper = PAPER_OPEN_MS if case == "open" else PAPER_BLOCKED_MS
            rows.append((f"{case} {cells}x{cells}", paper, ours_ms, base_ms, plan.cost, base.expansions, foot_ms, foot))
    figures["footprint_gap_passed"] = gap_passed(footprint, config)
    print("Constraint-relaxed planning, median wall time [ms] of one call incl. configuration-space layers")
    print(
        f"(median of {repeats} repeats, ours and baseline alternating; baseline = plain penalised heapq A* on "
        "the same layers; paper: Gazebo/ROS, map size unknown; footprint = the PR2 square over 16 headings)"
    )
    print(
        f"{'case':<16}{'paper':>9}{'ours':>9}{'baseline':>10}{'paper/ours':>12}{'base/ours':>11}"
        f"{'cost [m]':>11}{'base exp.':>11}{'footprint':>11}{'fp exp.':>9}{'fp len [m]':>12}"
    )
    for name, paper, ours_t, base_t, cost, expansions, foot_t, foot in rows:
        print(
            f"{name:<16}{paper:>9.0f}{ours_t:>9.2f}{base_t:>10.2f}{paper / ours_t:>12.0f}{base_t / ours_t:>11.1f}"
            f"{cost:>11.2f}{expansions:>11d}{foot_t:>11.2f}{foot.expansions:>9d}{foot.length_m:>12.2f}"
        )
    passed = figures["footprint_gap_passed"]
    print(f"0.75 m doorway passed aligned by the footprint planner, refused by the disc: {passed}")
    return figures


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", type=Path, help="write the figures [ms] to this file")
    parser.add_argument("--repeats", type=int, default=7, help="timed repeats per case (median; default 7)")
    args = parser.parse_args(argv)
    if args.repeats < 1:
        parser.error("--repeats must be at least 1")
    figures = run(args.repeats)
    if args.json:
        args.json.write_text(json.dumps(figures, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
