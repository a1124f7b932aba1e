"""Tracking obstructions across frames and deciding when to report them (paper IV-A).

Driving towards an obstruction reveals it piece by piece, so a per-frame polygon keeps
growing. To spare the planner a replan per frame, a track is *reported* only once its
dimensions have stopped growing for ``stable_frames`` consecutive frames in which it was
observed, or once the robot comes within ``report_distance`` of it (the paper's rule).

* Association: an observation joins every track of its class whose polygon lies within
  ``association_gap`` [m] of it (overlap counts as 0); when it joins several, they merge
  into the oldest (a reported one keeps its report id, the others are announced removed).
* Merge: the track polygon becomes the convex hull of the union. Per-frame hole and spill
  polygons lie inside the true shape (see :mod:`obstruction_detection`), so the union
  converges on it from inside.
* Growth: the largest advance of any side of the axis-aligned bounds [m] or the area gain
  [m^2]; a frame grows the track when either exceeds its epsilon. The first sighting is all
  growth, so ``stable_frames = 1`` reports on the second sighting at the earliest.
* Versions: :attr:`ObstructionTracker.version` rises whenever what planning sees changes:
  a track is newly reported, a reported polygon grew by more than epsilon since it was last
  published, or a reported track was merged away. ``changed_since(v)`` and
  ``removed_since(v)`` tell what changed after version ``v``. Report ids are ints from 1,
  handed out in report order, and never change.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from bt_envtool.geometry import FloatArray, polygon_area
from bt_envtool.skills.perception.observations import ObstructionKind, ObstructionObservation
from bt_envtool.skills.perception.polygons import (
    convex_hull_xy,
    point_polygon_distance,
    polygon_distance,
    polygon_extent,
)

__all__ = ["ObstructionTracker", "TrackedObstruction", "TrackerConfig"]


@dataclass(frozen=True)
class TrackerConfig:
    """Tracking and reporting rules.

    Attributes:
        stable_frames: K, observed frames without growth before a track is reported (>= 1).
        report_distance: D [m], report anything this close to the robot (> 0).
        association_gap: largest gap [m] between an observation and a track to join them.
        growth_epsilon: a side of the bounds advancing more than this [m] is growth.
        area_epsilon: an area gain above this [m^2] is growth.
        min_confidence: ignore observations below this confidence.
        forget_after: drop unreported tracks not seen for this long [s] (inf: never).
    """

    stable_frames: int = 3
    report_distance: float = 1.5
    association_gap: float = 0.2
    growth_epsilon: float = 0.02
    area_epsilon: float = 0.01
    min_confidence: float = 0.0
    forget_after: float = math.inf

    def __post_init__(self) -> None:
        if self.stable_frames < 1:
            raise ValueError(f"stable_frames (K) must be >= 1, got {self.stable_frames}")
        if not self.report_distance > 0.0:
            raise ValueError(f"report_distance (D) must be > 0 [m], got {self.report_distance}")
        if not self.association_gap >= 0.0:
            raise ValueError(f"association_gap must be >= 0 [m], got {self.association_gap}")
        if not (self.growth_epsilon >= 0.0 and self.area_epsilon >= 0.0):
            raise ValueError("growth_epsilon and area_epsilon must be >= 0")
        if not 0.0 <= self.min_confidence <= 1.0:
            raise ValueError(f"min_confidence must lie in [0, 1], got {self.min_confidence}")
        if not self.forget_after > 0.0:
            raise ValueError(f"forget_after must be > 0 [s], got {self.forget_after}")


@dataclass(frozen=True, eq=False)
class TrackedObstruction:
    """A snapshot of one track.

    Attributes:
        track_id: internal id (ints from 1, in creation order).
        kind: ``"hole"`` or ``"spill"``.
        polygon: (M, 2) counter-clockwise convex hull of everything seen [m].
        area: [m^2].
        extent: axis-aligned bounds (xmin, ymin, xmax, ymax) [m].
        observations: frames that contributed.
        stable_count: consecutive observed frames without growth.
        reported: whether planning has been told.
        report_id: id seen by planning (ints from 1) once reported, else None.
        changed_version: tracker version at which planning's view of it last changed.
        confidence: highest observation confidence so far.
        first_seen, last_seen: stamps [s].
    """

    track_id: int
    kind: ObstructionKind
    polygon: FloatArray
    area: float
    extent: FloatArray
    observations: int
    stable_count: int
    reported: bool
    report_id: int | None
    changed_version: int
    confidence: float
    first_seen: float
    last_seen: float


@dataclass
class _Track:
    track_id: int
    kind: ObstructionKind
    polygon: FloatArray
    first_seen: float
    last_seen: float
    confidence: float
    observations: int = 1
    stable_count: int = 0
    report_id: int | None = None
    published: FloatArray | None = None  # polygon when planning was last told
    changed_version: int = 0
    grown_this_frame: bool = field(default=False)

    def snapshot(self) -> TrackedObstruction:
        return TrackedObstruction(
            track_id=self.track_id,
            kind=self.kind,
            polygon=self.polygon.copy(),
            area=polygon_area(self.polygon),
            extent=polygon_extent(self.polygon),
            observations=self.observations,
            stable_count=self.stable_count,
            reported=self.report_id is not None,
            report_id=self.report_id,
            changed_version=self.changed_version,
            confidence=self.confidence,
            first_seen=self.first_seen,
            last_seen=self.last_seen,
        )


def _growth(old: FloatArray, new: FloatArray) -> tuple[float, float]:
    """(largest side advance of the bounds [m], area gain [m^2]) from ``old`` to ``new``."""
    e0, e1 = polygon_extent(old), polygon_extent(new)
    advance = max(e0[0] - e1[0], e0[1] - e1[1], e1[2] - e0[2], e1[3] - e0[3], 0.0)
    return float(advance), polygon_area(new) - polygon_area(old)


class ObstructionTracker:
    """Associates per-frame observations into tracks and reports them to planning."""

    def __init__(self, config: TrackerConfig | None = None) -> None:
        self.config = config or TrackerConfig()
        self._tracks: list[_Track] = []
        self._next_track_id = 1
        self._next_report_id = 1
        self.version = 0
        self._removed: list[tuple[int, int]] = []  # (version, report_id)

    # --- queries ---------------------------------------------------------------------
    def tracks(self) -> list[TrackedObstruction]:
        """Every live track, reported or not."""
        return [t.snapshot() for t in self._tracks]

    def reported(self) -> list[TrackedObstruction]:
        """Tracks planning has been told about, by report id."""
        return sorted((t.snapshot() for t in self._tracks if t.report_id is not None), key=lambda t: t.report_id or 0)

    def changed_since(self, version: int) -> list[TrackedObstruction]:
        """Reported tracks that are new or whose polygon changed after ``version``."""
        return [t for t in self.reported() if t.changed_version > version]

    def removed_since(self, version: int) -> list[int]:
        """Report ids merged into another track after ``version``."""
        return [rid for v, rid in self._removed if v > version]

    # --- update ----------------------------------------------------------------------
    def update(
        self, observations: Sequence[ObstructionObservation], robot_xy: ArrayLike, stamp: float
    ) -> list[TrackedObstruction]:
        """Fold in one frame's observations; returns every live track after the update.

        Args:
            observations: this frame's detections (possibly none).
            robot_xy: the robot base position [m], for the distance rule.
            stamp: frame time [s].
        """
        cfg = self.config
        for track in self._tracks:
            track.grown_this_frame = False
        observed: set[int] = set()
        for obs in observations:
            if obs.confidence < cfg.min_confidence or len(obs.polygon) < 3:
                continue
            found = self._associate(obs)
            if found is None:
                track = _Track(self._next_track_id, obs.kind, obs.polygon.copy(), stamp, stamp, obs.confidence)
                track.grown_this_frame = True
                self._next_track_id += 1
                self._tracks.append(track)
            else:
                track = found
                merged = convex_hull_xy(np.vstack([track.polygon, obs.polygon]))
                advance, gain = _growth(track.polygon, merged)
                if advance > cfg.growth_epsilon or gain > cfg.area_epsilon:
                    track.grown_this_frame = True
                track.polygon = merged
                track.confidence = max(track.confidence, obs.confidence)
                track.last_seen = stamp
                if track.track_id not in observed:
                    track.observations += 1
            observed.add(track.track_id)
        for track in self._tracks:
            if track.track_id in observed and track.observations > 1:
                track.stable_count = 0 if track.grown_this_frame else track.stable_count + 1
        self._forget(stamp)
        self._report(np.asarray(robot_xy, dtype=float).reshape(2))
        return self.tracks()

    def _associate(self, obs: ObstructionObservation) -> _Track | None:
        """The track an observation joins (merging tracks it bridges), or None."""
        matches = [
            t
            for t in self._tracks
            if t.kind == obs.kind and polygon_distance(t.polygon, obs.polygon) <= self.config.association_gap
        ]
        if not matches:
            return None
        # Keep a reported track's id if there is one, else the oldest.
        matches.sort(key=lambda t: (t.report_id is None, t.report_id or 0, t.track_id))
        keep = matches[0]
        for other in matches[1:]:
            keep.polygon = convex_hull_xy(np.vstack([keep.polygon, other.polygon]))
            keep.observations += other.observations
            keep.first_seen = min(keep.first_seen, other.first_seen)
            keep.confidence = max(keep.confidence, other.confidence)
            keep.grown_this_frame = True
            if other.report_id is not None:
                self.version += 1
                self._removed.append((self.version, other.report_id))
            self._tracks.remove(other)
        return keep

    def _forget(self, stamp: float) -> None:
        horizon = self.config.forget_after
        self._tracks = [t for t in self._tracks if t.report_id is not None or stamp - t.last_seen <= horizon]

    def _report(self, robot_xy: FloatArray) -> None:
        cfg = self.config
        for track in self._tracks:
            if track.report_id is None:
                stable = track.stable_count >= cfg.stable_frames
                near = point_polygon_distance(robot_xy, track.polygon) <= cfg.report_distance
                if stable or near:
                    track.report_id = self._next_report_id
                    self._next_report_id += 1
                    self._publish(track)
            elif track.published is not None:
                advance, gain = _growth(track.published, track.polygon)
                if advance > cfg.growth_epsilon or gain > cfg.area_epsilon:
                    self._publish(track)

    def _publish(self, track: _Track) -> None:
        self.version += 1
        track.changed_version = self.version
        track.published = track.polygon.copy()
