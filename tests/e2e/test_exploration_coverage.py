"""Exploration in SAPIEN (paper IV-C): waypoints that cover the reachable floor, and how
soon the board is seen."""

from __future__ import annotations

import io
from typing import Any

import numpy as np
import py_trees
import pytest

from bt_envtool.app.run import RunOptions, run_episode
from bt_envtool.behaviours import keys
from bt_envtool.geometry import points_in_convex_polygon, rectangle_corners
from bt_envtool.scenario_loader import load_scenario, resolve_scenario

pytestmark = [pytest.mark.e2e, pytest.mark.sim, pytest.mark.slow]


def _get(key: str) -> Any:
    bb = py_trees.blackboard.Blackboard
    return bb.get(key) if bb.exists(key) else None


def test_exploration_covers_the_reachable_room_floor_and_sees_the_board() -> None:
    scenario = load_scenario(resolve_scenario("damaged_building"))
    seen_board_at: list[int] = []
    final: dict[str, Any] = {}

    def watch(episode: Any) -> str | None:
        boards = [c for c in _get(keys.CANDIDATES) or [] if c.length > 0.9 and c.width > 0.7]
        if boards and not seen_board_at:
            seen_board_at.append(int(_get(keys.EXPLORATION_POSES) or 0))
        error = _get(keys.ERROR)
        if error is not None and error.code == "exploration_exhausted":
            final["costmap"] = episode.services.costmap.copy()
            return "explored"
        return "time limit of the test" if episode.robot.time > 600 else None

    result = run_episode(
        scenario,
        RunOptions(tree="trees.survey:create_root", out_dir=None, view="none", progress=False, stop_when=watch),
        stdout=io.StringIO(),
        stderr=io.StringIO(),
    )
    assert result.reason == "explored", result.reason
    costmap = final["costmap"]
    # Ground truth (scoring): the room's floor, x < 7, that the base or its camera can get
    # at: free in the map, not under or within 0.3 m of an object, 0.15 m off the walls.
    grid = costmap.grid
    xs, ys = grid.cell_centers()
    floor = (xs > 0.15) & (xs < 6.85) & (ys > 0.15) & (ys < 7.85) & ~costmap.static
    pts = np.column_stack([xs.ravel(), ys.ravel()])
    for obj in scenario.unknown.objects:
        corners = rectangle_corners(obj.pose[:2], obj.size[:2], obj.pose[3])
        floor &= ~points_in_convex_polygon(pts, corners, margin=0.3).reshape(grid.shape)
    for box in scenario.map.boxes:
        corners = rectangle_corners(box.center, box.size[:2], box.yaw)
        floor &= ~points_in_convex_polygon(pts, corners, margin=0.15).reshape(grid.shape)
    covered = float((costmap.scanned & floor).sum() / floor.sum())
    print(
        f"exploration: {100 * covered:.1f} % of the room floor seen; "
        f"board first seen after {seen_board_at[0] if seen_board_at else None} exploration poses"
    )
    assert covered >= 0.90
    assert seen_board_at and seen_board_at[0] <= 12
