"""Joint-space motion planning for one arm (RRT-Connect with smoothing, paper IV-D), and
a simple time parameterisation for streaming joint targets.

:func:`plan_arm_motion` plans between two joint configurations with OMPL's RRT-Connect
(OMPL 2 nanobind bindings) against an injected validity function (e.g.
:class:`bt_envtool.skills.manipulation.arm_collision.ArmCollisionChecker`):

1. Continuous joints are bounded to ``start +- pi`` and the goal is moved onto that branch,
   so the path never wraps and joint interpolation between waypoints is safe.
2. A straight joint-space segment is tried first; then RRT-Connect within the time budget.
3. The path is shortened (``reduceVertices``, ``partialShortcutPath``) and smoothed with a
   B-spline; the smoothed path is re-checked and dropped for the unsmoothed one when any
   state on it is invalid (OMPL's own ``check()`` is not trusted after smoothing).
4. The result is densified so that consecutive waypoints differ by at most
   ``waypoint_step`` in every joint, and every waypoint and every segment midpoint is
   checked once more.

:func:`time_parameterize` times a dense path so that the piecewise-linear motion between
waypoints respects velocity limits and (finite-difference) acceleration limits and starts
and ends at rest; :func:`sample_trajectory` gives the joint target at any time.

OMPL's random generator is global: with ``ArmPlannerConfig.seed`` set, it is re-seeded
before each plan and a plan is reproducible (same inputs, seed and validity function) as
long as no time budget is hit and no other OMPL planning runs concurrently.

Units: radians, seconds.
"""

from __future__ import annotations

import itertools
import logging
import math
import time
import traceback
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from bt_envtool.errors import ArmPlanningFailed
from bt_envtool.geometry import FloatArray, Validity

_log = logging.getLogger(__name__)


_LIMIT_SLACK = 0.02  # [rad] a start this far outside a limit (sensor noise) is clipped onto it
_SIMPLIFY_ROUNDS = 3


@dataclass(frozen=True)
class ArmPlannerConfig:
    """Parameters of :func:`plan_arm_motion`.

    Attributes:
        max_checks: RRT-Connect's budget in validity checks. It is what ends a search that
            finds nothing, so that a plan depends on the seed and the scene only, never on
            how busy the machine is (a PR2 reach takes ~1,000 checks, ~60 ms).
        time_budget_s: wall-clock safety cap [s] on the solve, far above what
            ``max_checks`` takes (~2.5 s at ~60 us a check on this machine).
        simplify_s: wall-clock safety cap [s] on shortening and smoothing, which otherwise
            run a fixed number of rounds.
        range: RRT-Connect extension step [rad, joint-space L2]; 0 lets OMPL choose (20% of
            the space's extent).
        check_resolution: spacing [rad, L2] of validity checks along each motion (OMPL's
            longest valid segment); with the PR2's arm spheres (radius >= 4 cm) 0.03 rad at
            the shoulder moves the fingertips ~3 cm, so nothing slips between checks.
        waypoint_step: largest change [rad] of any joint between consecutive waypoints of
            the returned path.
        smooth: B-spline smoothing after shortening (re-checked; dropped if invalid).
        seed: OMPL's random seed (> 0), set before every plan; None: not re-seeded.
    """

    max_checks: int = 40_000
    time_budget_s: float = 30.0
    simplify_s: float = 10.0
    range: float = 0.0
    check_resolution: float = 0.03
    waypoint_step: float = 0.05
    smooth: bool = True
    seed: int | None = 1

    def __post_init__(self) -> None:
        for name in ("time_budget_s", "check_resolution", "waypoint_step"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"ArmPlannerConfig.{name} must be > 0, got {value!r}")
        for name in ("simplify_s", "range"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"ArmPlannerConfig.{name} must be >= 0, got {value!r}")
        if isinstance(self.max_checks, bool) or not isinstance(self.max_checks, int) or self.max_checks < 1:
            raise ValueError(f"ArmPlannerConfig.max_checks must be a positive int, got {self.max_checks!r}")
        if self.seed is not None and (isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed <= 0):
            raise ValueError(f"ArmPlannerConfig.seed must be a positive int or None, got {self.seed!r}")


# --- helpers --------------------------------------------------------------------------
def _format_q(q: FloatArray) -> str:
    return "[" + ", ".join(f"{v:.3f}" for v in q) + "]"


def _planning_bounds(start: FloatArray, lower: FloatArray, upper: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Finite bounds: the joint limits, and ``start +- pi`` for continuous joints."""
    continuous = ~(np.isfinite(lower) & np.isfinite(upper))
    lo = np.where(continuous, start - math.pi, lower)
    hi = np.where(continuous, start + math.pi, upper)
    return lo, hi


def _goal_on_start_branch(start: FloatArray, goal: FloatArray, lower: FloatArray, upper: FloatArray) -> FloatArray:
    """``goal`` with continuous joints moved by multiples of 2*pi to within pi of ``start``."""
    continuous = ~(np.isfinite(lower) & np.isfinite(upper))
    wrapped = start + (goal - start + math.pi) % (2.0 * math.pi) - math.pi
    return np.where(continuous, wrapped, goal)


def densify(path: FloatArray, max_step: float) -> FloatArray:
    """Waypoints inserted on every segment so that no joint changes by more than
    ``max_step`` [rad] between consecutive rows; the original waypoints are kept."""
    path = np.asarray(path, dtype=float)
    if len(path) < 2:
        return path.copy()
    rows = [path[:1]]
    for a, b in itertools.pairwise(path):
        n = max(1, math.ceil(float(np.max(np.abs(b - a))) / max_step - 1e-9))
        f = np.arange(1, n + 1)[:, None] / n
        rows.append(a + f * (b - a))
    return np.vstack(rows)


def _first_invalid(path: FloatArray, is_valid: Validity, check_midpoints: bool = True) -> int | None:
    """Index of the first waypoint after the first that is invalid, or whose segment's
    midpoint is invalid (that segment's end index); None when all pass."""
    for i in range(1, len(path)):
        if check_midpoints and not is_valid(0.5 * (path[i - 1] + path[i])):
            return i
        if not is_valid(path[i]):
            return i
    return None


def _segment_valid(a: FloatArray, b: FloatArray, is_valid: Validity, resolution: float) -> bool:
    """The straight joint-space segment from ``a`` to ``b`` checked every ``resolution``
    [rad, L2] (ends excluded)."""
    n = math.ceil(float(np.linalg.norm(b - a)) / resolution)
    return all(is_valid(a + (k / n) * (b - a)) for k in range(1, n))


class _SafeValidity:
    """Wraps the validity function for OMPL: converts states, counts calls and keeps the
    first exception (OMPL cannot carry it) to re-raise after the solve."""

    def __init__(self, is_valid: Validity, dimension: int) -> None:
        self._is_valid = is_valid
        self._n = dimension
        self.calls = 0
        self.error: BaseException | None = None

    def __call__(self, state: object) -> bool:
        self.calls += 1
        if self.error is not None:
            return False
        try:
            q = np.fromiter(state[0 : self._n], dtype=np.float64, count=self._n)  # type: ignore[index]
            return bool(self._is_valid(q))
        except Exception as exc:  # re-raised after the solve
            self.error = exc
            return False

    def take_error(self) -> BaseException | None:
        """The kept exception, its traceback's frames cleared of locals (OMPL states)."""
        error, self.error = self.error, None
        if error is not None:
            traceback.clear_frames(error.__traceback__)
        return error


# --- planning -------------------------------------------------------------------------
def _solve_rrt_connect(
    start: FloatArray, goal: FloatArray, lo: FloatArray, hi: FloatArray, is_valid: Validity, config: ArmPlannerConfig
) -> tuple[list[FloatArray], BaseException | None]:
    """RRT-Connect, then shortening and smoothing: the candidate paths, preferred first
    (smoothed, then shortened), or the failure to raise. The caller raises it, so that no
    traceback keeps this frame's OMPL objects alive (nanobind reports them as leaks)."""
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou

    n = len(start)
    if config.seed is not None:
        ou.setLogLevel(ou.LOG_NONE)  # "random generation already started" is expected here
        ou.RNG.setSeed(config.seed)
    ou.setLogLevel(ou.LOG_WARN)
    space = ob.RealVectorStateSpace(n)
    bounds = ob.RealVectorBounds(n)
    for j in range(n):
        bounds.setLow(j, float(lo[j]))
        bounds.setHigh(j, float(hi[j]))
    space.setBounds(bounds)
    space.setLongestValidSegmentFraction(min(1.0, config.check_resolution / space.getMaximumExtent()))
    ss = og.SimpleSetup(space)
    checker = _SafeValidity(is_valid, n)
    ss.setStateValidityChecker(checker)
    s, g = space.allocState(), space.allocState()
    for j in range(n):
        s[j] = float(start[j])
        g[j] = float(goal[j])
    ss.setStartAndGoalStates(s, g)
    si = ss.getSpaceInformation()
    planner = og.RRTConnect(si)
    if config.range > 0.0:
        planner.setRange(config.range)
    ss.setPlanner(planner)
    ss.setup()
    t0 = time.perf_counter()
    solve_deadline = t0 + config.time_budget_s
    # Stop at the check budget (deterministic), at the safety cap, or at once when the
    # validity function has raised.
    stop = ob.PlannerTerminationCondition(
        lambda: checker.error is not None or checker.calls >= config.max_checks or time.perf_counter() >= solve_deadline
    )
    status = ss.solve(stop)
    solve_s = time.perf_counter() - t0
    if checker.error is not None:
        return [], checker.take_error()
    if not ss.haveExactSolutionPath():
        message = (
            f"RRT-Connect found no path in {checker.calls} validity checks ({status}, {solve_s:.2f} s; "
            f"budget {config.max_checks} checks, cap {config.time_budget_s:.0f} s)"
        )
        return [], ArmPlanningFailed(message, reason="no_path")
    path = ss.getSolutionPath()
    n_raw = path.getStateCount()
    simplifier = og.PathSimplifier(si)
    deadline = time.perf_counter() + config.simplify_s
    for _ in range(_SIMPLIFY_ROUNDS):
        if time.perf_counter() >= deadline:
            break
        shorter = simplifier.reduceVertices(path)
        shorter = simplifier.partialShortcutPath(path) or shorter
        if not shorter:
            break
    candidates = [np.array([st[0:n] for st in path.getStates()], dtype=float)]
    if config.smooth and time.perf_counter() < deadline and len(candidates[0]) > 2:
        simplifier.smoothBSpline(path)
        candidates.insert(0, np.array([st[0:n] for st in path.getStates()], dtype=float))
    if checker.error is not None:
        return [], checker.take_error()
    _log.debug(
        "RRT-Connect: %.1f ms, %d checks, %d -> %d waypoints%s",
        1e3 * solve_s,
        checker.calls,
        n_raw,
        len(candidates[-1]),
        f", smoothed to {len(candidates[0])}" if len(candidates) > 1 else "",
    )
    return candidates, None


def plan_arm_motion(
    start_q: ArrayLike,
    goal_q: ArrayLike,
    lower: ArrayLike,
    upper: ArrayLike,
    is_valid: Validity,
    config: ArmPlannerConfig | None = None,
) -> FloatArray:
    """A collision-free joint path (N, n) [rad] from ``start_q`` to ``goal_q``.

    Args:
        start_q, goal_q: joint positions [rad]; continuous joints of the goal are moved onto
            the 2*pi branch nearest the start (the last row is that goal).
        lower, upper: joint limits [rad]; +-inf for continuous joints.
        is_valid: ``is_valid(q) -> bool``, True when ``q`` is collision free.
        config: planner parameters.

    Every joint changes by at most ``config.waypoint_step`` between consecutive rows, and
    every row and segment midpoint passes ``is_valid``. The first row is ``start_q`` (a
    start up to 0.02 rad outside a limit is clipped onto it for planning).

    Raises:
        ArmPlanningFailed: the start or the goal is outside the limits or invalid (the
            message says which; ``details["reason"]`` is ``start_invalid``,
            ``goal_invalid``, ``start_out_of_limits`` or ``goal_out_of_limits``), or no path
            was found within the time budget (``no_path``).
    """
    config = config or ArmPlannerConfig()
    start = np.asarray(start_q, dtype=float).ravel()
    lower_a = np.asarray(lower, dtype=float).ravel()
    upper_a = np.asarray(upper, dtype=float).ravel()
    goal_raw = np.asarray(goal_q, dtype=float).ravel()
    if not (len(start) == len(goal_raw) == len(lower_a) == len(upper_a)) or len(start) == 0:
        raise ValueError(
            f"start, goal and limits must have one equal length, got {start}, {goal_raw}, {lower_a}, {upper_a}"
        )
    goal = _goal_on_start_branch(start, goal_raw, lower_a, upper_a)
    if not (np.all(np.isfinite(start)) and np.all(np.isfinite(goal))):
        raise ValueError(f"start and goal must be finite, got {start} and {goal}")
    for name, q, slack in (("start", start, _LIMIT_SLACK), ("goal", goal, 1e-9)):
        out = np.flatnonzero((q < lower_a - slack) | (q > upper_a + slack))
        if len(out):
            raise ArmPlanningFailed(
                f"{name} configuration {_format_q(q)} is outside the joint limits at joints {out.tolist()}",
                reason=f"{name}_out_of_limits",
            )
    planning_start = np.clip(start, lower_a, upper_a)
    for name, q in (("start", planning_start), ("goal", goal)):
        if not is_valid(q):
            raise ArmPlanningFailed(f"{name} configuration {_format_q(q)} is in collision", reason=f"{name}_invalid")
    lo, hi = _planning_bounds(planning_start, lower_a, upper_a)
    t0 = time.perf_counter()
    if _segment_valid(planning_start, goal, is_valid, config.check_resolution):
        candidates = [np.vstack([planning_start, goal])]
    else:
        candidates, failure = _solve_rrt_connect(planning_start, goal, lo, hi, is_valid, config)
        if failure is not None:
            raise failure
    for i, candidate in enumerate(candidates):
        dense = densify(candidate, config.waypoint_step)
        bad = _first_invalid(dense, is_valid)
        if bad is None:
            if not np.array_equal(planning_start, start):
                dense = np.vstack([start, dense])
            _log.debug(
                "arm path: %d waypoints, %.2f rad, %.1f ms%s",
                len(dense),
                float(np.sum(np.linalg.norm(np.diff(dense, axis=0), axis=1))),
                1e3 * (time.perf_counter() - t0),
                " (unsmoothed: the smoothed path was invalid)" if i > 0 else "",
            )
            return dense
        _log.debug("arm path candidate %d invalid at waypoint %d of %d", i, bad, len(dense))
    raise ArmPlanningFailed(
        "the planned arm path fails the dense re-check (an obstacle between checked states: lower check_resolution)",
        reason="no_path",
    )


# --- timing ---------------------------------------------------------------------------
def _per_joint(value: float | ArrayLike, n: int, name: str) -> FloatArray:
    out = np.broadcast_to(np.asarray(value, dtype=float), (n,)).astype(float)
    if not np.all(np.isfinite(out) & (out > 0.0)):
        raise ValueError(f"{name} must be > 0 and finite, got {value!r}")
    return out


def segment_velocities(times: FloatArray, positions: FloatArray) -> FloatArray:
    """(N + 1, n) velocities [rad/s] of the piecewise-linear motion: at rest before the
    first waypoint, each segment's constant velocity, at rest after the last."""
    v = np.diff(positions, axis=0) / np.diff(times)[:, None]
    zero = np.zeros((1, positions.shape[1]))
    return np.vstack([zero, v, zero])


def waypoint_accelerations(times: FloatArray, positions: FloatArray) -> FloatArray:
    """(N, n) accelerations [rad/s^2] at the waypoints: the velocity change there over the
    mean duration of the adjacent segments (half the only segment at either end)."""
    v = segment_velocities(times, positions)
    dt = np.diff(times)
    span = 0.5 * (np.r_[0.0, dt] + np.r_[dt, 0.0])
    return np.asarray(np.diff(v, axis=0) / span[:, None])


def time_parameterize(
    path: ArrayLike, max_velocity: float | ArrayLike, max_acceleration: float | ArrayLike
) -> tuple[FloatArray, FloatArray]:
    """Times [s] for the waypoints of a (dense) joint path so that the piecewise-linear
    motion between them respects per-joint velocity limits [rad/s] and, at every waypoint,
    acceleration limits [rad/s^2] (:func:`waypoint_accelerations`), starting and ending at
    rest.

    Iterative parabolic-style scaling: every segment starts at its fastest time for the
    velocity limits; a waypoint whose acceleration exceeds the limits stretches its two
    segments until none does (a final uniform stretch guarantees it). Repeated waypoints
    are dropped. Returns (times (M,) starting at 0, positions (M, n)).
    """
    q = np.asarray(path, dtype=float)
    if q.ndim != 2 or len(q) == 0:
        raise ValueError(f"path must be (N, n) with N >= 1, got shape {q.shape}")
    keep = np.r_[True, np.any(np.abs(np.diff(q, axis=0)) > 1e-12, axis=1)]
    q = q[keep]
    n = q.shape[1]
    vmax = _per_joint(max_velocity, n, "max_velocity")
    amax = _per_joint(max_acceleration, n, "max_acceleration")
    if len(q) == 1:
        return np.zeros(1), q
    delta = np.diff(q, axis=0)
    dt = np.max(np.abs(delta) / vmax, axis=1)
    for _ in range(200):
        times = np.r_[0.0, np.cumsum(dt)]
        ratio = np.max(np.abs(waypoint_accelerations(times, q)) / amax, axis=1)
        if np.all(ratio <= 1.0 + 1e-9):
            break
        stretch = np.sqrt(np.maximum(ratio, 1.0))  # both neighbours of each waypoint
        factor = np.maximum(stretch[:-1], stretch[1:])
        dt = dt * np.where(factor > 1.0, np.minimum(factor, 1.5) * 1.0001, 1.0)
    times = np.r_[0.0, np.cumsum(dt)]
    ratio = float(np.max(np.abs(waypoint_accelerations(times, q)) / amax))
    if ratio > 1.0:  # uniform stretch: accelerations fall with its square
        dt = dt * math.sqrt(ratio) * 1.0001
        times = np.r_[0.0, np.cumsum(dt)]
    return times, q


def sample_trajectory(times: ArrayLike, positions: ArrayLike, t: float) -> FloatArray:
    """The joint target [rad] at time ``t`` [s]: linear interpolation between waypoints,
    held at the ends outside [times[0], times[-1]]."""
    ts = np.asarray(times, dtype=float)
    qs = np.asarray(positions, dtype=float)
    if len(ts) != len(qs) or len(ts) == 0:
        raise ValueError(f"times and positions must have one equal length >= 1, got {len(ts)} and {len(qs)}")
    if t <= ts[0]:
        return qs[0].copy()
    if t >= ts[-1]:
        return qs[-1].copy()
    i = int(np.searchsorted(ts, t, side="right")) - 1
    f = (t - ts[i]) / (ts[i + 1] - ts[i])
    return np.asarray(qs[i] + f * (qs[i + 1] - qs[i]))
