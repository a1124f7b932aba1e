"""What the constraint-relaxed planners take and give: :class:`PlannerConfig`,
:class:`RelaxedPath` and its :class:`Violation` stretches (re-exported by
:mod:`bt_envtool.skills.navigation.relaxed_planner`, the API).

Two planners share them: the disc planner (``footprint`` None: one configuration per cell,
the body a disc) and the footprint planner (a :class:`~bt_envtool.skills.map.footprint.Footprint`:
configurations over (cell, heading), :mod:`~bt_envtool.skills.navigation.footprint_planner`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from bt_envtool.geometry import Pose2D
from bt_envtool.robot_model import PR2_BASE
from bt_envtool.skills.map.footprint import Footprint


@dataclass(frozen=True)
class PlannerConfig:
    """Parameters of :func:`~bt_envtool.skills.navigation.relaxed_planner.plan_relaxed`.

    Attributes:
        penalty: cost [m-equivalent] charged for each obstruction entry.
        body_radius: disc planner: radius [m] of the disc the body sweeps.
        support_radius: disc planner: radius [m] of the disc holding the wheel contacts.
        support_half_extents: disc planner: when given, near a traversable override (a
            placed board) the support is instead the rectangle (half length, half width
            [m], base frame) holding the wheels, and a configuration there is in an
            obstruction only when that rectangle overlaps it at every one of
            ``support_headings`` headings (sampled over a quarter turn).
        support_headings: see ``support_half_extents``.
        unscanned_is_lethal: treat unobserved cells as lethal (outside the map always is).
        time_budget_s: wall-clock budget [s] for the whole call, layers included (a
            guard against runaway searches: set it generous, ``max_expansions`` is the
            deterministic bound).
        goal_tolerance: any configuration within this distance [m] of the goal is a goal.
        footprint: plan this polygon footprint over (cell, heading) (the footprint
            planner); None: the disc planner.
        headings: footprint planner: headings over a full turn (a multiple of 4).
        rotation_weight: cost [m per rad per m of circumradius] of turning in place: a
            turn of ``a`` rad costs ``rotation_weight x circumradius x a``.
        sideways_weight: a translation at angle ``d`` to the heading costs
            ``length x (1 + sideways_weight x (1 - cos d) / 2)`` (so the base faces where
            it goes when it can).
        clearance: configurations whose footprint grown by this [m] overlaps a lethal
            cell are *tight*; 0: none are.
        clearance_weight: every move out of a tight configuration costs this many cell sizes more.
        goal_distance_weight: a goal configuration at distance ``d`` [m] from the goal
            point costs ``goal_distance_weight x d`` more (the plan ends at the nearest
            goal configuration unless that is a detour ``goal_distance_weight`` times
            longer than what it gains).
        max_expansions: footprint planner: search expansions before :class:`PlanningTimeout`.
        obstructions_hard: footprint planner: a configuration whose support overlaps an
            obstruction is blocked (carrying a load: never across an obstruction).
        turn_blend: footprint planner: turns in place are spread along the path over up to
            this distance [m] per radian where the swept footprint stays free (0: never).
        shortcut: footprint planner: after the search, the 8-connected path is pulled taut
            where the footprint (with its clearance) stays free
            (:mod:`~bt_envtool.skills.navigation.path_shortcuts`).
        face_travel: footprint planner: after the search, the path faces its direction of
            travel wherever the footprint fits at it
            (:mod:`~bt_envtool.skills.navigation.travel_headings`).
    """

    penalty: float = 1e4
    body_radius: float = PR2_BASE.body_radius
    support_radius: float = PR2_BASE.support_radius
    support_half_extents: tuple[float, float] | None = None
    support_headings: int = 6
    unscanned_is_lethal: bool = True
    time_budget_s: float = 2.0
    goal_tolerance: float = 0.0
    footprint: Footprint | None = None
    headings: int = 16
    rotation_weight: float = 1.0
    sideways_weight: float = 0.2
    clearance: float = 0.15
    clearance_weight: float = 0.25
    goal_distance_weight: float = 10.0
    max_expansions: int = 1_000_000
    obstructions_hard: bool = False
    turn_blend: float = 0.8
    shortcut: bool = True
    face_travel: bool = True

    def __post_init__(self) -> None:
        non_negative = (
            "penalty",
            "body_radius",
            "support_radius",
            "time_budget_s",
            "goal_tolerance",
            "rotation_weight",
            "sideways_weight",
            "clearance",
            "clearance_weight",
            "goal_distance_weight",
            "turn_blend",
        )
        for name in non_negative:
            value = getattr(self, name)
            if not math.isfinite(value) or value < 0.0:
                raise ValueError(f"PlannerConfig.{name} must be a finite value >= 0, got {value!r}")
        if self.support_half_extents is not None and (
            len(self.support_half_extents) != 2
            or not all(math.isfinite(v) and v >= 0 for v in self.support_half_extents)
        ):
            raise ValueError(
                f"PlannerConfig.support_half_extents must be two values >= 0, got {self.support_half_extents!r}"
            )
        if self.support_headings < 1:
            raise ValueError(f"PlannerConfig.support_headings must be >= 1, got {self.support_headings}")
        if self.headings < 4 or self.headings % 4:
            raise ValueError(f"PlannerConfig.headings must be a positive multiple of 4, got {self.headings}")
        if self.max_expansions < 1:
            raise ValueError(f"PlannerConfig.max_expansions must be >= 1, got {self.max_expansions}")


@dataclass(frozen=True)
class Violation:
    """One stretch of the path whose wheel support overlaps an obstruction.

    Attributes:
        obstruction_id: the obstruction's id in the costmap.
        entry_index: index into ``RelaxedPath.poses`` of the first configuration inside.
        exit_index: index of the last configuration inside before the path leaves it.
        entry_xy: world position [m] of ``poses[entry_index]``.
        exit_xy: world position [m] of ``poses[exit_index]``.
    """

    obstruction_id: int
    entry_index: int
    exit_index: int
    entry_xy: tuple[float, float]
    exit_xy: tuple[float, float]


@dataclass(frozen=True)
class RelaxedPath:
    """The result of :func:`~bt_envtool.skills.navigation.relaxed_planner.plan_relaxed`.

    Attributes:
        poses: start (exact), cell centres, goal (exact when ``goal_tolerance`` is 0 or the
            goal cell was reached). Disc planner: yaw [rad] = direction of the next
            segment, the last pose keeps the previous yaw. Footprint planner: yaw = the
            planned heading the base must hold there (consecutive poses differ by less
            than pi; a turn in place is a run of poses at one position).
        cost: the search objective [m]: length + penalty x entries (footprint planner:
            plus its turn, sideways, clearance and goal-distance costs).
        length_m: length [m] of the polyline through ``poses`` (what the base drives).
        obstruction_ids: obstructions crossed, in the order of first crossing.
        violations: every stretch inside an obstruction, in path order.
        elapsed_s: wall-clock time [s] of the call.
        expansions: search expansions (0 where not counted).
    """

    poses: tuple[Pose2D, ...]
    cost: float
    length_m: float
    obstruction_ids: tuple[int, ...]
    violations: tuple[Violation, ...]
    elapsed_s: float
    expansions: int = 0

    @property
    def is_sound(self) -> bool:
        """True when the path crosses no obstruction (it is executable as it is)."""
        return not self.violations


def violations_along(ids: Sequence[int], xy: Sequence[tuple[float, float]]) -> tuple[Violation, ...]:
    """The maximal stretches of equal non-zero obstruction ids along a path (``ids[i]`` of
    the configuration at ``xy[i]``)."""
    out = []
    i = 0
    while i < len(ids):
        if ids[i] == 0:
            i += 1
            continue
        j = i
        while j + 1 < len(ids) and ids[j + 1] == ids[i]:
            j += 1
        out.append(Violation(int(ids[i]), i, j, xy[i], xy[j]))
        i = j + 1
    return tuple(out)
