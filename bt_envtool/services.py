"""Shared services handed to every behaviour in ``setup(robot=..., services=...)``.

* :class:`ComputeExecutor`: one worker thread for long compute (relaxed planning,
  exploration planning, candidate clustering, arm planning). Behaviours submit a job and
  poll its future from ``update()``; they never block a tick.
* :class:`TimingRecorder`: wall-clock durations per subsystem, for the run report.
* :class:`Services`: the above plus the robot's world model that several behaviours share
  (the layered costmap, the obstruction and candidate trackers), the control period, the
  run's seed and random generator.

Determinism. In deterministic mode (the default) the runner calls
:meth:`ComputeExecutor.wait_pending` after every tick, before it steps the world: simulated
time stands still while the robot "thinks", every result is there on the next tick, and
the same seed gives the same run. The price is that wall time no longer tracks simulated
time (a 10 ms plan costs 10 ms of wall time and no simulated time); the run report records
both. With ``deterministic=False`` the world keeps stepping while jobs run, as on a real
robot, and results arrive whenever they are ready (runs are then not reproducible).

Units: seconds.
"""

from __future__ import annotations

import logging
import random
import statistics
import threading
import time
from collections.abc import Callable, Iterator
from concurrent.futures import Future, ThreadPoolExecutor, wait
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any, ParamSpec, TypeVar

import numpy as np

from bt_envtool.scenario import MapBox, StaticMap, Wall
from bt_envtool.skills.map.costmap import LayeredCostmap
from bt_envtool.skills.map.static_map import build_occupancy
from bt_envtool.skills.perception.candidate_fusion import CandidateTracker, FusionConfig
from bt_envtool.skills.perception.obstruction_tracking import ObstructionTracker, TrackerConfig

_log = logging.getLogger(__name__)

P = ParamSpec("P")
T = TypeVar("T")

CONTROL_DT = 0.05  # [s]: 20 Hz control; the world advances this much per tick


def normalise_seed(seed: int) -> int:
    """A seed every RNG accepts: ``seed % 2**32`` (negative seeds wrap)."""
    return int(seed) % 2**32


class ComputeExecutor:
    """A single-worker executor whose pending jobs the runner can wait for.

    Jobs run one at a time in submission order, so their results do not depend on thread
    scheduling; with :meth:`wait_pending` after each tick they do not depend on timing either.
    """

    def __init__(self, deterministic: bool = True) -> None:
        self.deterministic = deterministic
        self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="bt-compute")
        self._pending: set[Future[Any]] = set()
        self._lock = threading.Lock()
        self.submitted = 0

    def submit(self, fn: Callable[P, T], /, *args: P.args, **kwargs: P.kwargs) -> Future[T]:
        """Queue ``fn(*args, **kwargs)``; its inputs must not be mutated until it is done
        (hand it copies of anything the tick will change)."""
        future = self._pool.submit(fn, *args, **kwargs)
        with self._lock:
            self._pending.add(future)
            self.submitted += 1
        future.add_done_callback(self._forget)
        return future

    def _forget(self, future: Future[Any]) -> None:
        with self._lock:
            self._pending.discard(future)

    @property
    def pending(self) -> int:
        """Jobs queued or running."""
        with self._lock:
            return len(self._pending)

    def wait_pending(self, timeout: float | None = None) -> bool:
        """Block until every queued job has finished (or ``timeout`` [s] passed); True when
        none is left. Errors stay in the futures for their behaviours to read."""
        with self._lock:
            pending = list(self._pending)
        if not pending:
            return True
        _, not_done = wait(pending, timeout=timeout)
        return not not_done

    def shutdown(self) -> None:
        """Cancel queued jobs, wait for the running one, stop the worker."""
        self._pool.shutdown(wait=True, cancel_futures=True)


@dataclass(frozen=True)
class TimingSummary:
    """Durations of one subsystem [s]."""

    count: int
    median_s: float
    mean_s: float
    max_s: float
    total_s: float


class TimingRecorder:
    """Thread-safe wall-clock durations per subsystem (``record("relaxed_planning", 0.012)``)."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._samples: dict[str, list[float]] = {}

    def record(self, name: str, seconds: float) -> None:
        with self._lock:
            self._samples.setdefault(name, []).append(float(seconds))

    @contextmanager
    def measure(self, name: str) -> Iterator[None]:
        """``with timings.measure("obstruction_detection"): ...`` records the block's duration."""
        t0 = time.perf_counter()
        try:
            yield
        finally:
            self.record(name, time.perf_counter() - t0)

    def samples(self, name: str) -> list[float]:
        with self._lock:
            return list(self._samples.get(name, ()))

    def summary(self) -> dict[str, TimingSummary]:
        with self._lock:
            items = {k: list(v) for k, v in self._samples.items() if v}
        return {
            k: TimingSummary(len(v), statistics.median(v), statistics.fmean(v), max(v), sum(v))
            for k, v in sorted(items.items())
        }


@dataclass
class Services:
    """What behaviours share. Built by the runner (:func:`create_services`) or by tests.

    Attributes:
        executor: long compute (see :class:`ComputeExecutor`).
        costmap: the robot's layered costmap; the Sense behaviours and MarkTraversable own
            its layers, jobs get copies.
        obstruction_tracker: holes and spills across frames (report ids = costmap ids).
        candidate_tracker: candidate objects across views.
        timings: subsystem durations for the report.
        control_dt: the control period [s]: how far the world advances per tick.
        seed: the run's seed (already wrapped into [0, 2**32)).
        rng: the run's random generator (seeded from ``seed``); use it, not global RNGs.
        map_boxes: the static map's furniture (known a priori, like the walls): where a
            regrasp may put an object down, and what the arms must not hit.
        map_walls, wall_height: the static map's walls and their height [m] (the arms'
            obstacles).
    """

    executor: ComputeExecutor
    costmap: LayeredCostmap
    obstruction_tracker: ObstructionTracker
    candidate_tracker: CandidateTracker
    timings: TimingRecorder = field(default_factory=TimingRecorder)
    control_dt: float = CONTROL_DT
    seed: int = 0
    rng: np.random.Generator = field(default_factory=lambda: np.random.default_rng(0))
    map_boxes: tuple[MapBox, ...] = ()
    map_walls: tuple[Wall, ...] = ()
    wall_height: float = 1.2

    def shutdown(self) -> None:
        self.executor.shutdown()


def create_services(
    static_map: StaticMap,
    seed: int,
    deterministic: bool = True,
    tracker_config: TrackerConfig | None = None,
    fusion_config: FusionConfig | None = None,
    control_dt: float = CONTROL_DT,
) -> Services:
    """Services for one run on ``static_map``; seeds Python's and NumPy's global RNGs too
    (for any library that uses them) from ``seed``."""
    seed = normalise_seed(seed)
    random.seed(seed)
    np.random.seed(seed)  # the legacy global RNG, for libraries that use it
    grid, occupied = build_occupancy(static_map)
    return Services(
        executor=ComputeExecutor(deterministic=deterministic),
        costmap=LayeredCostmap(grid, occupied),
        obstruction_tracker=ObstructionTracker(tracker_config),
        candidate_tracker=CandidateTracker(fusion_config),
        control_dt=control_dt,
        seed=seed,
        rng=np.random.default_rng(seed),
        map_boxes=tuple(static_map.boxes),
        map_walls=tuple(static_map.walls),
        wall_height=static_map.wall_height,
    )
