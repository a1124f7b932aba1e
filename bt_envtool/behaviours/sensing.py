"""Sensing near the root, once per tick, so every decision of a tick sees the same data
(``py_trees_ros_tutorials/one_data_gathering.py``): odometry, a head frame every few
ticks, and from that frame the obstruction tracker, the scanned/obstacle layers and the
candidate objects. Every behaviour here returns SUCCESS (sensing never holds the tree up);
the candidate clustering runs in the background and lands on the next tick.
"""

from __future__ import annotations

import math
import time

import numpy as np
from py_trees.common import Status

from bt_envtool.behaviours import keys
from bt_envtool.behaviours.base import Job, RobotBehaviour
from bt_envtool.geometry import Pose2D
from bt_envtool.robot import ARMS, CameraFrame, JointGroup
from bt_envtool.robot_model import PR2_BASE
from bt_envtool.skills.map.costmap import rasterise_obstructions
from bt_envtool.skills.map.grid import GridSpec
from bt_envtool.skills.map.kernels import disc_cells
from bt_envtool.skills.perception.boxes import OrientedBox
from bt_envtool.skills.perception.clusters import ClusterConfig, find_object_clusters
from bt_envtool.skills.perception.depth_filter import DepthFilterConfig, filter_depth_frame
from bt_envtool.skills.perception.frame_points import FramePoints, prepare_frame_points
from bt_envtool.skills.perception.observations import ObjectCluster
from bt_envtool.skills.perception.obstruction_detection import DetectionConfig, detect_obstructions
from bt_envtool.skills.perception.scanned_space import ScanConfig, update_scanned_space
from bt_envtool.skills.perception.self_filter import arm_boxes, robot_self_filter


class ReadOdometry(RobotBehaviour):
    """Snapshot odometry and the clock for this tick.

    Outputs:
        /perception/base_pose (Pose2D): base pose in the world [m, rad].
        /perception/base_velocity (ndarray (3,)): vx, vy [m/s] (base frame), wz [rad/s].
        /perception/stamp (float): simulated time [s].
        /task/tick (int): ticks so far, this one included.
    """

    def __init__(self, name: str = "ReadOdometry") -> None:
        super().__init__(name)
        self.writes(keys.BASE_POSE, keys.BASE_VELOCITY, keys.STAMP, keys.TICK)

    def update(self) -> Status:
        pose = self.robot.base_pose()
        self.write(keys.BASE_POSE, pose)
        self.write(keys.BASE_VELOCITY, np.asarray(self.robot.base_velocity(), dtype=float))
        self.write(keys.STAMP, self.robot.time)
        tick = self.increment(keys.TICK)
        self.feedback_message = f"tick {tick}: ({pose.x:.2f}, {pose.y:.2f}, {math.degrees(pose.yaw):.0f} deg)"
        return Status.SUCCESS


class CaptureHeadFrame(RobotBehaviour):
    """Render the head RGB-D camera every ``every_n_ticks``-th tick (5 Hz at 20 Hz control:
    a 640x480 frame costs ~45 ms of rendering, so no more often) and clean its depth
    (:func:`~bt_envtool.skills.perception.depth_filter.filter_depth_frame`). A capture that
    gives no frame (lost by the camera) leaves the last frame and the count as they were.

    Inputs:
        /manipulation/held_object_box (OrientedBox | None): a carried object, world frame.
    Outputs:
        /perception/frame (CameraFrame): the latest frame (kept between captures).
        /perception/frame_seq (int): frames captured so far.
        /perception/self_filter (list[OrientedBox]): world boxes around the robot's own
            body (and what it carries) for that frame; perception ignores points inside.
        /perception/frame_points (FramePoints): that frame's per-pixel map cells and
            self-filter hits, prepared once for the three perception skills.
    """

    def __init__(
        self, name: str = "CaptureHeadFrame", every_n_ticks: int = 4, depth_filter: DepthFilterConfig | None = None
    ) -> None:
        super().__init__(name)
        if every_n_ticks < 1:
            raise ValueError(f"every_n_ticks must be >= 1, got {every_n_ticks}")
        self.every_n_ticks = every_n_ticks
        self.depth_filter = depth_filter or DepthFilterConfig()
        self._lost = 0
        self._ticks = 0
        self.reads(keys.HELD_OBJECT_BOX)
        self.writes(keys.FRAME, keys.FRAME_SEQ, keys.SELF_FILTER, keys.FRAME_POINTS)

    def update(self) -> Status:
        due = self._ticks % self.every_n_ticks == 0
        self._ticks += 1
        if not due:
            wait = self.every_n_ticks - (self._ticks - 1) % self.every_n_ticks - 1
            self.feedback_message = f"frame {self.read(keys.FRAME_SEQ, 0)}; next in {wait} tick(s)"
            return Status.SUCCESS
        with self.services.timings.measure("frame_capture"):
            captured = self.robot.capture_head()
        if captured is None:
            self._lost += 1
            self.feedback_message = f"no frame from the camera ({self._lost} lost so far)"
            return Status.SUCCESS
        with self.services.timings.measure("depth_filter"):
            frame = filter_depth_frame(captured, self.depth_filter)
        carried: OrientedBox | None = self.read(keys.HELD_OBJECT_BOX)
        self.write(keys.FRAME, frame)
        r = self.robot
        arms = arm_boxes(
            r.kinematics,
            frame.base_pose,
            {g: r.joint_positions(g) for g in ARMS},
            float(r.joint_positions(JointGroup.TORSO)[0]),
        )
        boxes = robot_self_filter(frame.base_pose, carried=carried) + arms
        self.write(keys.SELF_FILTER, boxes)
        with self.services.timings.measure("frame_points"):
            self.write(keys.FRAME_POINTS, prepare_frame_points(frame, self.services.costmap.grid, boxes))
        seq = self.increment(keys.FRAME_SEQ)
        self.feedback_message = f"frame {seq} at t={frame.stamp:.2f} s"
        return Status.SUCCESS


class _FrameConsumer(RobotBehaviour):
    """Acts once per new frame (``/perception/frame_seq`` changed)."""

    def __init__(self, name: str) -> None:
        super().__init__(name)
        self.reads(keys.FRAME, keys.FRAME_SEQ, keys.SELF_FILTER, keys.FRAME_POINTS, keys.BASE_POSE)
        self._seen_seq = 0

    def new_frame(self) -> CameraFrame | None:
        seq = int(self.read(keys.FRAME_SEQ, 0))
        frame: CameraFrame | None = self.read(keys.FRAME)
        if frame is None or seq == self._seen_seq:
            return None
        self._seen_seq = seq
        return frame

    def self_filter(self) -> list[OrientedBox]:
        return list(self.read(keys.SELF_FILTER, []))

    def frame_points(self) -> FramePoints | None:
        """The prepared points of the latest frame (the skills check that they match)."""
        points: FramePoints | None = self.read(keys.FRAME_POINTS)
        return points


class TrackObstructions(_FrameConsumer):
    """Detect holes and spills in each new frame and fold them into the tracker (paper
    IV-A); reported tracks are written into the costmap's obstruction layer.

    Inputs:
        /perception/frame, /perception/frame_seq, /perception/self_filter, /perception/base_pose.
    Outputs:
        /perception/observations (list[ObstructionObservation]): this frame's detections.
        /perception/obstructions (list[TrackedObstruction]): reported tracks, by id.
        /perception/obstructions_version (int): the tracker's version.
        /map/version (int): +1 when the obstruction layer changed.
    """

    def __init__(self, name: str = "TrackObstructions", detection: DetectionConfig | None = None) -> None:
        super().__init__(name)
        self.detection = detection or DetectionConfig()
        self.writes(keys.OBSERVATIONS, keys.OBSTRUCTIONS, keys.OBSTRUCTIONS_VERSION, keys.MAP_VERSION, keys.COSTMAP)

    def update(self) -> Status:
        frame = self.new_frame()
        tracker = self.services.obstruction_tracker
        if frame is None:
            self.feedback_message = f"{len(tracker.reported())} reported (no new frame)"
            return Status.SUCCESS
        with self.services.timings.measure("obstruction_detection"):
            observations = detect_obstructions(
                frame, self.detection, exclude=self.self_filter(), points=self.frame_points()
            )
        before = tracker.version
        tracker.update(observations, frame.base_pose.xy, frame.stamp)
        reported = tracker.reported()
        self.write(keys.OBSERVATIONS, observations)
        self.write(keys.OBSTRUCTIONS, reported)
        self.write(keys.OBSTRUCTIONS_VERSION, tracker.version)
        if tracker.version != before:
            rasterise_obstructions(self.services.costmap, reported)
            self.increment(keys.MAP_VERSION)
        self.write(keys.COSTMAP, self.services.costmap)
        tracks = tracker.tracks()
        self.feedback_message = (
            f"{len(observations)} seen, {len(tracks)} tracked, {len(reported)} reported (v{tracker.version})"
        )
        return Status.SUCCESS


START_FOOTPRINT_RADIUS = PR2_BASE.body_radius + 0.15  # [m]


class UpdateScannedSpace(_FrameConsumer):
    """Fold each new frame into the scanned-floor and obstacle layers. On the first tick
    the floor under the robot's own footprint and a hand's breadth around it
    (``footprint_radius`` [m]) is marked scanned: the robot stands on it, and the camera
    cannot see past its own body and tucked arms to the floor right beside it.

    Inputs:
        /perception/frame, /perception/frame_seq, /perception/self_filter, /perception/base_pose.
    Outputs:
        /map/costmap (LayeredCostmap): the shared layers (scanned, obstacles updated in place).
        /map/version (int): +1 when obstacles were added or cleared.
        /map/scan_version (int): +1 when cells were newly scanned.
    """

    def __init__(
        self,
        name: str = "UpdateScannedSpace",
        scan: ScanConfig | None = None,
        footprint_radius: float = START_FOOTPRINT_RADIUS,
    ) -> None:
        super().__init__(name)
        self.scan = scan or ScanConfig()
        self.footprint_radius = footprint_radius
        self._marked_start = False
        self.writes(keys.COSTMAP, keys.MAP_VERSION, keys.SCAN_VERSION)

    def update(self) -> Status:
        costmap = self.services.costmap
        self.write(keys.COSTMAP, costmap)
        if not self._marked_start:
            pose: Pose2D = self.read(keys.BASE_POSE) or self.robot.base_pose()
            costmap.scanned |= disc_cells(costmap.grid, (pose.x, pose.y), self.footprint_radius) & ~costmap.static
            self._marked_start = True
            self.increment(keys.SCAN_VERSION)
        frame = self.new_frame()
        if frame is None:
            self.feedback_message = f"{int(costmap.scanned.sum())} cells scanned (no new frame)"
            return Status.SUCCESS
        with self.services.timings.measure("scanned_space"):
            change = update_scanned_space(
                costmap, frame, self.scan, exclude=self.self_filter(), points=self.frame_points()
            )
        if change.obstacles_added or change.obstacles_cleared:
            self.increment(keys.MAP_VERSION)
        if change.newly_scanned:
            self.increment(keys.SCAN_VERSION)
        self.feedback_message = (
            f"+{change.newly_scanned} scanned, +{change.obstacles_added}/-{change.obstacles_cleared} obstacle cells"
            if change.skipped is None
            else f"frame skipped: {change.skipped}"
        )
        return Status.SUCCESS


def _cluster_view(
    frame: CameraFrame,
    grid: GridSpec,
    static: np.ndarray,
    config: ClusterConfig,
    exclude: list[OrientedBox],
    points: FramePoints | None,
) -> tuple[list[ObjectCluster], float]:
    t0 = time.perf_counter()
    clusters = find_object_clusters(frame, grid, static, config, exclude, points)
    return clusters, time.perf_counter() - t0


class UpdateCandidates(_FrameConsumer):
    """Segment each new frame into object clusters (in the background: the result lands on
    the next tick) and fuse them into persistent candidates; a candidate whose place a
    frame sees through is marked missing (picked up, moved).

    Inputs:
        /perception/frame, /perception/frame_seq, /perception/self_filter.
    Outputs:
        /perception/clusters (list[ObjectCluster]): the latest evaluated view's clusters.
        /perception/candidates (list[Candidate]): present candidates.
        /perception/candidates_version (int): +1 whenever they changed.
    """

    def __init__(self, name: str = "UpdateCandidates", clustering: ClusterConfig | None = None) -> None:
        super().__init__(name)
        self.clustering = clustering or ClusterConfig()
        self._job: Job[tuple[list[ObjectCluster], float]] = Job()
        self.writes(keys.CLUSTERS, keys.CANDIDATES, keys.CANDIDATES_VERSION)

    def update(self) -> Status:
        tracker = self.services.candidate_tracker
        finished = self._job.poll()
        changed = False
        if finished is not None:
            clusters, seconds = finished.result()
            self.services.timings.record("candidate_evaluation", seconds)
            tracker.update(clusters)
            self.write(keys.CLUSTERS, clusters)
            changed = bool(clusters)
        frame = self.new_frame()
        if frame is not None:
            exclude = self.self_filter()
            changed |= bool(tracker.check_absence(frame, exclude))
            if not self._job.running:  # a view still being clustered: skip this one
                costmap = self.services.costmap
                self._job.start(
                    self.services,
                    _cluster_view,
                    *(frame, costmap.grid, costmap.static.copy(), self.clustering, exclude, self.frame_points()),
                )
        if changed or not self.blackboard.exists(keys.CANDIDATES):
            self.write(keys.CANDIDATES, tracker.candidates())
            self.increment(keys.CANDIDATES_VERSION)
        present = tracker.candidates()
        self.feedback_message = f"{len(present)} candidate(s)" + (" (clustering a view)" if self._job.running else "")
        return Status.SUCCESS


__all__ = [
    "CaptureHeadFrame",
    "ReadOdometry",
    "TrackObstructions",
    "UpdateCandidates",
    "UpdateScannedSpace",
]
