"""Following a path only through floor the robot has seen free: the one guarded follower
that every base move along a path uses (the global path, an exploration or approach path,
each leg of a carry).

Each control tick :meth:`GuardedFollower.step`:

1. measures how far the footprint (the base, with a carried load when there is one) can
   move along the path at the path's headings before it would touch a lethal cell (map,
   seen obstacle, unscanned floor or outside the map:
   :func:`~bt_envtool.skills.navigation.path_clearance.free_distance_ahead`), over the
   follower's braking distance plus ``extra_check``;
2. asks the :class:`~bt_envtool.skills.navigation.path_following.PathFollower` for the twist,
   braking to stop short of the first lethal cell when there is one;
3. says where the head should look: at that cell (the robot must see it before it may go
   on); else at the first unscanned floor the base will reach within ``preview`` [m] along
   the path (seen before the base gets there, it need not stop for it: carrying backwards,
   the floor where it is going is never ahead of the camera); else ``look_ahead`` [m]
   further along the path (None when not configured: the caller chooses, e.g. past a
   carried load);
4. turns the standing base towards a blocking cell far off its heading (the head camera
   cannot see the floor beside the base past the tucked arms), when ``turn_to_look`` is set;
5. crawls onto a placed object: where the wheels' support (grown by ``crawl_lead``) will
   reach a traversable override cell (a board across a hole), the speed is bounded so that
   the base is down to ``crawl_speed`` when its casters get there (a caster that meets a
   3 cm board edge fast kicks the board away instead of climbing it);
6. times how long the base has stood still in front of unscanned floor; past
   ``blocked_timeout_s`` [s] of simulated time the step reports ``timed_out``;
7. watches progress along the path: where the base gets no further along it (``stall_progress``
   [m], or on to its next pose) for ``stall_timeout_s`` [s] though nothing stops it (held by
   something the map does not show, a follower that cannot settle on a move), the step
   reports ``stalled`` (generated gen_s1_0012: a carry that jittered in place for 800 s
   until the time limit).

Pure and deterministic: the caller passes the costmap, odometry, ``dt`` and the clock.
Units: metres, radians, seconds; world frame except the twist (base frame).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from bt_envtool.geometry import BoolGrid, Pose2D, wrap_angle
from bt_envtool.skills.map.costmap import LayeredCostmap
from bt_envtool.skills.map.footprint import Footprint
from bt_envtool.skills.navigation.path_clearance import BARE_BASE, distance_to_traversable, free_distance_ahead
from bt_envtool.skills.navigation.path_following import FollowCommand, FollowerConfig, PathFollower

_STOPPED_SPEED = 1e-3  # [m/s] a commanded speed below this counts as standing still


@dataclass(frozen=True)
class GuardConfig:
    """Parameters of :class:`GuardedFollower`.

    Attributes:
        footprint: the footprint checked along the path (the bare base by default).
        extra_check: checked this much [m] beyond the follower's braking distance.
        blocked_timeout_s: simulated time [s] the base may stand at unscanned floor.
        look_ahead: the head looks this far [m] along the path when the way is clear;
            None: the step gives no look target then.
        preview: the head looks at the first unscanned floor the base (without a load:
            a load may pass above unscanned floor) reaches within this distance [m] along
            the path, before it has to stop for it; None: it is not looked for.
        turn_to_look: a blocking cell more than this [rad] off the heading of the standing
            base turns it towards the cell; None: never turn.
            Nearer than ``floor_seen_aside`` it turns until the cell is where the camera
            sees floor that near.
        turn_rate: yaw rate bound [rad/s] of that turn.
        floor_seen_ahead: the nearest floor [m from the base's centre] the head camera sees
            straight ahead (over the base's front; 0.38 m measured in SAPIEN, arms tucked).
        floor_seen_aside: the nearest floor [m] it sees 1.2 rad off the heading (past the
            tucked arms and shoulders; 0.81-0.84 m measured).
        crawl_speed: speed bound [m/s] while the wheels' support is on, or reaching, a
            traversable override (a placed object); None: no bound.
        crawl_lead: the support rectangle is grown by this [m] for that test (the wheels'
            radius ahead of their axles, and a little more).
        crawl_decel: deceleration [m/s^2] of the speed profile down to ``crawl_speed``.
        stall_timeout_s: simulated time [s] without progress before ``stalled``.
        stall_progress: arc length [m] along the path that counts as progress.
    """

    footprint: Footprint = BARE_BASE
    extra_check: float = 0.3
    blocked_timeout_s: float = 20.0
    look_ahead: float | None = 1.8
    preview: float | None = 3.0
    turn_to_look: float | None = 0.6
    turn_rate: float = 0.6
    floor_seen_ahead: float = 0.38
    floor_seen_aside: float = 0.83
    crawl_speed: float | None = 0.15
    crawl_lead: float = 0.12
    crawl_decel: float = 0.3
    stall_timeout_s: float = 30.0
    stall_progress: float = 0.05

    def __post_init__(self) -> None:
        for name in ("extra_check", "blocked_timeout_s", "turn_rate", "crawl_lead", "crawl_decel", "stall_timeout_s"):
            value = getattr(self, name)
            if not math.isfinite(value) or value < 0.0:
                raise ValueError(f"GuardConfig.{name} must be a finite value >= 0, got {value!r}")


@dataclass(frozen=True)
class GuardedCommand:
    """One tick's output of :meth:`GuardedFollower.step`.

    Attributes:
        vx, vy, wz: the twist to command [m/s, m/s, rad/s], base frame.
        done: the path's end is reached and the base has stopped.
        blocking_xy: the first lethal cell ahead [m] (None: the way is clear).
        preview_xy: the first unscanned floor further along (module docstring), or None.
        look_xy: where the head should look on the floor [m], or None.
        standing_s: how long [s] the base has stood still at ``blocking_xy``.
        timed_out: ``standing_s`` passed ``blocked_timeout_s``.
        stalled: no progress along the path for ``stall_timeout_s`` (module docstring).
        follow: the follower's own output for this tick.
    """

    vx: float
    vy: float
    wz: float
    done: bool
    blocking_xy: tuple[float, float] | None
    preview_xy: tuple[float, float] | None
    look_xy: tuple[float, float] | None
    standing_s: float
    timed_out: bool
    stalled: bool
    follow: FollowCommand


def point_along(path: Sequence[Pose2D], s: float) -> tuple[float, float]:
    """The point [m] at arc length ``s`` [m] along the path (clamped to its ends)."""
    xy = np.array([(p.x, p.y) for p in path], dtype=float)
    if len(xy) == 1:
        return float(xy[0, 0]), float(xy[0, 1])
    arc = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))])
    s = min(max(s, 0.0), float(arc[-1]))
    return float(np.interp(s, arc, xy[:, 0])), float(np.interp(s, arc, xy[:, 1]))


class GuardedFollower:
    """Follows one path at a time through seen-free floor; see the module docstring."""

    def __init__(self, follower: FollowerConfig | None = None, guard: GuardConfig | None = None) -> None:
        self.guard = guard or GuardConfig()
        self._follower = PathFollower(follower)
        self._path: tuple[Pose2D, ...] = ()
        self._index = 0
        self._standing_since: float | None = None
        self._progress: tuple[int, float, float] | None = None  # (index, path_s, since [s])
        self._load_exempt: BoolGrid | None = None

    @property
    def path(self) -> tuple[Pose2D, ...]:
        return self._path

    def start(
        self, path: Sequence[Pose2D], final_yaw: float | None = None, load_exempt: BoolGrid | None = None
    ) -> None:
        """Follow ``path`` (world frame, at least one pose) to ``final_yaw`` [rad] (the last
        pose's yaw when None); a carried load may pass above the ``load_exempt`` cells."""
        self._follower.start(path, final_yaw=final_yaw)
        self._load_exempt = load_exempt
        self._path = tuple(path)
        self._index = 0
        self._standing_since = None
        self._progress = None

    def step(self, costmap: LayeredCostmap, pose: Pose2D, velocity: ArrayLike, dt: float, now: float) -> GuardedCommand:
        """The command for the next ``dt`` [s] at simulated time ``now`` [s]."""
        if not self._path:
            raise RuntimeError("GuardedFollower.step called before start()")
        g = self.guard
        free, blocking = free_distance_ahead(
            costmap,
            self._path,
            self._index,
            self._follower.check_distance + g.extra_check,
            g.footprint,
            pose,
            load_exempt=self._load_exempt,
        )
        cmd = self._follower.command(
            pose,
            velocity,
            dt,
            clear_ahead=blocking is None,
            clear_distance=None if blocking is None else free,
            speed_limit=self._crawl_limit(costmap, pose),
        )
        self._index = cmd.path_index
        turn = self._turn_to_look(pose, cmd, blocking)
        standing_s = self._standing(cmd, blocking, now)
        preview = None if blocking is not None else self._preview(costmap, pose)
        return GuardedCommand(
            vx=cmd.vx,
            vy=cmd.vy,
            wz=cmd.wz if turn is None else turn,
            done=cmd.done,
            blocking_xy=blocking,
            preview_xy=preview,
            look_xy=self._look_target(cmd, blocking or preview),
            standing_s=standing_s,
            timed_out=standing_s > g.blocked_timeout_s,
            stalled=self._stalled(cmd, now),
            follow=cmd,
        )

    def _crawl_limit(self, costmap: LayeredCostmap, pose: Pose2D) -> float | None:
        """The speed bound [m/s] that has the base crawling when its wheels reach a placed
        object (None: no bound)."""
        g = self.guard
        if g.crawl_speed is None:
            return None
        v_max = self._follower.config.max_speed
        reach = max(v_max**2 - g.crawl_speed**2, 0.0) / (2.0 * g.crawl_decel) if g.crawl_decel > 0.0 else 0.0
        d = distance_to_traversable(costmap, self._path, self._index, reach, g.footprint, pose, g.crawl_lead)
        if d is None:
            return None
        return math.sqrt(g.crawl_speed**2 + 2.0 * g.crawl_decel * d)

    def _preview(self, costmap: LayeredCostmap, pose: Pose2D) -> tuple[float, float] | None:
        """The first unscanned cell [m] the bare base reaches within ``preview`` along the
        path, or None."""
        if self.guard.preview is None:
            return None
        _, cell = free_distance_ahead(costmap, self._path, self._index, self.guard.preview, BARE_BASE, pose)
        if cell is None:
            return None
        return cell if costmap.unscanned_at(*costmap.grid.world_to_cell(*cell)) else None

    def _look_target(self, cmd: FollowCommand, blocking: tuple[float, float] | None) -> tuple[float, float] | None:
        if blocking is not None:
            return blocking
        if self.guard.look_ahead is None:
            return None
        return point_along(self._path, cmd.path_s + self.guard.look_ahead)

    def _turn_to_look(self, pose: Pose2D, cmd: FollowCommand, blocking: tuple[float, float] | None) -> float | None:
        """A yaw rate [rad/s] that turns the standing base towards a blocking cell far off
        its heading, or None (the follower steers)."""
        limit = self.guard.turn_to_look
        if limit is None or blocking is None or math.hypot(cmd.vx, cmd.vy) > _STOPPED_SPEED:
            return None
        bearing = wrap_angle(math.atan2(blocking[1] - pose.y, blocking[0] - pose.x) - pose.yaw)
        if abs(bearing) <= self._seen_within(math.hypot(blocking[0] - pose.x, blocking[1] - pose.y), limit):
            return None
        rate = self.guard.turn_rate
        return float(np.clip(1.5 * bearing, -rate, rate))

    def _seen_within(self, distance: float, limit: float) -> float:
        """The bearing [rad] within which the camera sees the floor at ``distance`` [m] from
        the base's centre, at most ``limit``: the arms and shoulders hide the floor beside
        the base nearer than ``floor_seen_aside`` at 1.2 rad off the heading, the base's
        front the floor nearer than ``floor_seen_ahead`` straight ahead (in between,
        linear). A cell 0.45 m away 0.5 rad off the heading stays unseen (generated
        gen_s1_0022: the base turned until it was 0.6 rad off and waited)."""
        g = self.guard
        span = max(g.floor_seen_aside - g.floor_seen_ahead, 1e-6)
        return min(limit, max(1.2 * (distance - g.floor_seen_ahead) / span, 0.05))

    def _stalled(self, cmd: FollowCommand, now: float) -> bool:
        """Whether the base has got no further along the path for ``stall_timeout_s``."""
        last = self._progress
        if cmd.done:
            return False
        if last is None or cmd.path_index > last[0] or cmd.path_s >= last[1] + self.guard.stall_progress:
            self._progress = (cmd.path_index, cmd.path_s, now)
            return False
        return now - last[2] > self.guard.stall_timeout_s

    def _standing(self, cmd: FollowCommand, blocking: tuple[float, float] | None, now: float) -> float:
        """How long [s] the base has stood still in front of a blocking cell."""
        if blocking is None or math.hypot(cmd.vx, cmd.vy) >= _STOPPED_SPEED:
            self._standing_since = None
            return 0.0
        if self._standing_since is None:
            self._standing_since = now
        return now - self._standing_since
