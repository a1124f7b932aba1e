"""What perception reports, and whether a camera frame can be used at all.

* :class:`ObstructionObservation`: one hole or spill (:data:`ObstructionKind`) seen in one
  frame.
* :class:`ObjectCluster` (one object measured in one view) and :class:`Candidate` (an
  object fused over views); both provide :class:`ObjectMeasurement`, what candidate
  evaluation reads.
* :class:`CandidateQuery`: the duck-typed object-search query (``AffordanceQuery`` in
  :mod:`bt_envtool.skills.affordance.inverse_affordance` satisfies it without being
  imported here).
* :func:`frame_problem`: why a frame cannot be used, or None.

Dataclasses that hold numpy arrays compare by identity (``eq=False``).

Units: metres, radians. Frame: world, x/y on the floor, z up; the floor is z = 0.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Literal, Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from bt_envtool.geometry import FloatArray, polygon_area
from bt_envtool.robot import CameraFrame
from bt_envtool.skills.perception.boxes import OrientedBox, TopFaceBox

ObstructionKind = Literal["hole", "spill"]
RestsOn = Literal["floor", "support"]
CandidateStatus = Literal["present", "missing"]


@dataclass(frozen=True, eq=False)
class ObstructionObservation:
    """One obstruction seen in one frame.

    Attributes:
        kind: ``"hole"`` (a negative obstacle) or ``"spill"`` (a dark patch flush with the floor).
        polygon: (M, 2) convex, counter-clockwise, world xy [m].
        area: polygon area [m^2].
        confidence: in [0, 1]; grows with the pixel count, shrinks with border clipping.
        n_pixels: supporting (sampled) pixels after mask cleaning.
        clipped_fraction: share in [0, 1] of the component's outline on the image border.
        stamp: frame time [s].
    """

    kind: ObstructionKind
    polygon: FloatArray
    area: float
    confidence: float
    n_pixels: int
    clipped_fraction: float
    stamp: float


@runtime_checkable
class CandidateQuery(Protocol):
    """What object search needs to know about a suitable object (inverse affordance).

    Lengths [m], mass [kg]. ``min_*`` are what the obstruction demands; ``max_*`` are what
    the robot can manipulate. ``require_flat_top``: the top must be a plane (to drive on).
    """

    @property
    def min_length(self) -> float: ...

    @property
    def min_width(self) -> float: ...

    @property
    def max_thickness(self) -> float: ...

    @property
    def max_length(self) -> float: ...

    @property
    def max_width(self) -> float: ...

    @property
    def max_mass(self) -> float: ...

    @property
    def require_flat_top(self) -> bool: ...


class ObjectMeasurement(Protocol):
    """What candidate evaluation reads from a measured object (a cluster or a candidate)."""

    @property
    def center_xy(self) -> tuple[float, float]: ...  # [m]

    @property
    def length(self) -> float: ...  # longer top-face extent [m]

    @property
    def width(self) -> float: ...  # shorter top-face extent [m]

    @property
    def thickness(self) -> float: ...  # [m]

    @property
    def flatness_rms(self) -> float: ...  # top-face plane-fit residual RMS [m]

    @property
    def rests_on(self) -> RestsOn: ...


@dataclass(frozen=True, eq=False)
class ObjectCluster(TopFaceBox):
    """One object measured in one frame.

    Attributes:
        center_xy: centre of the top-face rectangle [m].
        yaw: direction of the length axis [rad], in [-pi/2, pi/2).
        length, width: top-face extents [m], length >= width.
        thickness: top to bottom [m].
        top_height: z of the top face [m]; the bottom is at ``top_height - thickness``.
        flatness_rms: plane-fit residual RMS of the top face [m].
        tilt: angle of the top face's normal from vertical [rad].
        rests_on: ``"floor"`` or ``"support"``; ``support_height`` is the support's top [m]
            (0 for the floor).
        top_hull: (M, 2) convex hull of the top face's points [m] (for fusion).
        n_points, n_top_points: points of the object and of its top face.
        clipped: the cluster touches the image border (maybe partly seen).
        stamp: frame time [s].
    """

    center_xy: tuple[float, float]
    yaw: float
    length: float
    width: float
    thickness: float
    top_height: float
    flatness_rms: float
    tilt: float
    rests_on: RestsOn
    support_height: float
    top_hull: FloatArray
    n_points: int
    n_top_points: int
    clipped: bool
    stamp: float

    @property
    def volume(self) -> float:
        """Bounding-box volume [m^3]."""
        return self.length * self.width * self.thickness

    @cached_property
    def top_area(self) -> float:
        """Area [m^2] of ``top_hull`` (computed once: fusion compares it for every view on
        every frame, and a carried board is seen in thousands)."""
        return polygon_area(self.top_hull)


@dataclass(frozen=True, eq=False)
class Candidate(TopFaceBox):
    """An object fused over the views that saw it (see
    :class:`~bt_envtool.skills.perception.candidate_fusion.CandidateTracker`).

    Attributes as in :class:`ObjectCluster`, plus:
        candidate_id: stable id (ints from 1).
        views: frames that contributed since it was last (re-)found.
        status: ``"present"``, or ``"missing"`` once its place was seen empty.
        moves: how often it was re-found elsewhere after going missing.
        first_seen, last_seen: stamps [s].
    """

    candidate_id: int
    center_xy: tuple[float, float]
    yaw: float
    length: float
    width: float
    thickness: float
    top_height: float
    flatness_rms: float
    rests_on: RestsOn
    support_height: float
    top_hull: FloatArray
    views: int
    status: CandidateStatus
    moves: int
    first_seen: float
    last_seen: float

    def as_box(self) -> OrientedBox:
        """The object's bounding box in the world (e.g. for a self filter once carried)."""
        z = self.top_height - self.thickness / 2
        return OrientedBox(
            (self.center_xy[0], self.center_xy[1], z), (self.length, self.width, self.thickness), self.yaw
        )


def frame_problem(frame: CameraFrame) -> str | None:
    """Why a frame cannot be used (one sentence), or None when it can.

    Checks: non-empty images, consistent shapes, at least one pixel with a depth return
    and a finite world point.
    """
    depth = np.asarray(frame.depth)
    points = np.asarray(frame.points_world)
    rgb = np.asarray(frame.rgb)
    if depth.size == 0 or points.size == 0 or rgb.size == 0:
        return "empty frame (no pixels)"
    if depth.ndim != 2 or points.shape != (*depth.shape, 3) or rgb.shape != (*depth.shape, 3):
        return f"inconsistent frame shapes: rgb {rgb.shape}, depth {depth.shape}, points {points.shape}"
    if not np.all(np.isfinite(np.asarray(frame.camera_to_world, dtype=float))):
        return "camera pose is not finite"
    if not _any_valid(depth, points):
        return "no valid depth in frame (all zero depth or NaN points)"
    return None


def _any_valid(depth: NDArray[np.floating], points: NDArray[np.floating], rows: int = 64) -> bool:
    """Whether any pixel has a depth return and a finite point (``CameraFrame.valid_mask``),
    read a band of ``rows`` at a time: a usable frame answers in its first band."""
    for r in range(0, depth.shape[0], rows):
        if np.any(np.isfinite(points[r : r + rows, :, 0]) & (depth[r : r + rows] > 0)):
            return True
    return False
