"""The obstruction layer written from reported tracks: each reported polygon's cells carry
its report id, a later report wins where two overlap, and what is no longer reported is
cleared."""

from __future__ import annotations

import numpy as np

from bt_envtool.geometry import rectangle_corners
from bt_envtool.skills.map.costmap import LayeredCostmap, rasterise_obstructions
from bt_envtool.skills.map.grid import GridSpec
from bt_envtool.skills.perception.obstruction_tracking import TrackedObstruction

RES = 0.05


def _track(report_id: int, center: tuple[float, float], size: tuple[float, float]) -> TrackedObstruction:
    polygon = rectangle_corners(center, size, 0.0)
    return TrackedObstruction(
        track_id=report_id,
        kind="hole",
        polygon=polygon,
        area=size[0] * size[1],
        extent=np.concatenate([polygon.min(axis=0), polygon.max(axis=0)]),
        observations=3,
        stable_count=3,
        reported=True,
        report_id=report_id,
        changed_version=1,
        confidence=1.0,
        first_seen=0.0,
        last_seen=1.0,
    )


def test_reported_polygons_are_written_with_their_ids_and_stale_ones_cleared() -> None:
    grid = GridSpec.covering(4.0, 2.0, RES)
    costmap = LayeredCostmap(grid, np.zeros(grid.shape, dtype=bool))
    first = _track(1, (1.0, 1.0), (0.5, 0.5))
    second = _track(2, (1.4, 1.0), (0.5, 0.5))  # overlaps the first over x 1.15..1.25
    rasterise_obstructions(costmap, [first, second])
    assert costmap.obstructions[grid.world_to_cell(0.9, 1.0)] == 1
    assert costmap.obstructions[grid.world_to_cell(1.2, 1.0)] == 2, "the later report wins the overlap"
    assert costmap.obstructions[grid.world_to_cell(1.5, 1.0)] == 2
    assert costmap.obstructions[grid.world_to_cell(3.0, 1.0)] == 0
    # 0.5 m x 0.5 m at 5 cm cells, edges on cell boundaries: exactly 10 x 10 cells.
    assert int((costmap.obstructions == 1).sum()) == 100 - 10 * 2
    rasterise_obstructions(costmap, [second])
    assert costmap.obstructions[grid.world_to_cell(0.9, 1.0)] == 0, "no longer reported: cleared"
    assert int((costmap.obstructions == 2).sum()) == 100
