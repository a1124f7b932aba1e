"""Whole episodes in SAPIEN through the runner: what a user checks in report.json.

Each scenario runs once per module (a minute or two of wall time each on two cores); the
assertions share the runs. Scenarios that need manipulation (damaged_building,
oil_spill) are tested where the manipulation subtree is wired in.
"""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import pytest

from bt_envtool.app.run import RunOptions, RunResult, run_episode
from bt_envtool.scenario import Goal, Scenario
from bt_envtool.scenario_loader import load_scenario, resolve_scenario

pytestmark = [pytest.mark.e2e, pytest.mark.sim, pytest.mark.slow]


def _run(name: str | Scenario, out: Path, **options: object) -> RunResult:
    scenario = load_scenario(resolve_scenario(name)) if isinstance(name, str) else name
    opts = RunOptions(out_dir=out, view="none", progress=False, **options)  # type: ignore[arg-type]
    return run_episode(scenario, opts, stdout=open(out.parent / f"{out.name}.stdout", "w"))


@pytest.fixture(scope="module")
def open_corridor(tmp_path_factory: pytest.TempPathFactory) -> RunResult:
    return _run("open_corridor", tmp_path_factory.mktemp("runs") / "open_corridor")


@pytest.fixture(scope="module")
def detour(tmp_path_factory: pytest.TempPathFactory) -> RunResult:
    return _run("detour", tmp_path_factory.mktemp("runs") / "detour")


@pytest.fixture(scope="module")
def no_tool(tmp_path_factory: pytest.TempPathFactory) -> RunResult:
    return _run("no_tool", tmp_path_factory.mktemp("runs") / "no_tool", time_limit_s=600.0)


def test_open_corridor_reaches_the_goal_without_an_object(open_corridor: RunResult) -> None:
    report = open_corridor.report
    assert report["outcome"] == "reached_goal", report["reason"]
    assert report["object_used"] is None and report["obstructions"] == []
    assert report["ground_truth"]["within_goal_tolerance"] and report["ground_truth"]["supported"]
    assert report["counts"]["exploration_poses"] == 0
    assert report["camera_hz"] >= 4.9
    assert open_corridor.report_path is not None
    on_disk = json.loads(open_corridor.report_path.read_text())
    assert on_disk["outcome"] == "reached_goal"
    for picture in ("plan.png", "run.png"):
        assert (open_corridor.report_path.parent / picture).stat().st_size > 1000


def test_detour_drives_around_the_hole(detour: RunResult) -> None:
    report = detour.report
    assert report["outcome"] == "reached_goal", report["reason"]
    assert report["object_used"] is None
    holes = [o for o in report["obstructions"] if o["kind"] == "hole"]
    assert len(holes) == 1 and holes[0]["area_m2"] == pytest.approx(1.0 * 2.2, abs=0.25)
    assert report["ground_truth"]["obstructions_crossed"] == []  # no wheel over the hole
    assert report["ground_truth"]["within_goal_tolerance"]
    assert (detour.report_path.parent / "detection.png").exists()  # type: ignore[union-attr]


def test_no_tool_explores_then_declares_the_task_infeasible(no_tool: RunResult) -> None:
    report = no_tool.report
    assert report["outcome"] == "infeasible_no_object", report["reason"]
    assert "exploration" in report["reason"]
    assert report["counts"]["exploration_poses"] >= 1
    assert report["object_used"] is None
    assert [o["kind"] for o in report["obstructions"]] == ["hole"]
    assert report["sim_time_s"] < 600.0
    assert report["ground_truth"]["supported"]


def test_the_same_seed_gives_the_same_run(open_corridor: RunResult, tmp_path: Path) -> None:
    again = _run("open_corridor", tmp_path / "again")
    assert again.outcome == open_corridor.outcome
    assert again.sim_time_s == open_corridor.sim_time_s
    a, b = open_corridor.final_pose, again.final_pose
    assert math.hypot(a.x - b.x, a.y - b.y) < 1e-6 and abs(a.yaw - b.yaw) < 1e-6
    assert len(again.recorder.trajectory) == len(open_corridor.recorder.trajectory)


def _corridor_with_goal(x: float, y: float, name: str) -> Scenario:
    """open_corridor with another goal (tolerance 0.3 m); its end wall's face is at x = 11.95."""
    return replace(load_scenario(resolve_scenario("open_corridor")), goal=Goal((x, y), 0.3), name=name)


def test_a_goal_055_m_from_the_end_wall_is_reached(tmp_path: Path) -> None:
    """The issue's first symptom: the disc planner (0.53 m plus rasterisation) refused it."""
    result = _run(_corridor_with_goal(11.95 - 0.55, 6.0, "goal_near_end_wall"), tmp_path / "near_wall")
    report = result.report
    assert report["outcome"] == "reached_goal", report["reason"]
    assert report["ground_truth"]["within_goal_tolerance"] and report["ground_truth"]["supported"]


def test_a_goal_inside_a_wall_ends_the_run_at_once_as_unreachable(tmp_path: Path) -> None:
    result = _run(_corridor_with_goal(12.0, 6.0, "goal_in_wall"), tmp_path / "in_wall")
    report = result.report
    assert report["outcome"] == "unreachable_goal", report["reason"]
    assert "(12.00, 6.00)" in report["reason"]
    assert report["sim_time_s"] < 1.0
