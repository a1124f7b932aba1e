"""Pictures of a run, drawn with matplotlib (Agg) for a person to read: each has a title
naming the scenario, the time and what is shown, and a legend for every colour; the map
pictures have axes in metres and a scale bar (:mod:`bt_envtool.app.map_figures`).

* ``detection.png``: the head frame in which the first obstruction was reported, with its
  outline projected through the frame's intrinsics and pose, and its measured length and
  width (the paper's Fig. 4a);
* ``plan.png``: the costmap layers with the relaxed plan and its violating stretches
  (Fig. 4b): the first plan that crossed an obstruction, else the last plan;
* ``run.png``: the final costmap, the base's trajectory and where the candidate objects
  were perceived over time;
* ``candidates.png``: the map with every candidate's box labelled with its verdict
  (:mod:`bt_envtool.app.candidate_verdicts`).

Each ``*_figure`` function returns the ``Figure`` (tests read its legend back);
:func:`write_pictures` saves the ones there is material for.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Polygon

from bt_envtool.app.candidate_verdicts import VERDICT_MEANING, VERDICTS, VerdictSnapshot
from bt_envtool.app.detection_figure import detection_figure
from bt_envtool.app.map_figures import MARKS, MapFigure, save_figure
from bt_envtool.app.report import PlanSnapshot, RunRecorder
from bt_envtool.geometry import Pose2D, rectangle_corners
from bt_envtool.skills.map.costmap import LayeredCostmap

_log = logging.getLogger(__name__)

VERDICT_COLOURS: dict[str, tuple[float, float, float]] = {
    "target": (0.85, 0.1, 0.75),
    "suitable": (0.1, 0.6, 0.2),
    "rejected": (0.85, 0.15, 0.1),
    "excluded": (0.45, 0.45, 0.45),
    "not judged": (0.15, 0.35, 0.8),
}


def _start_and_goal(fig: MapFigure, start: tuple[float, float] | None, goal: tuple[float, float]) -> None:
    if start is not None:
        fig.ax.plot(*start, "o", color=MARKS["start"], markersize=9, markeredgecolor="white")
        fig.line_entry(MARKS["start"], "start", marker="o")
    fig.ax.plot(*goal, "*", color=MARKS["goal"], markersize=14, markeredgecolor="white")
    fig.line_entry(MARKS["goal"], "goal", marker="*")


def plan_figure(snapshot: PlanSnapshot, goal: tuple[float, float], scenario: str) -> Figure:
    """The costmap the plan was made on, the plan in blue, each violating stretch in red."""
    plan = snapshot.plan
    what = (
        "sound (crosses no obstruction)"
        if plan.is_sound
        else "crosses obstruction " + ", ".join(map(str, plan.obstruction_ids))
    )
    fig = MapFigure(
        snapshot.costmap,
        f"{scenario}: the relaxed plan at t = {snapshot.stamp:.1f} s\n{plan.length_m:.1f} m long, {what}",
    )
    xy = np.array([(p.x, p.y) for p in plan.poses], dtype=float)
    fig.ax.plot(xy[:, 0], xy[:, 1], "-", color=MARKS["plan"], linewidth=2.0)
    fig.line_entry(MARKS["plan"], "relaxed plan")
    for v in plan.violations:
        lo, hi = max(v.entry_index - 1, 0), min(v.exit_index + 2, len(xy))
        fig.ax.plot(xy[lo:hi, 0], xy[lo:hi, 1], "-", color=MARKS["violation"], linewidth=4.0)
        fig.line_entry(MARKS["violation"], "stretch crossing an obstruction", width=4.0)
    _start_and_goal(fig, (float(xy[0, 0]), float(xy[0, 1])), goal)
    return fig.finish()


def run_figure(
    recorder: RunRecorder,
    costmap: LayeredCostmap,
    goal: tuple[float, float],
    used_candidate: int | None,
    scenario: str,
    stamp: float,
) -> Figure:
    """The final costmap, the base's trajectory, candidate positions over time (shaded by
    the time they were seen; the used object's in magenta), start and goal."""
    fig = MapFigure(
        costmap,
        f"{scenario}: the run until t = {stamp:.1f} s\nthe base's trajectory and where candidate objects were seen",
    )
    track = np.array([(t, cid, x, y) for t, cid, x, y in recorder.candidate_track], dtype=float).reshape(-1, 4)
    if len(track):
        used = track[:, 1] == (used_candidate if used_candidate is not None else -1)
        others = track[~used]
        if len(others):
            dots = fig.ax.scatter(others[:, 2], others[:, 3], c=others[:, 0], cmap="viridis", s=10, zorder=3)
            bar_ax = fig.figure.add_axes((0.66, 0.16, 0.25, 0.03))
            fig.figure.colorbar(dots, cax=bar_ax, orientation="horizontal", label="candidate seen at t [s]")
            fig.legend_entry(
                fig.ax.scatter([], [], c=[[0.13, 0.57, 0.55]], s=10), "candidate position (colour: time seen)"
            )
        if used.any():
            fig.ax.scatter(track[used, 2], track[used, 3], color=MARKS["used"], s=12, zorder=4)
            fig.legend_entry(fig.ax.scatter([], [], color=MARKS["used"], s=12), "the used object's positions")
    xy = np.array([(x, y) for _, x, y, _ in recorder.trajectory], dtype=float).reshape(-1, 2)
    if len(xy):
        fig.ax.plot(xy[:, 0], xy[:, 1], "-", color=MARKS["trajectory"], linewidth=1.6, zorder=5)
        fig.line_entry(MARKS["trajectory"], "base trajectory (odometry)", width=1.6)
    _start_and_goal(fig, (float(xy[0, 0]), float(xy[0, 1])) if len(xy) else None, goal)
    return fig.finish()


def candidates_figure(
    snapshot: VerdictSnapshot,
    costmap: LayeredCostmap,
    goal: tuple[float, float],
    scenario: str,
    robot: Pose2D | None = None,
) -> Figure:
    """Every candidate's box on the map, coloured and labelled by its verdict."""
    query = snapshot.query
    need = (
        "no query yet"
        if query is None
        else f"query: >= {query.min_length:.2f} m long, >= {query.min_width:.2f} m wide, "
        f"<= {query.max_thickness * 100:.0f} cm thick"
    )
    fig = MapFigure(costmap, f"{scenario}: candidate objects and their verdicts at t = {snapshot.stamp:.1f} s\n{need}")
    for verdict in VERDICTS:  # the legend in this order
        if any(v.verdict == verdict for v in snapshot.verdicts):
            colour = VERDICT_COLOURS[verdict]
            patch = Polygon(np.zeros((3, 2)), facecolor=(*colour, 0.35), edgecolor=colour)
            fig.legend_entry(patch, VERDICT_MEANING[verdict])
    placed: list[tuple[float, float, float, float]] = []
    for v in sorted(snapshot.verdicts, key=lambda v: -VERDICTS.index(v.verdict)):  # the target drawn last, on top
        colour = VERDICT_COLOURS[v.verdict]
        corners = rectangle_corners(v.center_xy, (v.length, v.width), v.yaw)
        fig.ax.add_patch(Polygon(corners, closed=True, facecolor=(*colour, 0.35), edgecolor=colour, linewidth=1.8))
        text = f"#{v.candidate_id} {v.verdict}"
        x, y = _free_label_spot(placed, v.center_xy[0] + 0.15, v.center_xy[1] + 0.1, 0.13 * len(text), 0.3)
        fig.ax.text(
            x,
            y,
            text,
            fontsize=8,
            color=colour,
            fontweight="bold",
            va="bottom",
            bbox={"boxstyle": "round,pad=0.15", "facecolor": "white", "edgecolor": "none", "alpha": 0.8},
            zorder=6,
        )
    lines = [v.label for v in snapshot.verdicts[:MAX_LISTED]]
    if len(snapshot.verdicts) > MAX_LISTED:
        lines.append(f"... and {len(snapshot.verdicts) - MAX_LISTED} more")
    fig.figure.text(0.64, 0.09, "\n".join(["every candidate:", *lines]), fontsize=7.5, va="bottom", ha="left")
    if robot is not None:
        fig.ax.plot(robot.x, robot.y, "s", color=MARKS["robot"], markersize=8)
        fig.line_entry(MARKS["robot"], "robot (odometry)", marker="s")
    _start_and_goal(fig, None, goal)
    return fig.finish()


MAX_LISTED = 12  # candidates listed with their reasons beside the map


def _free_label_spot(
    placed: list[tuple[float, float, float, float]], x: float, y: float, width: float, height: float
) -> tuple[float, float]:
    """Where a label of ``width`` x ``height`` [m] goes at (x, y) or stacked above it, clear
    of the labels ``placed`` before (their boxes, updated here)."""
    for _ in range(12):
        box = (x, y, x + width, y + height)
        if not any(box[0] < b[2] and b[0] < box[2] and box[1] < b[3] and b[1] < box[3] for b in placed):
            break
        y += height
    placed.append((x, y, x + width, y + height))
    return x, y


def write_pictures(
    out_dir: Path,
    recorder: RunRecorder,
    final_costmap: LayeredCostmap,
    goal: tuple[float, float],
    used_candidate: int | None,
    scenario: str = "",
    stamp: float = 0.0,
) -> dict[str, str]:
    """Write the pictures there is material for; returns name -> file name."""
    out_dir.mkdir(parents=True, exist_ok=True)
    figures: dict[str, Figure] = {}
    if recorder.first_detection is not None:
        figures["detection"] = detection_figure(recorder.first_detection, scenario)
    plan = recorder.first_blocked_plan or recorder.last_plan
    if plan is not None:
        figures["plan"] = plan_figure(plan, goal, scenario)
    figures["run"] = run_figure(recorder, final_costmap, goal, used_candidate, scenario, stamp)
    verdicts = recorder.candidate_verdicts
    if verdicts is not None and verdicts.verdicts:
        pose = recorder.trajectory_pose_at(verdicts.stamp)
        costmap = recorder.candidate_costmap or final_costmap
        figures["candidates"] = candidates_figure(verdicts, costmap, goal, scenario, pose)
    written: dict[str, str] = {}
    for name, figure in figures.items():
        save_figure(figure, out_dir / f"{name}.png")
        written[name] = f"{name}.png"
    return written
