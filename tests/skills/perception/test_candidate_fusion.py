"""Candidate fusion: views fuse into one candidate, refined as they add up, that can go
missing and be found again elsewhere."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from bt_envtool.skills.perception.candidate_fusion import CandidateTracker, FusionConfig
from bt_envtool.skills.perception.clusters import find_object_clusters
from tests.skills.perception.board_scene import (
    BAD_FRAMES,
    BOARD_CENTER,
    BOARD_YAW,
    CRATE,
    GRID,
    STATIC,
    WALLS,
    bad_frame,
    board_view,
    near,
    yaw_error,
)
from tests.skills.synthetic_frames import Box, Scene, board_on_pedestal, head_view


def test_views_fuse_into_one_refined_candidate() -> None:
    tracker = CandidateTracker()
    # Five poses; the first two see the board cut by the image border.
    views = [board_view(0.3, 1.5, target_z=1.1), board_view(1.5, 1.5, target_z=1.0)]
    views += [board_view(a, d, stamp=float(i)) for i, (a, d) in enumerate([(2.5, 2.0), (4.0, 2.2), (5.5, 1.8)])]
    partial = near(find_object_clusters(views[0], GRID, STATIC), BOARD_CENTER, 1.0)
    assert partial and partial[0].clipped and partial[0].length * partial[0].width < 0.9 * 0.8
    for frame in views:
        tracker.update(near(find_object_clusters(frame, GRID, STATIC), BOARD_CENTER, 1.0))
    (candidate,) = tracker.candidates()
    assert candidate.views == 5 and candidate.candidate_id == 1
    assert candidate.length == pytest.approx(1.0, abs=0.03) and candidate.width == pytest.approx(0.8, abs=0.03)
    assert math.dist(candidate.center_xy, BOARD_CENTER) < 0.03
    assert math.degrees(yaw_error(candidate.yaw, BOARD_YAW)) < 3.0


def test_a_candidate_seen_gone_goes_missing_and_is_found_again_elsewhere() -> None:
    tracker = CandidateTracker(FusionConfig())
    tracker.update(near(find_object_clusters(board_view(0.0, 2.0), GRID, STATIC), BOARD_CENTER))
    (before,) = tracker.candidates()
    assert tracker.check_absence(board_view(0.5, 2.0)) == []  # still there
    empty = Scene(boxes=[Box((6.0, 4.0, 0.225), (0.4, 0.4, 0.45), BOARD_YAW), *WALLS])  # pedestal only
    assert tracker.check_absence(board_view(0.5, 2.0, scene=empty)) == [before.candidate_id]
    assert tracker.candidates() == [] and tracker.get(before.candidate_id).status == "missing"
    # The same board, now lying across somewhere else on the floor.
    moved = Scene(boxes=[Box((3.0, 6.0, 0.015), (1.0, 0.8, 0.03), 1.2), *WALLS])
    frame = head_view(moved, (1.5, 5.0), (3.0, 6.0, 0.0))
    (again,) = tracker.update(near(find_object_clusters(frame, GRID, STATIC), (3.0, 6.0)))
    assert again.candidate_id == before.candidate_id and again.moves == 1 and again.status == "present"
    assert math.dist(again.center_xy, (3.0, 6.0)) < 0.03 and again.rests_on == "floor"


@BAD_FRAMES
def test_bad_frames_mark_nothing_missing(depth: np.ndarray, points: np.ndarray) -> None:
    assert CandidateTracker().check_absence(bad_frame(depth, points)) == []


def test_invalid_config_is_refused() -> None:
    with pytest.raises(ValueError):
        FusionConfig(association_distance=0.0)


def test_a_sliver_of_the_top_does_not_make_a_board_thick() -> None:
    # Measured in a generated building: one view saw 1 % of a board's top; its outline ran
    # above the pedestal's side, whose points made a 0.224 m "side". The other views: 3 cm.
    (whole,) = near(find_object_clusters(board_view(2.5, 2.0), GRID, STATIC), BOARD_CENTER, 1.0)
    corner = whole.top_hull[0]
    sliver_hull = corner + np.array([[0.0, 0.0], [0.08, 0.0], [0.08, 0.08], [0.0, 0.08]])
    sliver = dataclasses.replace(whole, top_hull=sliver_hull, thickness=0.224, stamp=1.0)
    tracker = CandidateTracker()
    tracker.update([whole])
    tracker.update([sliver])
    (candidate,) = tracker.candidates()
    assert candidate.views == 2
    assert candidate.thickness == pytest.approx(whole.thickness) and candidate.thickness < 0.06
    # A view that saw most of the top does measure a thick object.
    tracker.update([dataclasses.replace(whole, thickness=0.4, stamp=2.0)])
    (candidate,) = tracker.candidates()
    assert candidate.thickness == pytest.approx(0.4)


def test_a_board_a_grasp_pushed_is_measured_again_from_where_it_lies_now() -> None:
    tracker = CandidateTracker()
    for angle, distance in [(2.5, 2.0), (4.0, 2.2), (5.5, 1.8)]:
        tracker.update(near(find_object_clusters(board_view(angle, distance), GRID, STATIC), BOARD_CENTER, 1.0))
    (before,) = tracker.candidates()
    # A failed grasp pushed the board 6 cm along its length and turned it by 5 degrees.
    yaw = BOARD_YAW + math.radians(5.0)
    centre = (BOARD_CENTER[0] + 0.06 * math.cos(BOARD_YAW), BOARD_CENTER[1] + 0.06 * math.sin(BOARD_YAW))
    pushed = Scene(boxes=[*board_on_pedestal(centre, yaw), *WALLS])
    tracker.measure_again(before.candidate_id)
    for angle, distance in [(2.5, 2.0), (4.0, 2.2), (5.5, 1.8)]:
        frame = board_view(angle, distance, scene=pushed)
        tracker.update(near(find_object_clusters(frame, GRID, STATIC), BOARD_CENTER, 1.0))
    (after,) = tracker.candidates()
    assert after.candidate_id == before.candidate_id and after.moves == 0
    assert after.length == pytest.approx(1.0, abs=0.03) and after.width == pytest.approx(0.8, abs=0.03)
    assert math.dist(after.center_xy, centre) < 0.03
    assert math.degrees(yaw_error(after.yaw, yaw)) < 3.0


def test_what_was_seen_of_a_board_rising_in_the_hands_leaves_no_candidate_where_it_lay() -> None:
    tracker = CandidateTracker()
    tracker.update(near(find_object_clusters(board_view(4.0, 2.2), GRID, STATIC), BOARD_CENTER, 1.0))
    (board,) = tracker.candidates()
    # The hands lift it 15 cm at t = 10 s; the camera sees it there before the robot knows it holds it.
    pedestal, resting = board_on_pedestal(BOARD_CENTER, BOARD_YAW)
    lifted = Box((*resting.center[:2], resting.center[2] + 0.15), resting.size, resting.yaw, resting.rgb)
    rising = Scene(boxes=[pedestal, lifted, CRATE, *WALLS])
    tracker.update(
        near(find_object_clusters(board_view(4.0, 2.2, scene=rising, stamp=10.0), GRID, STATIC), BOARD_CENTER, 1.0)
    )
    (ghost,) = [c for c in tracker.candidates() if c.candidate_id != board.candidate_id]
    assert ghost.top_height == pytest.approx(0.63, abs=0.03)
    # The grasp succeeded: the board is gone from where it lay, and so is what was seen of it rising.
    tracker.mark_missing(board.candidate_id)
    assert tracker.mark_missing_over(board.top_hull, since=10.0) == [ghost.candidate_id]
    assert tracker.candidates() == []
