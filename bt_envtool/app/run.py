"""The ``run`` job: one episode of a behaviour tree in SAPIEN, with live views, a report
and pictures.

The loop, one tick per control period (``CONTROL_DT`` = 0.05 s, 20 Hz):

1. tick the tree once (behaviours only set targets: a base twist, joint targets);
2. in deterministic mode, wait for the background jobs the tick started
   (:meth:`~bt_envtool.services.ComputeExecutor.wait_pending`): simulated time stands still
   while the robot thinks, so the same seed gives the same run;
3. stop when the root succeeded (``reached_goal``) or failed (the outcome the tree wrote,
   e.g. ``infeasible_no_object``);
4. step the world by ``CONTROL_DT``; stop when the robot fell (the base, standing on its
   wheels in the physics, tilted over 10 degrees or sank 5 cm below the floor: ground
   truth used only to end and score the run) or the time limit passed.

An exception inside a behaviour ends the run with outcome ``error``, its message and the
behaviour's name; Ctrl-C ends it with ``error`` too (the reason starts with
``interrupted``); the report is written either way (atomically) and the base is stopped.
The CLI runs this in a child process that a parent watches
(:mod:`bt_envtool.app.supervise`), so that even a crash leaves a report. The tree comes
from :mod:`bt_envtool.app.tree_loading`; the report's
``ground_truth`` section from :mod:`bt_envtool.app.ground_truth`.
"""

from __future__ import annotations

import logging
import sys
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, TextIO

import numpy as np
import py_trees
from py_trees.behaviour import Behaviour
from py_trees.common import Access, Status

from bt_envtool.app.defaults import DEFAULT_TIME_LIMIT_S, DEFAULT_TREE
from bt_envtool.app.ground_truth import BaseMotionLog, ground_truth
from bt_envtool.app.report import RunRecorder, build_report, summary_text
from bt_envtool.app.report_files import check_output_dir, write_report
from bt_envtool.app.run_pictures import write_pictures
from bt_envtool.app.tree_loading import build_tree
from bt_envtool.app.video import RunVideo, VideoFormat
from bt_envtool.app.views import ProgressDisplay, TreeSnapshots, ViewStyle, leaf_description
from bt_envtool.behaviours import keys
from bt_envtool.faults import FaultSpec
from bt_envtool.geometry import Pose2D
from bt_envtool.robot_model import PR2_BASE, SensorNoise
from bt_envtool.scenario import Scenario
from bt_envtool.services import Services, create_services, normalise_seed

if TYPE_CHECKING:
    from bt_envtool.app.recording import RunRecording

_log = logging.getLogger(__name__)


@dataclass(frozen=True)
class RunOptions:
    """How to run an episode.

    Attributes:
        tree: ``MODULE:FUNCTION`` returning the root behaviour.
        seed: overrides the scenario's seed.
        out_dir: where report.json, the pictures, ``tree.log`` (every tree snapshot, as the
            live view prints them) and the video go (None: nowhere).
        view: live tree snapshots on ``stdout`` (``none``: off).
        progress: the progress line on ``stderr``.
        video: ``mp4`` (run.mp4) or ``gif`` (run.gif): the third-person view and the head
            camera side by side every 0.5 s of simulated time (:mod:`bt_envtool.app.video`);
            None: no video.
        record: write a Rerun recording (.rrd) here (:mod:`bt_envtool.app.recording`).
        record_every: log every n-th head camera frame's images into the recording.
        time_limit_s: simulated time [s] after which the run ends with ``timeout``.
        deterministic: wait for background compute after every tick (see the module docstring).
        pictures: write detection.png, plan.png, run.png, candidates.png.
        tree_params: keyword arguments for the tree function.
        stop_when: called after every tick with the episode (its ``world``, ``robot``,
            ``services``, ``root``); a returned sentence ends the run with outcome
            ``stopped`` (for tests and benchmarks that watch one part of a run).
        sensor_noise: the head camera's depth noise, the world's property
            (``kinect``: a Kinect v1's; ``none``: exact).
        faults: injected by the world besides the scenario's own ``faults:`` (unannounced).
    """

    tree: str = DEFAULT_TREE
    seed: int | None = None
    out_dir: Path | None = Path("out")
    view: ViewStyle = "unicode"
    progress: bool = True
    video: VideoFormat | None = None
    record: Path | None = None
    record_every: int = 1
    time_limit_s: float = DEFAULT_TIME_LIMIT_S
    deterministic: bool = True
    pictures: bool = True
    tree_params: dict[str, Any] = field(default_factory=dict)
    stop_when: Callable[[Any], str | None] | None = None
    sensor_noise: SensorNoise = "kinect"
    faults: tuple[FaultSpec, ...] = ()


@dataclass
class RunResult:
    """What an episode came to."""

    outcome: str
    reason: str
    sim_time_s: float
    wall_time_s: float
    report: dict[str, Any]
    report_path: Path | None
    recorder: RunRecorder
    final_pose: Pose2D


def behaviour_in_traceback(exc: BaseException) -> Behaviour | None:
    """The innermost py_trees behaviour whose method was running when ``exc`` was raised."""
    found: Behaviour | None = None
    for frame, _ in traceback.walk_tb(exc.__traceback__):
        candidate = frame.f_locals.get("self")
        if isinstance(candidate, Behaviour):
            found = candidate
    return found


def _describe_exception(exc: BaseException, tree: py_trees.trees.BehaviourTree | None, doing: str) -> str:
    culprit = behaviour_in_traceback(exc) or (tree.root.tip() if tree is not None else None)
    where = f" in behaviour {culprit.name!r} ({type(culprit).__name__})" if culprit is not None else ""
    return f"{type(exc).__name__}{where} while {doing}: {exc}"


class _Episode:
    """One run's state; :meth:`run` is the loop of the module docstring."""

    def __init__(self, scenario: Scenario, options: RunOptions, stdout: TextIO, stderr: TextIO) -> None:
        from sim_sapien.robot import SapienRobot  # the simulator only where a run needs it
        from sim_sapien.world import SapienWorld, WorldConfig

        self.scenario, self.options = scenario, options
        if options.out_dir is not None:
            check_output_dir(options.out_dir)  # one sentence now, not a traceback at the end
        py_trees.blackboard.Blackboard.clear()  # a fresh blackboard per episode
        self.root = build_tree(options.tree, options.tree_params)  # bad input fails before the world is built
        self.seed = normalise_seed(scenario.seed if options.seed is None else options.seed)
        t0 = time.perf_counter()
        faults = (*scenario.faults, *options.faults)
        self.world = SapienWorld(scenario, WorldConfig(sensor_noise=options.sensor_noise), self.seed, faults)
        self.robot = SapienRobot(self.world)
        # The first render of a process compiles shaders (seconds): do it before the clock
        # starts. Rendering changes nothing in the physics, so the run stays the same.
        self.robot.capture_head()
        if options.video:
            self.world.render_third_person()
        self.setup_s = time.perf_counter() - t0
        self.wall0 = time.perf_counter()
        self.services: Services = create_services(scenario.map, self.seed, options.deterministic)
        self.tree = py_trees.trees.BehaviourTree(self.root)
        self.recorder = RunRecorder()
        self._open_outputs()
        self.motion = BaseMotionLog()
        self.snapshots = TreeSnapshots(stdout, options.view, lambda: self.robot.time, self.tree_log)
        self.progress = ProgressDisplay(stderr, enabled=options.progress)
        self.ticks = 0
        self.video_file: str | None = None
        half = 0.5 * min(PR2_BASE.body_length, PR2_BASE.body_width) - 0.06
        grid = np.linspace(-half, half, 12)
        self._body_samples = [(x, y) for x in grid for y in grid]

    def _open_outputs(self) -> None:
        """``OUT/tree.log``, the video and the recording, each when asked for."""
        out, opts = self.options.out_dir, self.options
        self.tree_log: TextIO | None = None
        if out is not None:
            out.mkdir(parents=True, exist_ok=True)
            self.tree_log = (out / "tree.log").open("w", encoding="utf-8")
        self.video = RunVideo(out, opts.video) if opts.video is not None and out is not None else None
        self.recording: RunRecording | None = None
        if opts.record is not None:
            from bt_envtool.app.recording import RunRecording  # rerun loads in seconds: only when recording
            from sim_sapien.pr2_description import prepared_urdf_text

            costmap, urdf = self.services.costmap, prepared_urdf_text()
            self.recording = RunRecording(
                opts.record, costmap, opts.record_every, self.world.pr2.link_poses, urdf, self.scenario.name
            )

    def _close_outputs(self, outcome: str, reason: str) -> None:
        if self.tree_log is not None:
            self.tree_log.close()
        if self.video is not None:
            self.video_file = self.video.close()
        if self.recording is not None:
            self.recording.close(self.robot.time, outcome, reason)

    def _write_task(self) -> None:
        client = py_trees.blackboard.Client(name="runner")
        for key in (keys.GOAL, keys.GOAL_TOLERANCE):
            client.register_key(key=key, access=Access.WRITE)
        goal = self.scenario.goal
        client.set(keys.GOAL, (float(goal.position[0]), float(goal.position[1])))
        client.set(keys.GOAL_TOLERANCE, float(goal.tolerance))
        self._reader = py_trees.blackboard.Client(name="runner_outcome")
        for key in (keys.OUTCOME, keys.REASON):
            self._reader.register_key(key=key, access=Access.READ)

    def _tree_outcome(self) -> tuple[str, str]:
        def get(key: str) -> Any:
            return self._reader.get(key) if self._reader.exists(key) else None

        outcome, reason = get(keys.OUTCOME), get(keys.REASON)
        if outcome is None:
            return "error", f"the tree failed without giving an outcome (tip: {leaf_description(self.root)})"
        return str(outcome), str(reason or "")

    def run(self) -> tuple[str, str]:
        self._write_task()
        try:
            self.tree.setup(robot=self.robot, services=self.services)
        except Exception as exc:
            _log.debug("tree setup failed", exc_info=True)
            return "error", _describe_exception(exc, self.tree, "setting the tree up")
        self.tree.add_visitor(self.snapshots.visitor)
        self.tree.add_post_tick_handler(self.snapshots)
        self.recorder.attach(self.tree)
        if self.recording is not None:
            self.recording.attach()
        ended = ("error", "the run ended by an exception")
        self.motion.record(self.world, self.robot.time)
        try:
            ended = self._loop()
        except KeyboardInterrupt as exc:  # Ctrl-C, or supervise.Interrupted (SIGTERM / SIGINT)
            how = getattr(exc, "signal_name", "Ctrl-C")
            ended = ("error", f"interrupted ({how}) at t = {self.robot.time:.1f} s")
        finally:
            self._stop()
            self._close_outputs(*ended)
        return ended

    def _loop(self) -> tuple[str, str]:
        executor = self.services.executor
        while True:
            try:
                self.tree.tick()
            except Exception as exc:
                _log.debug("exception during a tick", exc_info=True)
                return "error", _describe_exception(exc, self.tree, f"ticking at t = {self.robot.time:.2f} s")
            self.ticks += 1
            if executor.deterministic:
                executor.wait_pending()
            self.recorder.after_tick(self.robot.time)
            if self.recording is not None:
                self.recording.after_tick(self.robot.time, self.root, self.services.timings)
            self._show()
            if self.options.stop_when is not None:
                why = self.options.stop_when(self)
                if why:
                    return "stopped", why
            status = self.root.status
            if status == Status.SUCCESS:
                return "reached_goal", "the tree reached the goal"
            if status == Status.FAILURE:
                return self._tree_outcome()
            self.robot.step(self.services.control_dt)
            self._record_video()
            fall = self.motion.record(self.world, self.robot.time)
            if fall is not None:
                return "fell", f"{fall} at t = {self.robot.time:.2f} s"
            hit = self._base_in_static_map()
            if hit is not None:
                return "error", (
                    f"the base drove into the static map at ({hit[0]:.2f}, {hit[1]:.2f}) "
                    f"at t = {self.robot.time:.2f} s (tip: {leaf_description(self.root)})"
                )
            if self.robot.time >= self.options.time_limit_s - 1e-9:
                return "timeout", f"the simulated time limit of {self.options.time_limit_s:.0f} s was reached"

    def _base_in_static_map(self) -> tuple[float, float] | None:
        """A point of the base body (shrunk by 6 cm: more than a map cell) that lies in a
        static map cell, or None. The base is driven stiffly enough to push through walls,
        so a behaviour that drives without looking must end the run, not tunnel on."""
        pose = self.world.pr2.base_pose()
        xy = pose.to_world(self._body_samples)  # all samples at once: the same arithmetic as one by one
        rows, cols, ok = self.services.costmap.grid.points_to_cells(xy)
        inside = np.zeros(len(xy), dtype=bool)
        inside[ok] = self.services.costmap.static[rows[ok], cols[ok]]
        if not inside.any():
            return None
        first = xy[int(np.argmax(inside))]
        return float(first[0]), float(first[1])

    def _show(self) -> None:
        wall = time.perf_counter() - self.wall0
        self.progress.update(self.robot.time, wall, self.robot.base_pose(), leaf_description(self.root))

    def _record_video(self) -> None:
        if self.video is not None and self.video.due(self.robot.time):
            frame = self.recorder.get(keys.FRAME)  # the latest head frame the robot captured
            head = None if frame is None else frame.rgb
            self.video.add(self.robot.time, self.world.render_third_person(), head, leaf_description(self.root))

    def _stop(self) -> None:
        self.robot.set_base_velocity(0.0, 0.0, 0.0)
        try:
            self.tree.interrupt()
        except Exception:  # a broken behaviour's terminate() must not hide the real outcome
            _log.warning("stopping the tree raised", exc_info=True)
        self.robot.set_base_velocity(0.0, 0.0, 0.0)
        self.services.shutdown()
        wall = time.perf_counter() - self.wall0
        self.progress.update(self.robot.time, wall, self.robot.base_pose(), leaf_description(self.root), force=True)
        self.progress.close()


def run_episode(
    scenario: Scenario, options: RunOptions | None = None, stdout: TextIO | None = None, stderr: TextIO | None = None
) -> RunResult:
    """Run one episode and write its report and pictures (when ``options.out_dir`` is set)."""
    options = options or RunOptions()
    out_stream = stdout or sys.stdout
    episode = _Episode(scenario, options, out_stream, stderr or sys.stderr)
    outcome, reason = episode.run()
    wall = time.perf_counter() - episode.wall0
    sim = episode.robot.time
    pictures: dict[str, str] = {}
    goal = (float(scenario.goal.position[0]), float(scenario.goal.position[1]))
    if options.out_dir is not None and options.pictures:
        used = episode.recorder.get(keys.OBJECT_USED)
        try:
            pictures = write_pictures(
                options.out_dir, episode.recorder, episode.services.costmap, goal, used, scenario.name, sim
            )
        except Exception:
            _log.warning("writing the pictures failed", exc_info=True)
    if episode.video_file is not None:
        pictures["video"] = episode.video_file
    report = build_report(
        outcome=outcome,
        reason=reason,
        scenario=scenario.name,
        scenario_file=scenario.source,
        seed=episode.seed,
        sim_time_s=sim,
        wall_time_s=wall,
        setup_s=episode.setup_s,
        ticks=episode.ticks,
        frames=int(episode.recorder.get(keys.FRAME_SEQ, 0)),
        deterministic=options.deterministic,
        recorder=episode.recorder,
        timings=episode.services.timings.summary(),
        ground_truth=ground_truth(episode.world, scenario, episode.recorder, episode.motion),
        pictures=pictures,
        sensor_noise=options.sensor_noise,
        faults=episode.world.faults.records(),
    )
    report_path = None
    if options.out_dir is not None:
        report_path = options.out_dir / "report.json"
        write_report(report_path, report)
    out_stream.write(summary_text(report, report_path))
    out_stream.flush()
    return RunResult(outcome, reason, sim, wall, report, report_path, episode.recorder, episode.robot.base_pose())
