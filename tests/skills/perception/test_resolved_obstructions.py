"""A resolved obstruction stays resolved: the parts of a covered spill still seen beside
the board join the spill's own track (no new obstruction is reported for them), and the
costmap keeps the board's region drivable while the tracker rewrites the obstruction
layer; a hole further on is a track of its own."""

from __future__ import annotations

import numpy as np

from bt_envtool.geometry import polygon_area, rectangle_corners
from bt_envtool.skills.map.costmap import LayeredCostmap, rasterise_obstructions
from bt_envtool.skills.map.grid import GridSpec
from bt_envtool.skills.perception.observations import ObstructionObservation
from bt_envtool.skills.perception.obstruction_tracking import ObstructionTracker
from bt_envtool.skills.perception.placement_check import mark_traversable

GRID = GridSpec.covering(12.0, 8.0, 0.05)
SPILL = rectangle_corners((8.375, 6.0), (0.75, 1.9), 0.0)  # across the corridor y 5.05-6.95
BOARD = rectangle_corners((8.375, 6.0), (0.9, 0.7), 0.0)  # the drivable region the placed board gives
HOLE = rectangle_corners((10.275, 6.0), (0.55, 1.9), 0.0)


def _seen(kind: str, polygon: np.ndarray, stamp: float) -> ObstructionObservation:
    p = np.asarray(polygon, dtype=float)
    return ObstructionObservation(kind, p, abs(polygon_area(p)), 1.0, 400, 0.0, stamp)  # type: ignore[arg-type]


def test_a_covered_spill_seen_beside_the_board_is_still_the_same_resolved_obstruction() -> None:
    tracker = ObstructionTracker()
    tracker.update([_seen("spill", SPILL, 0.0)], (7.5, 6.0), 0.0)  # close: reported at once
    (spill,) = tracker.reported()
    costmap = LayeredCostmap(GRID, np.zeros(GRID.shape, dtype=bool))
    rasterise_obstructions(costmap, tracker.reported())
    mark_traversable(costmap, BOARD)
    # Later frames see only the strips of oil either side of the board, and the hole beyond.
    south = rectangle_corners((8.375, 5.3), (0.7, 0.45), 0.0)
    north = rectangle_corners((8.375, 6.7), (0.7, 0.45), 0.0)
    for k in range(1, 6):
        tracker.update([_seen("spill", south, k), _seen("spill", north, k), _seen("hole", HOLE, k)], (9.5, 6.0), k)
        rasterise_obstructions(costmap, tracker.reported())
    reported = tracker.reported()
    assert [(t.kind, t.report_id) for t in reported] == [("spill", spill.report_id), ("hole", 2)]
    active = costmap.active_obstructions()
    assert active[GRID.world_to_cell(8.375, 6.0)] == 0  # the board's region stays drivable
    assert active[GRID.world_to_cell(8.375, 5.2)] == spill.report_id  # the oil beside it does not
    assert active[GRID.world_to_cell(10.275, 6.0)] == 2  # the hole is what blocks now
