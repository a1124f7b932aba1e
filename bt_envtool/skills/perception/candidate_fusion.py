"""Candidate objects fused across views (paper IV-C): per-view clusters become persistent
candidates with stable ids, refined as more views see them, marked missing when a view
sees through where they were, and re-found when they turn up elsewhere
(:class:`CandidateTracker`).

Units: metres, radians, seconds; world frame.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from bt_envtool.geometry import FloatArray, convex_polygons_overlap, points_in_convex_polygon, polygon_area
from bt_envtool.robot import CameraFrame
from bt_envtool.skills.perception.boxes import OrientedBox, inside_any_box
from bt_envtool.skills.perception.observations import Candidate, CandidateStatus, ObjectCluster, RestsOn, frame_problem
from bt_envtool.skills.perception.polygons import convex_hull_xy, min_area_rect

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class FusionConfig:
    """How clusters from many views become persistent candidates.

    Attributes:
        association_distance: a cluster joins a candidate whose top hull it overlaps or
            whose centre lies within this [m]...
        max_height_difference: ...and whose top height differs by less than this [m].
        refind_tolerance: a cluster matching no present candidate re-finds a missing one
            whose length, width and thickness all lie within this [m].
        absence_grid: samples per side of the top face for :meth:`CandidateTracker.check_absence`.
        absence_depth_tol: a sample is seen through when the measured depth exceeds the
            expected one by more than this [m], seen as present within it.
        absence_fraction: share of decided samples seen through to call a candidate missing.
        min_absence_samples: fewest seen-through samples to call a candidate missing.
        thickness_view_share: only views whose top hull covers at least this share of the
            fused top hull measure the thickness (a sliver of the top has an outline that
            is not the object's edge, and the side chain found there can run down its
            support: one such view put a 3 cm board at 0.224 m).
    """

    association_distance: float = 0.3
    max_height_difference: float = 0.1
    refind_tolerance: float = 0.05
    absence_grid: int = 6
    absence_depth_tol: float = 0.05
    absence_fraction: float = 0.6
    min_absence_samples: int = 8
    thickness_view_share: float = 0.25

    def __post_init__(self) -> None:
        for name in ("association_distance", "max_height_difference", "refind_tolerance", "absence_depth_tol"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"FusionConfig.{name} must be > 0, got {getattr(self, name)}")
        if self.absence_grid < 2 or self.min_absence_samples < 1 or not 0.0 < self.absence_fraction <= 1.0:
            raise ValueError("absence_grid >= 2, min_absence_samples >= 1 and absence_fraction in (0, 1] required")
        if not 0.0 <= self.thickness_view_share <= 1.0:
            raise ValueError(f"FusionConfig.thickness_view_share must be in [0, 1], got {self.thickness_view_share}")


@dataclass
class _Fused:
    candidate_id: int
    hull: FloatArray  # union of the top hulls seen [m]
    views: list[ObjectCluster]
    status: CandidateStatus
    moves: int
    first_seen: float
    cached: Candidate | None = None
    stale: bool = False  # the next view starts the hull again (the object may have moved)
    thickness_view_share: float = 0.25

    def thickness(self) -> float:
        """The largest thickness seen by a view whose top hull covers at least
        ``thickness_view_share`` of the fused hull (side faces are only ever under-seen;
        a sliver's outline is not the edge); the largest of all when no view does."""
        fused = polygon_area(self.hull)
        whole = [v.thickness for v in self.views if v.top_area >= self.thickness_view_share * fused]
        return max(whole) if whole else max(v.thickness for v in self.views)

    def estimate(self) -> Candidate:
        """Dimensions from the union of the top hulls (each view's hull lies inside the true
        top face, so their union converges on it); thickness from :meth:`thickness`;
        heights and flatness are medians."""
        if self.cached is None:
            center, yaw, length, width = min_area_rect(self.hull)
            views = self.views
            floor_votes = sum(v.rests_on == "floor" for v in views)
            rests_on: RestsOn = "floor" if 2 * floor_votes > len(views) else "support"
            self.cached = Candidate(
                candidate_id=self.candidate_id,
                center_xy=(float(center[0]), float(center[1])),
                yaw=yaw,
                length=length,
                width=width,
                thickness=self.thickness(),
                top_height=float(np.median([v.top_height for v in views])),
                flatness_rms=float(np.median([v.flatness_rms for v in views])),
                rests_on=rests_on,
                support_height=float(np.median([v.support_height for v in views if v.rests_on == rests_on])),
                top_hull=self.hull.copy(),
                views=len(views),
                status=self.status,
                moves=self.moves,
                first_seen=self.first_seen,
                last_seen=max(v.stamp for v in views),
            )
        return self.cached

    def add(self, cluster: ObjectCluster) -> None:
        if self.stale:  # moved a little where it lay: measure it again from here on
            self.hull, self.views, self.stale = cluster.top_hull.copy(), [cluster], False
        else:
            self.hull = convex_hull_xy(np.vstack([self.hull, cluster.top_hull]))
            self.views.append(cluster)
        self.cached = None

    def reset(self, cluster: ObjectCluster) -> None:
        """Re-found elsewhere: start again from this view."""
        self.hull = cluster.top_hull.copy()
        self.views = [cluster]
        self.status = "present"
        self.moves += 1
        self.cached, self.stale = None, False


class CandidateTracker:
    """Persistent candidate objects fused from per-view clusters (ids are ints from 1)."""

    def __init__(self, config: FusionConfig | None = None) -> None:
        self.config = config or FusionConfig()
        self._fused: list[_Fused] = []
        self._next_id = 1

    def candidates(self, include_missing: bool = False) -> list[Candidate]:
        """Current estimates, by id; missing ones only when asked."""
        return [f.estimate() for f in self._fused if include_missing or f.status == "present"]

    def get(self, candidate_id: int) -> Candidate:
        """One candidate by id (KeyError when unknown)."""
        for f in self._fused:
            if f.candidate_id == candidate_id:
                return f.estimate()
        raise KeyError(f"no candidate {candidate_id}")

    def mark_missing(self, candidate_id: int) -> None:
        """Declare a candidate gone from where it was (picked up, seen moved)."""
        for f in self._fused:
            if f.candidate_id == candidate_id:
                f.status, f.cached = "missing", None
                return
        raise KeyError(f"no candidate {candidate_id}")

    def mark_missing_over(self, polygon: FloatArray, since: float) -> list[int]:
        """Mark missing the present candidates first seen at or after ``since`` [s] whose
        centre lies inside the world ``polygon`` (K, 2) [m]: the object the hands grasped,
        seen rising in them before the self filter knew it was carried (a new candidate
        some 10-15 cm above where it lay, which a later attempt chose and closed on
        nothing). Returns their ids."""
        out = []
        for f in self._fused:
            if f.status == "present" and f.first_seen >= since:
                centre = np.asarray(f.estimate().center_xy, dtype=float)[None, :]
                if len(polygon) >= 3 and points_in_convex_polygon(centre, polygon)[0]:
                    f.status, f.cached = "missing", None
                    out.append(f.candidate_id)
        return out

    def measure_again(self, candidate_id: int) -> None:
        """The candidate may have moved a little where it lies (a grasp touched it and let
        go): it keeps its id and its estimate until the next view that joins it, from which
        its top face is fused again. Without this the union of the hulls seen before and
        after the move is the estimate, longer and wider than the object by the move (the
        wide manipulation benchmark: a board pushed 5 cm and turned 11 degrees by a grasp
        was then estimated 12 cm too long and 14 cm too wide, and the next grasp closed
        beside it)."""
        for f in self._fused:
            if f.candidate_id == candidate_id:
                f.stale = True
                return
        raise KeyError(f"no candidate {candidate_id}")

    def update(self, clusters: Sequence[ObjectCluster]) -> list[Candidate]:
        """Fold one view's clusters in; returns the present candidates.

        A cluster joins the nearest present candidate it overlaps (or whose centre is
        within ``association_distance``) at a similar top height; failing that it re-finds
        a missing candidate of the same dimensions (``moves`` + 1); failing that it starts
        a new candidate.
        """
        for cluster in clusters:
            target = self._associate(cluster)
            if target is not None:
                target.add(cluster)
                continue
            refound = self._refind(cluster)
            if refound is not None:
                refound.reset(cluster)
                continue
            self._fused.append(
                _Fused(
                    self._next_id,
                    cluster.top_hull.copy(),
                    [cluster],
                    "present",
                    0,
                    cluster.stamp,
                    thickness_view_share=self.config.thickness_view_share,
                )
            )
            self._next_id += 1
        return self.candidates()

    def _associate(self, cluster: ObjectCluster) -> _Fused | None:
        cfg = self.config
        best: _Fused | None = None
        best_distance = math.inf
        for f in self._fused:
            if f.status != "present":
                continue
            estimate = f.estimate()
            if abs(estimate.top_height - cluster.top_height) > cfg.max_height_difference:
                continue
            distance = math.dist(estimate.center_xy, cluster.center_xy)
            overlap = (
                len(f.hull) >= 3 and len(cluster.top_hull) >= 3 and convex_polygons_overlap(f.hull, cluster.top_hull)
            )
            if (overlap or distance <= cfg.association_distance) and distance < best_distance:
                best, best_distance = f, distance
        return best

    def _refind(self, cluster: ObjectCluster) -> _Fused | None:
        tol = self.config.refind_tolerance
        for f in self._fused:
            if f.status != "missing":
                continue
            e = f.estimate()
            dims = (abs(e.length - cluster.length), abs(e.width - cluster.width), abs(e.thickness - cluster.thickness))
            if max(dims) <= tol:
                return f
        return None

    def check_absence(self, frame: CameraFrame, exclude: Sequence[OrientedBox] = ()) -> list[int]:
        """Mark present candidates missing where this frame sees through their top face.

        Samples on each top face (inset 3 cm) are projected into the image; a sample is
        *seen through* when the measured depth exceeds its expected depth by more than
        ``absence_depth_tol``, *present* within it, and undecided when something nearer
        hides it, when there is no return or when the measured point is in a self-filter
        box. Returns the ids newly marked missing.
        """
        cfg = self.config
        if frame_problem(frame) is not None:
            return []
        h, w = frame.depth.shape
        newly: list[int] = []
        for f in self._fused:
            if f.status != "present":
                continue
            e = f.estimate()
            g = (np.arange(cfg.absence_grid) + 0.5) / cfg.absence_grid - 0.5
            gu, gv = np.meshgrid(g * max(e.length - 0.06, 0.0), g * max(e.width - 0.06, 0.0))
            c, s = math.cos(e.yaw), math.sin(e.yaw)
            world = np.column_stack(
                [
                    e.center_xy[0] + c * gu.ravel() - s * gv.ravel(),
                    e.center_xy[1] + s * gu.ravel() + c * gv.ravel(),
                    np.full(gu.size, e.top_height),
                ]
            )
            uv, expected_depth, ahead = frame.project(world)
            u, v = np.floor(uv[:, 0]).astype(np.int64), np.floor(uv[:, 1]).astype(np.int64)
            ok = ahead & (u >= 0) & (u < w) & (v >= 0) & (v < h)
            measured = np.zeros(len(world))
            measured[ok] = frame.depth[v[ok], u[ok]]
            ok &= measured > 0
            if exclude and ok.any():
                ok[ok] &= ~inside_any_box(frame.points_world[v[ok], u[ok]], exclude)
            through = ok & (measured > expected_depth + cfg.absence_depth_tol)
            present = ok & (np.abs(measured - expected_depth) <= cfg.absence_depth_tol)
            n_through, n_decided = int(through.sum()), int(through.sum() + present.sum())
            if n_through >= cfg.min_absence_samples and n_through >= cfg.absence_fraction * n_decided:
                f.status, f.cached = "missing", None
                newly.append(f.candidate_id)
                logger.info(
                    "candidate %d seen missing (%d/%d samples see through)", f.candidate_id, n_through, n_decided
                )
        return newly
