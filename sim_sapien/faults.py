"""The world's fault scheduler: injects the faults of :mod:`bt_envtool.faults` into a running
world, deciding *when* from what the world observes physically
(:mod:`sim_sapien.fault_watch`), never from the robot's blackboard, and never telling the
robot. Every choice it makes at random comes from the world's seed.

* ``slip@carry``: once a load has been carried (off the floor, moving with the base) for a
  seeded 1-3 s, its far end is pulled down with ``SLIP_FORCE_N`` for ``SLIP_PULL_S``
  (an impulse each control period: the physics step's forces last one step);
* ``nudge@drop``: a load that was carried, now resting, the grippers open, within 1 m of
  an obstruction: it is pushed (its velocity set each control period) a seeded
  0.15-0.4 m along or across the crossing (the base's heading at the drop, either sign);
* ``stall@dock``: the base moving slowly (< 0.2 m/s) towards a loose object within
  1.2 m, for 0.3 s: the drive is blocked for 3 s (commands are held back, then applied);
* ``crate@path``: the base driving straight (> 0.2 m/s, turning < 0.1 rad/s, for 1.5 s,
  after 5 s: on a straight stretch of its path, whose direction is then the direction of
  travel): a 0.4 m box appears 1.6 m ahead, where the floor is clear (and 1.5 m from
  holes, spills and loose objects, where the robot grasps and drops) and a detour beside
  it is open (:mod:`sim_sapien.fault_crate`);
* ``frames:P`` and ``blackout@T:D``: :meth:`FaultScheduler.deliver_frame` says whether a
  rendered frame reaches the robot.

:meth:`FaultScheduler.records` lists, per fault, whether and when it was injected.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import sapien

from bt_envtool.faults import FaultSpec
from bt_envtool.geometry import points_in_convex_polygon
from bt_envtool.scenario import Scenario
from sim_sapien.fault_crate import CratePlacer
from sim_sapien.fault_watch import WorldObserver, WorldSnapshot, obstruction_polygons
from sim_sapien.pr2 import PR2

_log = logging.getLogger(__name__)

SLIP_FORCE_N = 80.0  # [N] downwards on the load's far end
SLIP_PULL_S = 0.5  # [s]
SLIP_DELAY_S = (1.0, 3.0)  # [s] of carrying before the pull, seeded
NUDGE_DISTANCE_M = (0.15, 0.4)  # [m] seeded
NUDGE_SPEED = 0.5  # [m/s] of the push
NUDGE_MAX_S = 3.0  # [s] a push that has not got there by then stops
STALL_APPROACH_S = 0.3  # [s] of slow approach before the drive blocks


@dataclass
class FaultRecord:
    """What happened to one requested fault (the report's ``faults`` list)."""

    fault: str
    injected: bool = False
    at_s: float | None = None
    until_s: float | None = None
    detail: str = ""
    frames_lost: int = 0

    def as_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"fault": self.fault, "injected": self.injected, "at_s": _round(self.at_s)}
        if self.until_s is not None:
            out["until_s"] = _round(self.until_s)
        if self.detail:
            out["detail"] = self.detail
        if self.fault.startswith(("frames", "blackout")):
            out["frames_lost"] = self.frames_lost
        return out


def _round(value: float | None) -> float | None:
    return None if value is None else round(float(value), 3)


class _Injector:
    """One requested fault: watches snapshots and acts on the world."""

    needs_snapshot = True

    def __init__(self, spec: FaultSpec, rng: np.random.Generator) -> None:
        self.spec = spec
        self.rng = rng
        self.record = FaultRecord(str(spec))

    def update(self, snap: WorldSnapshot, dt: float) -> None:  # pragma: no cover - overridden
        raise NotImplementedError

    def inject(self, time: float, detail: str) -> None:
        self.record.injected, self.record.at_s, self.record.detail = True, time, detail
        _log.info("fault %s injected at t = %.2f s: %s", self.spec, time, detail)


class _Slip(_Injector):
    def __init__(self, spec: FaultSpec, rng: np.random.Generator, observer: WorldObserver) -> None:
        super().__init__(spec, rng)
        self.observer = observer
        self.delay = float(rng.uniform(*SLIP_DELAY_S))
        self.carried_s = 0.0
        self.target: str | None = None

    def update(self, snap: WorldSnapshot, dt: float) -> None:
        if self.record.until_s is not None and snap.time >= self.record.until_s:
            return
        if self.target is None:
            load = snap.carried()
            self.carried_s = self.carried_s + dt if load is not None else 0.0
            if load is None or self.carried_s < self.delay:
                return
            self.target = load.name
            self.inject(snap.time, f"{load.name}'s far end pulled down with {SLIP_FORCE_N:g} N for {SLIP_PULL_S:g} s")
            self.record.until_s = snap.time + SLIP_PULL_S
        body = next(b for b in snap.bodies if b.name == self.target)
        point = body.far_end(snap.base.xy)
        impulse = np.array([0.0, 0.0, -SLIP_FORCE_N * dt], dtype=np.float32)
        self.observer.body(body.name).add_force_at_point(impulse, point.astype(np.float32), "impulse")


class _Nudge(_Injector):
    def __init__(self, spec: FaultSpec, rng: np.random.Generator, observer: WorldObserver, scenario: Scenario) -> None:
        super().__init__(spec, rng)
        self.observer = observer
        self.polygons = obstruction_polygons(scenario)
        self.distance = float(rng.uniform(*NUDGE_DISTANCE_M))
        self.across = bool(rng.integers(2))
        self.sign = 1.0 if rng.integers(2) else -1.0
        self.carried: set[str] = set()
        self.resting_s = 0.0
        self.push: tuple[str, np.ndarray, np.ndarray] | None = None  # body, start xy, direction
        self.done = False

    def update(self, snap: WorldSnapshot, dt: float) -> None:
        if self.done:
            return
        if self.push is None:
            self._watch(snap, dt)
            return
        name, start, direction = self.push
        body = next(b for b in snap.bodies if b.name == name)
        moved = float(np.dot(body.center[:2] - start, direction))
        assert self.record.at_s is not None
        if moved >= self.distance or snap.time - self.record.at_s > NUDGE_MAX_S:
            self.done = True
            self.record.until_s = snap.time
            self.record.detail += f"; it moved {moved:.2f} m"
            return
        v = body.velocity.copy()
        v[:2] = NUDGE_SPEED * direction
        self.observer.body(name).set_linear_velocity(v.astype(np.float32))

    def _watch(self, snap: WorldSnapshot, dt: float) -> None:
        load = snap.carried()
        if load is not None:
            self.carried.add(load.name)
            self.resting_s = 0.0
            return
        for body in snap.bodies:
            if body.name not in self.carried or body.speed_xy > 0.05 or abs(body.velocity[2]) > 0.05:
                continue
            near = any(points_in_convex_polygon(body.center[:2], p, margin=1.0)[0] for p in self.polygons)
            if not (snap.grippers_open and near):
                continue
            self.resting_s += dt
            if self.resting_s < 0.3:
                return
            heading = np.array([math.cos(snap.base.yaw), math.sin(snap.base.yaw)])
            axis = np.array([-heading[1], heading[0]]) if self.across else heading
            direction = self.sign * axis
            self.push = (body.name, body.center[:2].copy(), direction)
            way = "across" if self.across else "along"
            self.inject(snap.time, f"{body.name} pushed {self.distance:.2f} m {way} the crossing")
            return
        self.resting_s = 0.0


class _Stall(_Injector):
    def __init__(self, spec: FaultSpec, rng: np.random.Generator) -> None:
        super().__init__(spec, rng)
        self.approach_s = 0.0

    def blocked(self, time: float) -> bool:
        r = self.record
        return r.injected and r.at_s is not None and r.until_s is not None and r.at_s <= time < r.until_s

    def update(self, snap: WorldSnapshot, dt: float) -> None:
        if self.record.injected:
            return
        speed = snap.base_speed
        docking = False
        if 0.01 < speed < 0.2 and snap.carried() is None:
            v = snap.base_velocity[:2] / speed
            for body in snap.bodies:
                to_body = body.center[:2] - snap.base.xy
                dist = float(np.hypot(*to_body))
                if dist < 1.2 and float(np.dot(v, to_body)) > 0.5 * dist:
                    docking = True
        self.approach_s = self.approach_s + dt if docking else 0.0
        if self.approach_s >= STALL_APPROACH_S:
            self.inject(snap.time, f"the base drive blocked for {self.spec.duration_s:g} s while docking")
            self.record.until_s = snap.time + self.spec.duration_s


class _Crate(_Injector):
    def __init__(self, spec: FaultSpec, rng: np.random.Generator, placer: CratePlacer) -> None:
        super().__init__(spec, rng)
        self.placer = placer
        self.driving_s = 0.0

    def update(self, snap: WorldSnapshot, dt: float) -> None:
        if self.record.injected:
            return
        straight = snap.base_speed > 0.2 and abs(float(snap.base_velocity[2])) < 0.1
        self.driving_s = self.driving_s + dt if straight else 0.0
        if snap.time < 5.0 or self.driving_s < 1.5:
            return
        where = self.placer.place_ahead(snap)
        if where is not None:
            self.inject(snap.time, f"a {self.placer.size:g} m box appeared at ({where[0]:.2f}, {where[1]:.2f})")


class _FrameLoss(_Injector):
    needs_snapshot = False

    def update(self, snap: WorldSnapshot, dt: float) -> None:
        return

    def lost(self, time: float) -> bool:
        if self.spec.kind == "frames":
            gone = bool(self.rng.random() < self.spec.share)
        else:
            gone = self.spec.start_s <= time < self.spec.start_s + self.spec.duration_s
        if gone:
            self.record.frames_lost += 1
            if not self.record.injected:
                self.inject(time, "frames lost" if self.spec.kind == "frames" else "the camera went dark")
                if self.spec.kind == "blackout":
                    self.record.until_s = self.spec.start_s + self.spec.duration_s
        return gone


class FaultScheduler:
    """The faults of one world. Call :meth:`update` before each control step and
    :meth:`deliver_frame` for each rendered head frame."""

    def __init__(
        self,
        specs: Sequence[FaultSpec],
        seed: int,
        scenario: Scenario,
        scene: sapien.Scene,
        pr2: PR2,
        objects: dict[str, sapien.Entity],
    ) -> None:
        self.specs = tuple(specs)
        self._seed = int(seed) % 2**32
        self._scenario, self._scene, self._pr2, self._objects = scenario, scene, pr2, objects
        self._observer = WorldObserver(scenario, pr2, objects)
        self._placer = CratePlacer(scenario, scene)
        self.reset()

    def reset(self) -> None:
        """Forget what happened (a new episode): every fault may happen again."""
        self._placer.remove()
        self._last_time: float | None = None
        self._injectors: list[_Injector] = [self._make(i, spec) for i, spec in enumerate(self.specs)]

    def _make(self, index: int, spec: FaultSpec) -> _Injector:
        rng = np.random.default_rng([self._seed, index, 0xFA])
        if spec.kind == "slip":
            return _Slip(spec, rng, self._observer)
        if spec.kind == "nudge":
            return _Nudge(spec, rng, self._observer, self._scenario)
        if spec.kind == "stall":
            return _Stall(spec, rng)
        if spec.kind == "crate":
            return _Crate(spec, rng, self._placer)
        return _FrameLoss(spec, rng)

    def update(self, time: float) -> None:
        """Observe the world at ``time`` [s] (after the last step) and act for the next step."""
        dt = 0.0 if self._last_time is None else time - self._last_time
        self._last_time = time
        active = [i for i in self._injectors if i.needs_snapshot]
        if not active:
            return
        snap = self._observer.snapshot(time)
        for injector in active:
            injector.update(snap, dt)

    def drive_blocked(self, time: float) -> bool:
        """Whether the base's drive is blocked at ``time`` [s] (``stall@dock``)."""
        return any(isinstance(i, _Stall) and i.blocked(time) for i in self._injectors)

    def deliver_frame(self, time: float) -> bool:
        """Whether a head frame rendered at ``time`` [s] reaches the robot."""
        lost = [i.lost(time) for i in self._injectors if isinstance(i, _FrameLoss)]
        return not any(lost)

    def records(self) -> list[dict[str, Any]]:
        """Per requested fault, in order: injected or not, when, and what was done."""
        return [i.record.as_dict() for i in self._injectors]
