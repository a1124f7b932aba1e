"""What a run leaves behind: a recorder fed after every tick (from the blackboard, as a
post-tick observer: it changes nothing), the run report (``report.json``) and a short
summary for a person.

Everything in the report comes from what the robot knew, except the ``ground_truth``
section, which the runner fills from the simulator to score the run. The ``candidates``
and ``attempts`` sections (what the robot decided, and why) are collected by
:mod:`~bt_envtool.app.decisions`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import py_trees
from py_trees.behaviour import Behaviour
from py_trees.common import Access
from py_trees.visitors import SnapshotVisitor

from bt_envtool.app.candidate_verdicts import VerdictSnapshot, judge_candidates
from bt_envtool.app.decisions import AttemptLog, CandidateLog, rejected_lines
from bt_envtool.behaviours import keys
from bt_envtool.geometry import Pose2D, polygon_area
from bt_envtool.robot import CameraFrame
from bt_envtool.services import TimingSummary
from bt_envtool.skills.map.costmap import LayeredCostmap
from bt_envtool.skills.navigation.relaxed_planner import RelaxedPath
from bt_envtool.skills.perception.observations import Candidate
from bt_envtool.skills.perception.obstruction_tracking import TrackedObstruction

# The published system's run times (paper V-A) [s], beside ours in the report.
PAPER_TIMINGS_S: dict[str, float] = {
    "obstruction_detection": 0.074,
    "relaxed_planning_open": 1.7,
    "relaxed_planning_blocked": 14.6,
    "candidate_evaluation": 2.72,
    "grasp_planning": 1.3,
}
TIMING_UNITS = {
    "obstruction_detection": "per frame",
    "relaxed_planning_open": "per call, a sound path exists",
    "relaxed_planning_blocked": "per call, every path crosses an obstruction",
    "candidate_evaluation": "per view (segmentation + measurement)",
    "grasp_planning": "per grasp",
}
OUTCOMES = ("reached_goal", keys.INFEASIBLE_NO_OBJECT, keys.UNREACHABLE_GOAL, "fell", "timeout", "error")
# Only when the caller's RunOptions.stop_when ended the run (tests, benchmarks).
STOPPED = "stopped"

_RECORDED_KEYS = (
    keys.BASE_POSE,
    keys.FRAME,
    keys.FRAME_SEQ,
    keys.OBSTRUCTIONS,
    keys.CANDIDATES,
    keys.CANDIDATES_VERSION,
    keys.PLAN,
    keys.PLAN_VERSION,
    keys.COSTMAP,
    keys.TARGET,
    keys.QUERY,
    keys.EXCLUDED_CANDIDATES,
    keys.OBJECT_USED,
    keys.OUTCOME,
    keys.REASON,
    keys.ERROR,
    keys.TICK,
    keys.ATTEMPT_TICK,
    keys.OBSTRUCTION_ID,
    keys.TARGET_CANDIDATE_ID,
    keys.CANDIDATE_VERDICTS,
    keys.PLACEMENTS,
    *keys.COUNTERS,
)


@dataclass
class PlanSnapshot:
    """A plan with the costmap it was made on (copied)."""

    stamp: float
    plan: RelaxedPath
    costmap: LayeredCostmap


@dataclass
class DetectionSnapshot:
    """The frame in which an obstruction was first reported, and its polygon."""

    stamp: float
    frame: CameraFrame
    obstruction: TrackedObstruction


@dataclass
class RunRecorder:
    """Collects, after every tick, what the report and the pictures need."""

    trajectory: list[tuple[float, float, float, float]] = field(default_factory=list)  # t, x, y, yaw
    candidate_track: list[tuple[float, int, float, float]] = field(default_factory=list)  # t, id, x, y
    first_detection: DetectionSnapshot | None = None
    first_blocked_plan: PlanSnapshot | None = None
    last_plan: PlanSnapshot | None = None
    targets: dict[int, Candidate] = field(default_factory=dict)
    candidate_verdicts: VerdictSnapshot | None = None  # the decision's verdicts (candidates.png)
    candidate_costmap: LayeredCostmap | None = None  # the costmap then (copied)
    candidate_log: CandidateLog = field(default_factory=CandidateLog)
    attempt_log: AttemptLog = field(default_factory=AttemptLog)
    visitor: SnapshotVisitor = field(default_factory=SnapshotVisitor)
    _client: py_trees.blackboard.Client | None = None
    _verdict_inputs: tuple[object, ...] = ()
    _plan_version: int = -1
    _candidates_version: int = -1
    _behaviours: dict[Any, Behaviour] = field(default_factory=dict)

    def attach(self, tree: py_trees.trees.BehaviourTree | None = None) -> None:
        """Register the blackboard keys read after every tick; with ``tree``, also watch
        which behaviours each tick reaches (a snapshot visitor, for the attempts' steps)."""
        self._client = py_trees.blackboard.Client(name="RunRecorder")
        for key in _RECORDED_KEYS:
            self._client.register_key(key=key, access=Access.READ)
        if tree is not None:
            tree.add_visitor(self.visitor)
            self._behaviours = {b.id: b for b in tree.root.iterate()}
            self.attempt_log.watch(tree.root)

    def get(self, key: str, default: Any = None) -> Any:
        assert self._client is not None, "attach() first"
        return self._client.get(key) if self._client.exists(key) else default

    def after_tick(self, stamp: float) -> None:
        pose: Pose2D | None = self.get(keys.BASE_POSE)
        if pose is not None:
            self.trajectory.append((stamp, pose.x, pose.y, pose.yaw))
        reported: list[TrackedObstruction] = list(self.get(keys.OBSTRUCTIONS, []))
        if self.first_detection is None and reported and self.get(keys.FRAME) is not None:
            self.first_detection = DetectionSnapshot(stamp, self.get(keys.FRAME), reported[0])
        version = int(self.get(keys.CANDIDATES_VERSION, -1))
        if version != self._candidates_version:
            self._candidates_version = version
            for c in self.get(keys.CANDIDATES, []):
                self.candidate_track.append((stamp, c.candidate_id, c.center_xy[0], c.center_xy[1]))
            self.candidate_log.update(stamp, list(self.get(keys.CANDIDATES, [])), pose)
        target: Candidate | None = self.get(keys.TARGET)
        if target is not None:
            self.targets.setdefault(target.candidate_id, target)
        visited = [(self._behaviours[i], s) for i, s in self.visitor.visited.items() if i in self._behaviours]
        self.attempt_log.update(stamp, self.get, visited)
        plan_version = int(self.get(keys.PLAN_VERSION, -1))
        plan: RelaxedPath | None = self.get(keys.PLAN)
        if plan is not None and plan_version != self._plan_version:
            self._plan_version = plan_version
            snapshot = PlanSnapshot(stamp, plan, self.get(keys.COSTMAP).copy())
            self.last_plan = snapshot
            if not plan.is_sound and self.first_blocked_plan is None:
                self.first_blocked_plan = snapshot
        self._judge_candidates(stamp, version, target)

    def _judge_candidates(self, stamp: float, version: int, target: Candidate | None) -> None:
        """Keep the candidates' verdicts when what they depend on changed: the latest ones
        that show the chosen target (the decision), else the latest judged against a
        query, else the latest."""
        query = self.get(keys.QUERY)
        excluded = frozenset(self.get(keys.EXCLUDED_CANDIDATES, frozenset()))
        target_id = None if target is None else target.candidate_id
        inputs = (version, id(query), target_id, excluded)
        if inputs == self._verdict_inputs:
            return
        self._verdict_inputs = inputs
        pose: Pose2D | None = self.get(keys.BASE_POSE)
        verdicts = judge_candidates(
            list(self.get(keys.CANDIDATES, [])), query, target_id, excluded, None if pose is None else (pose.x, pose.y)
        )
        snapshot = VerdictSnapshot(stamp, verdicts, query)
        if self.candidate_verdicts is None or _verdict_rank(snapshot) >= _verdict_rank(self.candidate_verdicts):
            self.candidate_verdicts = snapshot
            costmap: LayeredCostmap | None = self.get(keys.COSTMAP)
            self.candidate_costmap = None if costmap is None else costmap.copy()

    def trajectory_pose_at(self, stamp: float) -> Pose2D | None:
        """The base pose (odometry) recorded last at or before ``stamp``."""
        before = [row for row in self.trajectory if row[0] <= stamp + 1e-9]
        if not before:
            return None
        _, x, y, yaw = before[-1]
        return Pose2D(x, y, yaw)

    def counters(self) -> dict[str, int]:
        return {key.rsplit("/", 1)[1]: int(self.get(key, 0)) for key in keys.COUNTERS}


def _verdict_rank(snapshot: VerdictSnapshot) -> int:
    """2: shows the chosen target; 1: judged against a query; 0: not judged."""
    if any(v.verdict == "target" for v in snapshot.verdicts):
        return 2
    return 1 if snapshot.query is not None else 0


def _round(value: float, digits: int = 4) -> float:
    return float(round(value, digits))


def timings_section(summary: dict[str, TimingSummary]) -> dict[str, dict[str, Any]]:
    """Per subsystem: count, median and max [s], and the paper's figure where it has one."""
    out: dict[str, dict[str, Any]] = {}
    for name in (*PAPER_TIMINGS_S, *sorted(set(summary) - set(PAPER_TIMINGS_S))):
        s = summary.get(name)
        entry: dict[str, Any] = {"count": 0 if s is None else s.count}
        if s is not None:
            entry.update(median_s=_round(s.median_s, 5), max_s=_round(s.max_s, 5), total_s=_round(s.total_s, 3))
        if name in PAPER_TIMINGS_S:
            entry["paper_s"] = PAPER_TIMINGS_S[name]
            entry["unit"] = TIMING_UNITS[name]
        out[name] = entry
    return out


def obstructions_section(reported: list[TrackedObstruction]) -> list[dict[str, Any]]:
    return [
        {
            "id": t.report_id,
            "kind": t.kind,
            "polygon": [[_round(x, 3), _round(y, 3)] for x, y in np.asarray(t.polygon).tolist()],
            "area_m2": _round(abs(polygon_area(t.polygon)), 3),
        }
        for t in reported
    ]


def failure_section(outcome: str, recorder: RunRecorder) -> dict[str, str] | None:
    """The failing behaviour and its error code, when the tree ended the run with a coded
    failure (the :class:`~bt_envtool.behaviours.keys.TaskError` that DeclareInfeasible
    turned into the outcome); None otherwise (the goal reached, or an outcome the runner
    decided: an exception, a fall, the time limit; the ``reason`` says which)."""
    if outcome in ("reached_goal", STOPPED) or recorder.get(keys.OUTCOME) != outcome:
        return None
    error = keys.relevant_error(
        recorder.get(keys.ERROR), int(recorder.get(keys.TICK, 0)), recorder.get(keys.ATTEMPT_TICK)
    )
    return None if error is None else {"behaviour": error.source, "code": error.code}


def object_section(candidate: Candidate | None) -> dict[str, Any] | None:
    if candidate is None:
        return None
    return {
        "candidate_id": candidate.candidate_id,
        "length_m": _round(candidate.length, 3),
        "width_m": _round(candidate.width, 3),
        "thickness_m": _round(candidate.thickness, 3),
        "first_seen_at": [_round(candidate.center_xy[0], 3), _round(candidate.center_xy[1], 3)],
    }


def build_report(
    *,
    outcome: str,
    reason: str,
    scenario: str,
    scenario_file: str,
    seed: int,
    sim_time_s: float,
    wall_time_s: float,
    setup_s: float,
    ticks: int,
    frames: int,
    deterministic: bool,
    recorder: RunRecorder,
    timings: dict[str, TimingSummary],
    ground_truth: dict[str, Any],
    pictures: dict[str, str],
    sensor_noise: str = "kinect",
    faults: list[dict[str, Any]] | None = None,
) -> dict[str, Any]:
    """The run report (``report.json``): see the README's "Run report" section.
    ``faults``: per fault requested, whether and when the world injected it."""
    if outcome not in (*OUTCOMES, STOPPED):
        raise ValueError(f"unknown outcome {outcome!r}")
    used_id = recorder.get(keys.OBJECT_USED)
    used = recorder.targets.get(int(used_id)) if used_id is not None else None
    reported: list[TrackedObstruction] = list(recorder.get(keys.OBSTRUCTIONS, []))
    kinds: dict[int, str] = {int(t.report_id): str(t.kind) for t in reported if t.report_id is not None}
    placements: tuple[keys.Placement, ...] = tuple(recorder.get(keys.PLACEMENTS, ()))
    verdicts: dict[int, keys.Verdict] = dict(recorder.get(keys.CANDIDATE_VERDICTS, {}))
    counts = recorder.counters()
    counts["frames"] = frames
    counts["ticks"] = ticks
    return {
        "outcome": outcome,
        "reason": reason,
        "failure": failure_section(outcome, recorder),
        "scenario": scenario,
        "scenario_file": scenario_file,
        "seed": seed,
        "deterministic": deterministic,
        "sensor_noise": sensor_noise,
        "faults": list(faults or []),
        "sim_time_s": _round(sim_time_s, 3),
        "wall_time_s": _round(wall_time_s, 3),
        "setup_s": _round(setup_s, 3),
        "rtf": _round(sim_time_s / wall_time_s, 3) if wall_time_s > 0 else None,
        "camera_hz": _round(frames / sim_time_s, 2) if sim_time_s > 0 else None,
        "timings": timings_section(timings),
        "counts": counts,
        "obstructions": obstructions_section(reported),
        "object_used": object_section(used),
        "objects_used": [
            {**(object_section(recorder.targets.get(int(p.candidate_id))) or {}), "obstruction_id": p.obstruction_id}
            for p in placements
            if p.candidate_id is not None
        ],
        "candidates": recorder.candidate_log.section(verdicts, placements, kinds),
        "attempts": recorder.attempt_log.section(kinds, sim_time_s, outcome),
        "pictures": pictures,
        "ground_truth": ground_truth,
    }


def crash_report(
    *,
    reason: str,
    scenario: str,
    scenario_file: str,
    seed: int,
    deterministic: bool,
    sensor_noise: str,
    progress: dict[str, Any],
) -> dict[str, Any]:
    """The report of a run whose episode process died or was stopped before writing its
    own (outcome ``error``): the same fields as :func:`build_report`, filled from the last
    ``progress`` the episode sent (its simulated time, counts and faults; empty if none)."""
    sim = float(progress.get("sim_time_s", 0.0))
    wall = float(progress.get("wall_time_s", 0.0))
    counts = {key.rsplit("/", 1)[1]: 0 for key in keys.COUNTERS} | {"frames": 0, "ticks": 0}
    counts.update(progress.get("counts", {}))
    return {
        "outcome": "error",
        "reason": reason,
        "scenario": scenario,
        "scenario_file": scenario_file,
        "seed": seed,
        "deterministic": deterministic,
        "sensor_noise": sensor_noise,
        "faults": list(progress.get("faults", [])),
        "sim_time_s": _round(sim, 3),
        "wall_time_s": _round(wall, 3),
        "setup_s": _round(float(progress.get("setup_s", 0.0)), 3),
        "rtf": _round(sim / wall, 3) if wall > 0 else None,
        "camera_hz": _round(counts["frames"] / sim, 2) if sim > 0 else None,
        "timings": {},
        "counts": counts,
        "obstructions": [],
        "object_used": None,
        "pictures": {},
        "ground_truth": {},
    }


def summary_text(report: dict[str, Any], report_path: Path | None) -> str:
    """A few lines for a person: the outcome and why, times, what was found and used."""
    rtf = report["rtf"]
    lines = [
        f"{report['scenario']}: {report['outcome']}" + (f" ({report['reason']})" if report["reason"] else ""),
        f"  simulated {report['sim_time_s']:.1f} s in {report['wall_time_s']:.1f} s wall"
        + (f" (RTF {rtf:.2f})" if rtf is not None else "")
        + f", camera {report['camera_hz'] or 0:.1f} Hz",
    ]
    obstructions = report["obstructions"]
    if obstructions:
        found = ", ".join(f"{o['kind']} {o['id']} ({o['area_m2']:.2f} m^2)" for o in obstructions)
        lines.append(f"  obstructions found: {found}")
    else:
        lines.append("  obstructions found: none")
    counts = report["counts"]
    lines.append(
        f"  exploration poses {counts['exploration_poses']}, grasp attempts {counts['grasp_attempts']}, "
        f"slips {counts['slips']}, drops {counts['drops']}, regrasps {counts.get('regrasps', 0)}, "
        f"frames {counts['frames']}"
    )
    injected = [f"{f['fault']} at {f['at_s']:.1f} s" for f in report.get("faults", []) if f.get("injected")]
    if report.get("faults"):
        lines.append(f"  faults injected: {', '.join(injected) or 'none'} (of {len(report['faults'])} requested)")
    used = report.get("objects_used") or ([] if report["object_used"] is None else [report["object_used"]])
    lines.append(
        "  object used: none"
        if not used
        else "  object used: "
        + ", ".join(f"candidate {u['candidate_id']} ({u['length_m']:.2f} x {u['width_m']:.2f} m)" for u in used)
    )
    attempts = report.get("attempts", [])
    for a in attempts:
        ended = a["ended"]
        how = ended["result"] + (f" ({ended['code']}: {ended['message']})" if "code" in ended else "")
        obstruction = a["obstruction"]
        lines.append(
            f"  attempt {a['number']} at {obstruction['kind'] or 'obstruction'} {obstruction['id']}, "
            f"candidate(s) {a['objects'] or 'none'}: {how}"
        )
    rejected = rejected_lines(report.get("candidates", []))
    if rejected:
        lines.append("  rejected candidates:")
        lines.extend(rejected)
    gt = report["ground_truth"]
    if gt:
        lines.append(
            f"  ground truth: {gt['distance_to_goal_m']:.2f} m from the goal"
            + ("" if gt.get("supported", True) else ", NOT supported")
        )
    if report_path is not None:
        lines.append(f"  report: {report_path}")
    return "\n".join(lines) + "\n"
