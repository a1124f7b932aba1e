"""``--record FILE.rrd``: a Rerun recording of a run on a simulated-time timeline
(``sim_time``; ``tick`` counts ticks), open it with ``rerun FILE.rrd``.

:class:`RunRecording` is a post-tick observer (it changes nothing): after every tick it
reads the blackboard the way :class:`~bt_envtool.app.report.RunRecorder` does, the tree's
status, the timings, and, for display only, the simulator's link poses, and logs

* every ``every_n_frames``-th head camera frame: RGB, depth, pinhole and pose (the frustum),
  the coloured point cloud, and the robot's links (:mod:`bt_envtool.app.recording_robot`);
* the costmap layers that changed, once a simulated second; the plan, obstructions,
  candidate verdicts and the grasp, carry and drop targets whenever they change (:mod:`bt_envtool.app.recording_scene`);
* per tick: the base pose (odometry), the tree's status and running leaf as a text log
  (``tree/status``), and new timing samples as scalar plots (``timings/<name>`` [s]);
  the trajectory so far once a simulated second.
"""

from __future__ import annotations

import datetime
import logging
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import py_trees
import rerun as rr
from py_trees.behaviour import Behaviour
from py_trees.common import Access, Status

from bt_envtool.app import recording_robot as robot_log
from bt_envtool.app import recording_scene as scene_log
from bt_envtool.app.candidate_verdicts import judge_candidates
from bt_envtool.app.views import leaf_description
from bt_envtool.behaviours import keys
from bt_envtool.geometry import FloatArray, Pose2D
from bt_envtool.services import TimingRecorder
from bt_envtool.skills.map.costmap import LayeredCostmap

_log = logging.getLogger(__name__)

APPLICATION_ID = "bt-envtool"
TIMELINE = "sim_time"
TRAJECTORY = "world/robot/trajectory"
ODOMETRY = "world/robot/odometry"
TREE_STATUS = "tree/status"
TRAJECTORY_EVERY_S = 1.0
# Rerun's default batcher cuts a chunk every 200 ms of wall time: with ~60 link entities
# logged per frame that is one tiny chunk per link and frame, each with its own schema
# (measured: 6.6 MB of overhead for 85 transforms x 50 frames; 0.5 MB with this config).
FLUSH_TICK = datetime.timedelta(seconds=5)
FLUSH_BYTES = 32 * 2**20
COSTMAP_EVERY_S = 1.0  # the layers that changed, at most this often (the scanned space grows every frame)

_READ = (
    keys.BASE_POSE,
    keys.FRAME,
    keys.FRAME_SEQ,
    keys.OBSTRUCTIONS,
    keys.OBSTRUCTIONS_VERSION,
    keys.CANDIDATES,
    keys.CANDIDATES_VERSION,
    keys.PLAN,
    keys.PLAN_VERSION,
    keys.COSTMAP,
    keys.QUERY,
    keys.TARGET,
    keys.EXCLUDED_CANDIDATES,
    keys.STANCE,
    keys.CROSSING_POSE,
    keys.CARRY_ROUTE,
    keys.DROP_POSE,
    keys.OUTCOME,
)
_LEVEL = {Status.RUNNING: "INFO", Status.SUCCESS: "INFO", Status.FAILURE: "WARN", Status.INVALID: "DEBUG"}


class RunRecording:
    """Writes ``path`` (.rrd); see the module docstring. Call :meth:`attach` before the
    first tick, :meth:`after_tick` after each, :meth:`close` at the end.

    Args:
        path: the .rrd file to write.
        costmap: the robot's costmap (its grid places the map view).
        every_n_frames: log every n-th head camera frame's images and points (>= 1).
        link_poses: returns every robot link's world pose (4x4) by name, for display;
            None: no robot model.
        urdf_text: the robot's URDF (absolute mesh paths) for the link meshes.
        name: the recording's name (e.g. the scenario).
    """

    def __init__(
        self,
        path: Path,
        costmap: LayeredCostmap,
        every_n_frames: int = 1,
        link_poses: Callable[[], dict[str, FloatArray]] | None = None,
        urdf_text: str | None = None,
        name: str = "",
    ) -> None:
        if every_n_frames < 1:
            raise ValueError(f"every_n_frames must be >= 1, got {every_n_frames}")
        self.path, self.every_n_frames, self.link_poses = path, every_n_frames, link_poses
        self.grid = costmap.grid
        path.parent.mkdir(parents=True, exist_ok=True)
        self.stream = rr.RecordingStream(
            APPLICATION_ID, batcher_config=rr.ChunkBatcherConfig(flush_tick=FLUSH_TICK, flush_num_bytes=FLUSH_BYTES)
        )
        self.stream.set_log_time_enabled(False)  # only simulated time and ticks: same run, same timeline
        self.stream.save(str(path))
        if name:
            self.stream.send_recording_name(name)
        self.stream.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        self._layers: dict[str, np.ndarray] = {}
        self._next_costmap = 0.0
        self.links: list[str] = []
        if link_poses is not None and urdf_text is not None:
            self.links = robot_log.log_robot_model(self.stream, robot_log.link_visuals(urdf_text))
        self._client: py_trees.blackboard.Client | None = None
        self._seen: dict[str, Any] = {}
        self._timing_counts: dict[str, int] = {}
        self._trajectory: list[tuple[float, float]] = []
        self._next_trajectory = 0.0
        self.ticks = 0
        self.frames_logged = 0

    def attach(self) -> None:
        self._client = py_trees.blackboard.Client(name="RunRecording")
        for key in _READ:
            self._client.register_key(key=key, access=Access.READ)

    def _get(self, key: str, default: Any = None) -> Any:
        assert self._client is not None, "attach() first"
        return self._client.get(key) if self._client.exists(key) else default

    def _changed(self, what: str, value: Any) -> bool:
        """Whether ``value`` differs from the last one seen under ``what`` (remembers it)."""
        if what in self._seen and self._seen[what] == value:
            return False
        self._seen[what] = value
        return True

    def after_tick(self, stamp: float, root: Behaviour, timings: TimingRecorder) -> None:
        """Log this tick (simulated time ``stamp`` [s]); see the module docstring."""
        self.ticks += 1
        self.stream.set_time(TIMELINE, duration=stamp)
        self.stream.set_time("tick", sequence=self.ticks)
        self.stream.log(
            TREE_STATUS, rr.TextLog(f"{root.status.value}: {leaf_description(root)}", level=_LEVEL[root.status])
        )
        pose: Pose2D | None = self._get(keys.BASE_POSE)
        if pose is not None:
            self._log_base(stamp, pose)
        seq = int(self._get(keys.FRAME_SEQ, 0))
        if seq and self._changed("frame", seq):
            self._log_frame(seq)
        costmap = self._get(keys.COSTMAP)
        if costmap is not None and stamp >= self._next_costmap - 1e-9:
            self._next_costmap = stamp + COSTMAP_EVERY_S
            scene_log.log_costmap(self.stream, costmap, self._layers)
        self._log_knowledge(pose)
        self._log_timings(timings)

    def _log_base(self, stamp: float, pose: Pose2D) -> None:
        vector = (0.5 * math.cos(pose.yaw), 0.5 * math.sin(pose.yaw), 0.0)
        self.stream.log(
            ODOMETRY, rr.Arrows3D(origins=[(pose.x, pose.y, 0.05)], vectors=[vector], colors=[(20, 20, 120)])
        )
        self._trajectory.append((pose.x, pose.y))
        if stamp >= self._next_trajectory - 1e-9:
            self._next_trajectory = stamp + TRAJECTORY_EVERY_S
            xy = np.asarray(self._trajectory[::5] + self._trajectory[-1:], dtype=float)
            strip = np.column_stack([xy, np.full(len(xy), 0.01)])
            self.stream.log(TRAJECTORY, rr.LineStrips3D([strip], colors=[(30, 110, 230)], radii=0.02))
            scene_log.log_robot_on_map(self.stream, self.grid, pose)

    def _log_frame(self, seq: int) -> None:
        """A new head frame: the robot's links, and every n-th frame the images and points."""
        if self.link_poses is not None and self.links:
            robot_log.log_link_poses(self.stream, self.link_poses(), self.links)
        frame = self._get(keys.FRAME)
        if frame is not None and (seq - 1) % self.every_n_frames == 0:
            robot_log.log_camera_frame(self.stream, frame, with_pinhole=self.frames_logged == 0)
            self.frames_logged += 1

    def _log_knowledge(self, pose: Pose2D | None) -> None:
        if self._changed("plan", self._get(keys.PLAN_VERSION, -1)):
            scene_log.log_plan(self.stream, self._get(keys.PLAN), self.grid)
        reported = list(self._get(keys.OBSTRUCTIONS, []))
        if self._changed("obstructions", self._get(keys.OBSTRUCTIONS_VERSION, -1)) and reported:
            scene_log.log_obstructions(self.stream, reported)
        candidates = list(self._get(keys.CANDIDATES, []))
        query, target = self._get(keys.QUERY), self._get(keys.TARGET)
        target_id = None if target is None else target.candidate_id
        excluded = frozenset(self._get(keys.EXCLUDED_CANDIDATES, frozenset()))
        judged = (self._get(keys.CANDIDATES_VERSION, -1), id(query), target_id, excluded)
        if self._changed("candidates", judged) and candidates:
            robot_xy = None if pose is None else (pose.x, pose.y)
            verdicts = judge_candidates(candidates, query, target_id, excluded, robot_xy)
            scene_log.log_candidates(self.stream, verdicts, {c.candidate_id: c.top_height for c in candidates})
        stance, crossing = self._get(keys.STANCE), self._get(keys.CROSSING_POSE)
        route, drop = self._get(keys.CARRY_ROUTE), self._get(keys.DROP_POSE)
        if self._changed("targets", (id(stance), id(crossing), id(route), id(drop))) and (
            stance or crossing or route or drop
        ):
            route_poses = None if route is None else list(route.poses)
            scene_log.log_targets(
                self.stream, None if stance is None else stance.base_pose, crossing, route_poses, drop
            )

    def _log_timings(self, timings: TimingRecorder) -> None:
        for name in timings.summary():
            samples = timings.samples(name)
            for value in samples[self._timing_counts.get(name, 0) :]:
                self.stream.log(f"timings/{name}", rr.Scalars(value))
            self._timing_counts[name] = len(samples)

    def close(self, stamp: float, outcome: str = "", reason: str = "") -> None:
        """Log the outcome as the last status line at the final simulated time ``stamp``
        [s] and finish the file."""
        self.stream.set_time(TIMELINE, duration=stamp)
        if outcome:
            self.stream.log(TREE_STATUS, rr.TextLog(f"run ended: {outcome} ({reason})", level="INFO"))
        self.stream.flush()
        self.stream.disconnect()
        _log.info("wrote the recording %s (%d frames logged)", self.path, self.frames_logged)
