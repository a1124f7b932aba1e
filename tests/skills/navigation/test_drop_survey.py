"""The drop stance's survey: which floor the base may stand on to drop an object across a
hole, whether it is seen, and where to look at it from."""

from __future__ import annotations

import math

import numpy as np

from bt_envtool.geometry import Pose2D
from bt_envtool.skills.map.costmap import LayeredCostmap
from bt_envtool.skills.map.grid import GridSpec
from bt_envtool.skills.navigation.drop_survey import DropSurveyConfig, drop_strip, survey_poses, unseen_drop_stance

RES = 0.05
# A corridor x 0..2 along y, 10 m long; a hole across it at y 2.2..2.7; crossed southwards.
CROSSING = Pose2D(1.0, 2.45, -math.pi / 2)
LENGTHS = (0.6, 1.6)  # [m] the shortest and longest board the query admits


def _corridor(seen_north_of: float) -> LayeredCostmap:
    """The corridor with the hole, its floor seen north of ``seen_north_of`` [m] only."""
    grid = GridSpec.covering(2.0, 10.0, RES)
    cm = LayeredCostmap(grid, np.zeros(grid.shape, dtype=bool))
    _, ys = grid.cell_centers()
    cm.obstructions[(ys > 2.2) & (ys < 2.7)] = 1
    cm.scanned[ys > seen_north_of] = True
    return cm


def test_the_strip_runs_from_the_nearest_drop_pose_to_the_farthest_behind_the_crossing() -> None:
    near, far, half = drop_strip(CROSSING, LENGTHS, DropSurveyConfig())
    # The base's front at the nearest drop (0.38 m standoff, a 0.6 m board) and its back at
    # the farthest (0.50 m, 1.6 m): 0.38 + 0.3 - 0.334 and 0.50 + 0.8 + 0.334.
    assert math.isclose(near, 0.346, abs_tol=1e-3) and math.isclose(far, 1.634, abs_tol=1e-3)
    assert math.isclose(half, 0.434, abs_tol=1e-3)


def test_floor_before_the_hole_never_seen_needs_a_survey_and_seen_floor_does_not() -> None:
    config = DropSurveyConfig()
    unseen = unseen_drop_stance(_corridor(seen_north_of=5.0), CROSSING, LENGTHS, config)
    _, ys = _corridor(5.0).grid.cell_centers()
    assert unseen.sum() > 100
    # only floor between the hole's north edge and the strip's far end
    assert ys[unseen].min() > 2.7 and ys[unseen].max() < CROSSING.y + 1.634 + RES
    assert unseen_drop_stance(_corridor(seen_north_of=2.7), CROSSING, LENGTHS, config).sum() == 0


def test_the_survey_poses_face_the_crossing_behind_the_strip_and_off_the_hole() -> None:
    poses = survey_poses(_corridor(seen_north_of=5.0), CROSSING, LENGTHS, DropSurveyConfig())
    assert poses, "the corridor behind the strip is free"
    _, far, _ = drop_strip(CROSSING, LENGTHS, DropSurveyConfig())
    for pose in poses:
        assert math.isclose(pose.yaw, CROSSING.yaw) and math.isclose(pose.x, 1.0)
        assert pose.y >= CROSSING.y + far + 0.3 - 1e-9  # behind the strip: it lies ahead of the camera
    assert [round(p.y - CROSSING.y - far, 2) for p in poses] == [0.3, 0.6, 1.0, 1.5, 2.0]


def test_a_survey_pose_in_a_wall_is_left_out() -> None:
    cm = _corridor(seen_north_of=5.0)
    _, ys = cm.grid.cell_centers()
    far = drop_strip(CROSSING, LENGTHS, DropSurveyConfig())[1]
    cm.static[np.abs(ys - (CROSSING.y + far + 0.3)) < 0.1] = True  # a wall across where the first stands
    poses = survey_poses(cm, CROSSING, LENGTHS, DropSurveyConfig())
    assert poses and all(abs(p.y - (CROSSING.y + far + 0.3)) > 0.4 for p in poses)
