"""Obstruction tracking: tracks grow and merge, are reported to planning only once stable
for K frames or within D metres, keep their report ids, and converge on the true hole."""

from __future__ import annotations

import numpy as np
import pytest

from bt_envtool.geometry import polygon_area, rectangle_corners
from bt_envtool.skills.perception.observations import ObstructionKind, ObstructionObservation
from bt_envtool.skills.perception.obstruction_detection import detect_obstructions
from bt_envtool.skills.perception.obstruction_tracking import ObstructionTracker, TrackerConfig
from tests.skills.synthetic_frames import Pit, Scene, head_view, polygon_edge_error, room_walls

FAR_AWAY = (-50.0, -50.0)


def _obs(xmin: float, ymin: float, xmax: float, ymax: float, kind: ObstructionKind = "hole") -> ObstructionObservation:
    poly = rectangle_corners(((xmin + xmax) / 2, (ymin + ymax) / 2), (xmax - xmin, ymax - ymin), 0.0)
    return ObstructionObservation(kind, poly, polygon_area(poly), 0.9, 500, 0.0, 0.0)


def test_partial_views_grow_one_track() -> None:
    tracker = ObstructionTracker(TrackerConfig(stable_frames=2))
    tracker.update([_obs(4.0, 5.2, 4.5, 5.8)], FAR_AWAY, 0.0)
    tracker.update([_obs(4.0, 5.6, 4.5, 6.4)], FAR_AWAY, 0.1)
    (track,) = tracker.update([_obs(4.1, 6.2, 4.5, 6.8)], FAR_AWAY, 0.2)
    assert track.observations == 3
    assert np.allclose(track.extent, [4.0, 5.2, 4.5, 6.8])
    assert track.area == pytest.approx(0.5 * 1.6 - 0.5 * 0.1 * 0.4, abs=1e-6)  # hull of the union
    assert not track.reported  # it grew every frame


def test_reported_only_after_k_stable_frames() -> None:
    k = 3
    tracker = ObstructionTracker(TrackerConfig(stable_frames=k))
    whole = _obs(4.0, 5.2, 4.5, 6.8)
    tracker.update([whole], FAR_AWAY, 0.0)  # first sighting: all growth
    for i in range(1, k):
        tracker.update([whole], FAR_AWAY, float(i))
        assert tracker.reported() == [], f"reported after {i} stable frames"
    tracker.update([], FAR_AWAY, 10.0)  # frames without the track neither count nor reset
    tracker.update([whole], FAR_AWAY, 11.0)
    (reported,) = tracker.reported()
    assert reported.report_id == 1 and reported.stable_count == k


def test_growth_resets_the_stable_count() -> None:
    tracker = ObstructionTracker(TrackerConfig(stable_frames=2, growth_epsilon=0.02))
    tracker.update([_obs(4.0, 5.2, 4.5, 6.0)], FAR_AWAY, 0.0)
    tracker.update([_obs(4.0, 5.2, 4.5, 6.01)], FAR_AWAY, 1.0)  # 1 cm: within epsilon
    tracker.update([_obs(4.0, 5.2, 4.5, 6.5)], FAR_AWAY, 2.0)  # grows: count back to 0
    assert tracker.reported() == []
    tracker.update([_obs(4.0, 5.2, 4.5, 6.5)], FAR_AWAY, 3.0)
    assert tracker.reported() == []
    tracker.update([_obs(4.0, 5.2, 4.5, 6.5)], FAR_AWAY, 4.0)
    assert len(tracker.reported()) == 1


def test_reported_at_once_when_the_robot_is_close() -> None:
    tracker = ObstructionTracker(TrackerConfig(stable_frames=5, report_distance=1.0))
    tracker.update([_obs(4.0, 5.2, 4.5, 6.8)], (2.0, 6.0), 0.0)  # 2 m away
    assert tracker.reported() == []
    tracker.update([], (3.2, 6.0), 1.0)  # 0.8 m away, not even in view
    (reported,) = tracker.reported()
    assert reported.report_id == 1 and reported.stable_count == 0


def test_report_ids_are_stable_and_growth_after_report_marks_a_change() -> None:
    tracker = ObstructionTracker(TrackerConfig(stable_frames=1, report_distance=0.5))
    tracker.update([_obs(4.0, 5.2, 4.5, 6.0), _obs(8.0, 2.0, 8.5, 2.5, "spill")], FAR_AWAY, 0.0)
    tracker.update([_obs(4.0, 5.2, 4.5, 6.0), _obs(8.0, 2.0, 8.5, 2.5, "spill")], FAR_AWAY, 1.0)
    first = {t.kind: t.report_id for t in tracker.reported()}
    assert sorted(first.values(), key=lambda rid: rid or 0) == [1, 2]
    version = tracker.version
    assert tracker.changed_since(version) == []
    # The hole turns out larger: same id, planning is told it changed.
    tracker.update([_obs(4.0, 5.2, 4.5, 6.8)], FAR_AWAY, 2.0)
    changed = tracker.changed_since(version)
    assert [(t.kind, t.report_id) for t in changed] == [("hole", first["hole"])]
    assert np.isclose(changed[0].extent[3], 6.8)
    assert {t.kind: t.report_id for t in tracker.reported()} == first
    # Growth below epsilon is not a change for planning.
    version = tracker.version
    tracker.update([_obs(4.0, 5.2, 4.5, 6.805)], FAR_AWAY, 3.0)
    assert tracker.changed_since(version) == [] and tracker.version == version


def test_classes_are_never_merged_and_far_tracks_stay_apart() -> None:
    tracker = ObstructionTracker(TrackerConfig(association_gap=0.2))
    tracks = tracker.update(
        [_obs(4.0, 5.2, 4.5, 6.8), _obs(4.0, 5.2, 4.5, 6.8, "spill"), _obs(5.0, 5.2, 5.5, 6.8)], FAR_AWAY, 0.0
    )
    assert sorted(t.kind for t in tracks) == ["hole", "hole", "spill"]
    assert len({t.track_id for t in tracks}) == 3


def test_an_observation_bridging_two_reported_tracks_merges_them() -> None:
    tracker = ObstructionTracker(TrackerConfig(stable_frames=1, association_gap=0.05))
    for stamp in (0.0, 1.0):
        tracker.update([_obs(4.0, 5.2, 4.5, 5.8), _obs(4.0, 6.2, 4.5, 6.8)], FAR_AWAY, stamp)
    assert [t.report_id for t in tracker.reported()] == [1, 2]
    version = tracker.version
    tracker.update([_obs(4.0, 5.6, 4.5, 6.4)], FAR_AWAY, 2.0)
    (merged,) = tracker.reported()
    assert merged.report_id == 1 and np.allclose(merged.extent, [4.0, 5.2, 4.5, 6.8])
    assert tracker.removed_since(version) == [2]
    assert [t.report_id for t in tracker.changed_since(version)] == [1]


def test_low_confidence_observations_are_ignored() -> None:
    tracker = ObstructionTracker(TrackerConfig(min_confidence=0.95))
    assert tracker.update([_obs(4.0, 5.2, 4.5, 6.8)], FAR_AWAY, 0.0) == []


@pytest.mark.parametrize(
    "kwargs",
    [
        {"stable_frames": 0},
        {"report_distance": 0.0},
        {"report_distance": -1.0},
        {"association_gap": -0.1},
        {"min_confidence": 1.5},
    ],
)
def test_invalid_tracker_config_is_refused(kwargs: dict[str, float]) -> None:
    with pytest.raises(ValueError):
        TrackerConfig(**kwargs)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("pit", "views"),
    [
        (Pit((4.25, 6.0), (0.5, 1.6)), [(2.0, 5.5), (2.0, 6.5)]),
        (Pit((4.25, 6.0), (0.5, 1.6)), [(2.3, 6.0), (3.0, 6.0)]),
        (Pit((6.0, 3.0), (0.9, 1.4), yaw=0.6), [(4.2, 2.2), (4.4, 4.2), (6.5, 1.2)]),
    ],
    ids=["side-by-side", "approach", "rotated"],
)
def test_tracked_hole_edges_within_3cm_of_truth(pit: Pit, views: list[tuple[float, float]]) -> None:
    scene = Scene(pits=[pit], boxes=room_walls(12.0, 8.0))
    tracker = ObstructionTracker(TrackerConfig(stable_frames=1))
    target = (pit.center[0], pit.center[1], 0.0)
    for stamp, base in enumerate(views):
        tracker.update(detect_obstructions(head_view(scene, base, target, stamp=stamp)), base, float(stamp))
    (track,) = tracker.tracks()
    assert track.kind == "hole"
    assert polygon_edge_error(track.polygon, pit.corners()) < 0.03
    # The far edge included: every true corner is matched within 3 cm.
    corner_gap = np.min(np.linalg.norm(pit.corners()[:, None] - track.polygon[None], axis=-1), axis=1)
    assert corner_gap.max() < 0.03


def test_driving_towards_a_hole_reports_it_once_it_stops_growing() -> None:
    pit = Pit((4.25, 6.0), (0.5, 1.6))
    scene = Scene(pits=[pit], boxes=room_walls(12.0, 8.0))
    tracker = ObstructionTracker(TrackerConfig(stable_frames=3, report_distance=1.0))
    reported_at = None
    # (from 2.9 m to the near edge: within the detection range of 4 m along the optical axis)
    for stamp, x in enumerate(np.arange(1.1, 3.0, 0.3)):
        base = (float(x), 6.0)
        frame = head_view(scene, base, (float(x) + 2.2, 6.0, 0.0), stamp=float(stamp))
        (track,) = tracker.update(detect_obstructions(frame), base, float(stamp))
        if track.reported and reported_at is None:
            reported_at = float(x)
    # The first far views keep growing it; it is reported because it stopped growing,
    # while still farther than D from the robot, and only once (one report id, one version).
    assert reported_at is not None and 4.0 - reported_at > 1.0
    (reported,) = tracker.reported()
    assert reported.report_id == 1 and tracker.version == 1
    assert polygon_edge_error(reported.polygon, pit.corners()) < 0.03
