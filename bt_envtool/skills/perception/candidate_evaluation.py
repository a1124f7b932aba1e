"""Candidate objects judged against an object-search query (paper IV-C): every reason an
object fails it, and the ones that fit ranked by cost (:func:`evaluate_candidates`).

Works on anything that provides :class:`~bt_envtool.skills.perception.observations.ObjectMeasurement`:
one view's clusters or fused candidates.

Units: metres, kilograms; world frame.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Generic, TypeVar

import numpy as np

from bt_envtool.skills.perception.observations import CandidateQuery, ObjectMeasurement

T = TypeVar("T", bound=ObjectMeasurement)


@dataclass(frozen=True)
class EvaluationConfig:
    """How candidates are judged beyond the query.

    The cost (lower is better) is a weighted sum of terms that are each ~0..1:

    * ``roughness = flatness_rms / roughness_scale`` (weight ``w_roughness`` = 1.0): the
      paper's surface smoothness; a board with a plane-fit residual of 5 mm costs 1.
    * ``excess_width = (width - min_width) / (max_width - min_width)``, clipped to [0, 1]
      (weight ``w_width`` = 0.5): the paper's width term for "manipulable"; anything wider
      than needed is heavier and harder to pinch edge to edge.
    * ``distance = |centre - robot| / distance_scale`` (weight ``w_distance`` = 0.3, scale
      5 m): prefer what is near; 0 when no robot position is given.
    * ``on_floor`` = 1 for an object lying on the floor (weight ``w_floor`` = 1.0): the PR2
      cannot get its fingers under a thin board on the floor, but can pinch one resting on
      a support (notes/sapien-pr2.md).

    ``density`` [kg/m^3] turns the bounding-box volume into an estimated mass for the
    query's ``max_mass`` (300: light wood; a 1.0 x 0.8 x 0.03 m board -> 7.2 kg).
    ``max_flatness_rms`` [m] is what ``require_flat_top`` tolerates.
    """

    density: float = 300.0
    max_flatness_rms: float = 0.01
    roughness_scale: float = 0.005
    distance_scale: float = 5.0
    w_roughness: float = 1.0
    w_width: float = 0.5
    w_distance: float = 0.3
    w_floor: float = 1.0

    def __post_init__(self) -> None:
        for name in ("density", "max_flatness_rms", "roughness_scale", "distance_scale"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"EvaluationConfig.{name} must be > 0, got {getattr(self, name)}")
        for name in ("w_roughness", "w_width", "w_distance", "w_floor"):
            if not getattr(self, name) >= 0.0:
                raise ValueError(f"EvaluationConfig.{name} must be >= 0, got {getattr(self, name)}")


@dataclass(frozen=True)
class Rejection:
    """Why an object does not fit: a code (``too_short``, ``too_narrow``, ``too_thick``,
    ``too_long``, ``too_wide``, ``too_heavy``, ``not_flat``) and a sentence with numbers."""

    code: str
    message: str


@dataclass(frozen=True)
class ScoredCandidate(Generic[T]):
    """An accepted object, its cost (lower is better), the weighted cost terms, its estimated
    mass [kg], and whether it fits only turned round (its width along the crossing)."""

    item: T
    cost: float
    terms: tuple[tuple[str, float], ...]
    mass: float
    turned: bool = False


@dataclass(frozen=True)
class RejectedCandidate(Generic[T]):
    """A rejected object and every reason it fails the query."""

    item: T
    reasons: tuple[Rejection, ...]

    @property
    def codes(self) -> tuple[str, ...]:
        return tuple(r.code for r in self.reasons)

    @property
    def reason(self) -> str:
        return "; ".join(r.message for r in self.reasons)


@dataclass(frozen=True)
class CandidateEvaluation(Generic[T]):
    """Accepted objects best first, and rejected ones with their reasons."""

    accepted: tuple[ScoredCandidate[T], ...]
    rejected: tuple[RejectedCandidate[T], ...]

    @property
    def best(self) -> T | None:
        return self.accepted[0].item if self.accepted else None


def _density(query: CandidateQuery, cfg: EvaluationConfig) -> float:
    density = getattr(query, "assumed_density", None)
    return float(density) if density else cfg.density


def _reasons(
    length: float, width: float, obj: ObjectMeasurement, query: CandidateQuery, mass: float, cfg: EvaluationConfig
) -> tuple[Rejection, ...]:
    checks = (
        (
            length < query.min_length,
            "too_short",
            f"needs {query.min_length:.2f} m along the crossing, measures {length:.2f} m",
        ),
        (
            width < query.min_width,
            "too_narrow",
            f"needs {query.min_width:.2f} m across the crossing, measures {width:.2f} m",
        ),
        (
            obj.thickness > query.max_thickness,
            "too_thick",
            f"at most {query.max_thickness:.3f} m thick to drive onto, measures {obj.thickness:.3f} m",
        ),
        (
            length > query.max_length,
            "too_long",
            f"at most {query.max_length:.2f} m along the crossing to carry, measures {length:.2f} m",
        ),
        (
            width > query.max_width,
            "too_wide",
            f"at most {query.max_width:.2f} m across to carry, measures {width:.2f} m",
        ),
        (
            mass > query.max_mass,
            "too_heavy",
            f"at most {query.max_mass:.1f} kg to carry, an estimated {mass:.1f} kg",
        ),
        (
            query.require_flat_top and obj.flatness_rms > cfg.max_flatness_rms,
            "not_flat",
            f"top residual {obj.flatness_rms * 1000:.1f} mm RMS, over the {cfg.max_flatness_rms * 1000:.1f} mm "
            "a drivable top may have",
        ),
    )
    return tuple(Rejection(code, message) for failed, code, message in checks if failed)


def rejection_reasons(
    obj: ObjectMeasurement, query: CandidateQuery, config: EvaluationConfig | None = None
) -> tuple[tuple[Rejection, ...], bool]:
    """Every way ``obj`` fails ``query`` (empty when it fits), and whether it fits (or fails
    least) turned round: its width laid along the crossing and its length across.

    The object's own length >= width; the query's ``min_length``/``max_length`` apply along
    the crossing and ``min_width``/``max_width`` across it. Both ways round are tried; the
    one with fewer failures wins, the object's own orientation on a tie. The mass is the
    bounding-box volume times the query's ``assumed_density`` when it has one, else
    ``config.density``.
    """
    cfg = config or EvaluationConfig()
    mass = obj.length * obj.width * obj.thickness * _density(query, cfg)
    as_is = _reasons(obj.length, obj.width, obj, query, mass, cfg)
    if not as_is:
        return as_is, False
    turned = _reasons(obj.width, obj.length, obj, query, mass, cfg)
    return (turned, True) if len(turned) < len(as_is) else (as_is, False)


def evaluate_candidates(
    objects: Sequence[T],
    query: CandidateQuery,
    robot_xy: tuple[float, float] | None = None,
    config: EvaluationConfig | None = None,
) -> CandidateEvaluation[T]:
    """Reject objects that fail ``query`` (with reasons) and rank the rest by cost.

    Args:
        objects: clusters (:class:`ObjectCluster`) or fused candidates.
        query: dimensions needed and manipulability caps (see :class:`CandidateQuery`).
        robot_xy: the robot's position [m] for the distance term, or None.
        config: density and cost weights (see :class:`EvaluationConfig`).
    """
    cfg = config or EvaluationConfig()
    accepted: list[ScoredCandidate[T]] = []
    rejected: list[RejectedCandidate[T]] = []
    width_span = max(query.max_width - query.min_width, 1e-6)
    for obj in objects:
        reasons, turned = rejection_reasons(obj, query, cfg)
        if reasons:
            rejected.append(RejectedCandidate(obj, reasons))
            continue
        across = obj.length if turned else obj.width
        distance = 0.0
        if robot_xy is not None:
            distance = math.hypot(obj.center_xy[0] - robot_xy[0], obj.center_xy[1] - robot_xy[1])
        terms = (
            ("roughness", cfg.w_roughness * obj.flatness_rms / cfg.roughness_scale),
            ("excess_width", cfg.w_width * float(np.clip((across - query.min_width) / width_span, 0.0, 1.0))),
            ("distance", cfg.w_distance * distance / cfg.distance_scale),
            ("on_floor", cfg.w_floor * (1.0 if obj.rests_on == "floor" else 0.0)),
        )
        mass = obj.length * obj.width * obj.thickness * _density(query, cfg)
        accepted.append(ScoredCandidate(obj, float(sum(v for _, v in terms)), terms, mass, turned))
    accepted.sort(key=lambda c: c.cost)
    return CandidateEvaluation(tuple(accepted), tuple(rejected))
