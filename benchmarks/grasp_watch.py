"""What ``benchmarks/manipulation.py`` watches in one episode, and where a failure came from.

:class:`TrialWatch` is the episode's ``stop_when``: after every tick it reads the tree's
behaviours, the blackboard and the simulator's ground truth (scoring only, never fed
back) and keeps, per grasp attempt:

* the estimate the grasp was planned from against the board's true pose and size (centre
  along / across the board's axis, yaw, length, width) [m, deg];
* the dock: the base pose after docking against the stance it was sent to [m, deg];
* the move-in: how far the board moved from the grasp's planning to the fingers closing
  (pushed by an arm) [m, deg]; where each hand's tool frame is, in the board's frame, when
  the fingers start closing and once they have closed: how far beyond the near edge and
  inside the side edge [m], and whether its pads touch the board (ground truth contacts);
* the hold: the pads' slip on the board from closing to the end of the lift [mm] and the
  board's pitch when lifted and, at most, during the carry [deg];
* every error the tree wrote, with the behaviour's phase.

:func:`failure_cause` turns one trial into a cause: ``estimate``, ``dock``, ``move_in``,
``hold_lift``, ``hold_carry``, ``drop``, ``verify`` or ``other`` for a failed attempt;
``no_stance`` (neither end could be docked at) or ``no grasp`` when none was made; with
the numbers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import py_trees

from bt_envtool.behaviours import keys

BOARD = "board_a"
ARMS = ("l", "r")


def find(root: Any, name: str) -> Any:
    return next(node for node in root.iterate() if node.name == name)


def _bb(key: str) -> Any:
    bb = py_trees.blackboard.Blackboard
    return bb.get(key) if bb.exists(key) else None


@dataclass
class Attempt:
    """One grasp attempt as the ground truth saw it (see the module docstring)."""

    estimate_error: dict[str, float] | None = None
    dock_error: dict[str, float] | None = None
    hands: dict[str, dict[str, float]] = field(default_factory=dict)
    closed_rel: dict[str, np.ndarray] = field(default_factory=dict)
    board_at_plan: np.ndarray | None = None
    board_moved: dict[str, float] | None = None
    slip_mm: float | None = None
    lift_pitch_deg: float | None = None
    error: str | None = None


class TrialWatch:
    """Watches one episode (``RunOptions.stop_when``) and keeps what the benchmark measures."""

    def __init__(self, time_limit_s: float = 400.0) -> None:
        self.time_limit_s = time_limit_s
        self.grasped = False
        self.placed: bool | None = None
        self.grasp_plan_s: float | None = None
        self.attempts: list[Attempt] = []
        self.errors: list[str] = []
        self.carry_pitch_deg = 0.0
        self.carry_slip_mm = 0.0
        self._last_error: Any = None
        self._phase = ""
        self._docked_seen = False
        self._verified_rel: dict[str, np.ndarray] = {}

    # --- ground truth ----------------------------------------------------------------------
    @staticmethod
    def board(episode: Any) -> np.ndarray:
        return np.asarray(episode.world.object_pose(BOARD))

    def _tool_on_board(self, episode: Any, arm: str) -> np.ndarray:
        """The tool frame's origin in the board's frame [m]."""
        hand = episode.world.pr2.links[f"{arm}_gripper_tool_frame"].entity_pose.to_transformation_matrix()
        return (np.linalg.inv(self.board(episode)) @ hand)[:3, 3]

    def _pads_touch_board(self, episode: Any, arm: str) -> bool:
        pads = {episode.world.pr2.links[f"{arm}_gripper_{f}_finger_tip_link"].entity for f in ("l", "r")}
        board = episode.world.objects[BOARD]
        for contact in episode.world.scene.get_contacts():
            a, b = contact.bodies[0].entity, contact.bodies[1].entity
            touching = (a in pads and b is board) or (b in pads and a is board)
            if touching and any(np.linalg.norm(p.impulse) > 1e-6 for p in contact.points):
                return True
        return False

    def _pitch_deg(self, episode: Any) -> float:
        """The board's tilt from horizontal [deg] (its top face's normal against z)."""
        normal = self.board(episode)[:3, 2]
        return float(math.degrees(math.acos(min(1.0, abs(normal[2])))))

    def _size(self, episode: Any) -> tuple[float, float, bool]:
        """The board's length and width [m], and whether its length runs along its own y."""
        obj = next(o for o in episode.scenario.unknown.objects if o.name == BOARD)
        sx, sy = float(obj.size[0]), float(obj.size[1])
        return max(sx, sy), min(sx, sy), sy > sx

    # --- the attempt's records -----------------------------------------------------------
    def _record_estimate(self, episode: Any, attempt: Attempt) -> None:
        target = _bb(keys.TARGET)
        wanted = _bb(keys.TARGET_CANDIDATE_ID)
        for c in _bb(keys.CANDIDATES) or []:
            if c.candidate_id == wanted:
                target = c
        if target is None:
            return
        pose = self.board(episode)
        length, width, swap = self._size(episode)
        yaw = math.atan2(pose[1, 0], pose[0, 0]) + (math.pi / 2 if swap else 0.0)
        d = np.asarray(target.center_xy) - pose[:2, 3]
        u = np.array([math.cos(yaw), math.sin(yaw)])
        v = np.array([-u[1], u[0]])
        dyaw = (target.yaw - yaw + math.pi / 2) % math.pi - math.pi / 2
        attempt.estimate_error = {
            "along": float(d @ u),
            "across": float(d @ v),
            "yaw_deg": math.degrees(dyaw),
            "length": float(target.length - length),
            "width": float(target.width - width),
        }

    def _record_dock(self, episode: Any, attempt: Attempt) -> None:
        stance = _bb(keys.STANCE)
        if stance is None:
            return
        pose = episode.robot.base_pose()
        b = stance.base_pose
        d = np.array([pose.x - b.x, pose.y - b.y])
        u = np.array([math.cos(b.yaw), math.sin(b.yaw)])
        attempt.dock_error = {
            "ahead": float(d @ u),
            "left": float(d @ np.array([-u[1], u[0]])),
            "yaw_deg": math.degrees((pose.yaw - b.yaw + math.pi) % (2 * math.pi) - math.pi),
        }

    def _record_close(self, episode: Any, attempt: Attempt) -> None:
        length, width, swap = self._size(episode)
        if attempt.board_at_plan is not None:
            now = self.board(episode)
            turn = math.atan2(now[1, 0], now[0, 0]) - math.atan2(
                attempt.board_at_plan[1, 0], attempt.board_at_plan[0, 0]
            )
            attempt.board_moved = {
                "shift": float(np.linalg.norm(now[:3, 3] - attempt.board_at_plan[:3, 3])),
                "turn_deg": math.degrees((turn + math.pi) % (2 * math.pi) - math.pi),
            }
        for arm in ARMS:
            rel = self._tool_on_board(episode, arm)
            attempt.closed_rel[arm] = rel
            if swap:
                rel = rel[[1, 0, 2]]
            # Near edge: the end of the board nearer the base; side edge: the hand's side.
            along = length / 2 - abs(rel[0])
            inset = width / 2 - abs(rel[1])
            attempt.hands[arm] = {
                "beyond_near_edge": float(along),
                "inside_side_edge": float(inset),
                "height": float(rel[2]),
                "touch": float(self._pads_touch_board(episode, arm)),
            }

    def _record_lift(self, episode: Any, attempt: Attempt) -> None:
        slips = [np.linalg.norm(self._tool_on_board(episode, a) - attempt.closed_rel[a]) for a in attempt.closed_rel]
        if slips:
            attempt.slip_mm = float(1000 * max(slips))
        attempt.lift_pitch_deg = self._pitch_deg(episode)
        self._verified_rel = {a: self._tool_on_board(episode, a) for a in ARMS}

    # --- the watch -------------------------------------------------------------------------
    def __call__(self, episode: Any) -> str | None:
        names = ("GraspObject", "VerifyGrasp", "VerifyPlacement", "CarryToCrossing")
        grasp, verify, placement, carry = (find(episode.root, n) for n in names)
        phase = grasp.feedback_message if grasp.status.name == "RUNNING" else ""
        if phase == "planning" and self._phase != "planning":
            self.attempts.append(Attempt(board_at_plan=self.board(episode)))
            self._record_estimate(episode, self.attempts[-1])
            self._record_dock(episode, self.attempts[-1])
        # Where the hands stopped: when the fingers start closing (kept if the grip is then
        # refused), and again once they have closed (what the slip is measured from).
        if phase in ("closing", "checking the grip") and self._phase != phase and self.attempts:
            self._record_close(episode, self.attempts[-1])
        self._phase = phase
        if verify.status.name == "SUCCESS" and not self.grasped:
            self.grasped = True
            if self.attempts and self.attempts[-1].closed_rel:
                self._record_lift(episode, self.attempts[-1])
        if carry.status.name == "RUNNING" and self._verified_rel:
            self.carry_pitch_deg = max(self.carry_pitch_deg, self._pitch_deg(episode))
            slip = max(np.linalg.norm(self._tool_on_board(episode, a) - r) for a, r in self._verified_rel.items())
            self.carry_slip_mm = max(self.carry_slip_mm, float(1000 * slip))
        error = _bb(keys.ERROR)
        if error is not None and error is not self._last_error:
            self._last_error = error
            text = f"{error.code}: {error.message}"
            self.errors.append(text)
            if self.attempts and self.attempts[-1].error is None and not self.grasped:
                self.attempts[-1].error = text
        timings = episode.services.timings.summary()
        if "grasp_planning" in timings and self.grasp_plan_s is None:
            self.grasp_plan_s = timings["grasp_planning"].median_s
        if placement.status.name in ("SUCCESS", "FAILURE"):
            self.placed = placement.status.name == "SUCCESS"
            return f"placement checked: {'bridges' if self.placed else 'misplaced'}"
        if episode.robot.time > self.time_limit_s:
            return "trial time limit"
        return None


def failure_cause(watch: TrialWatch, placed: bool) -> str:
    """Where the first thing that went wrong in a trial came from (``ok`` when nothing did)."""
    for attempt in watch.attempts:
        if attempt.error is None:
            continue
        return f"{_classify(attempt)}: {attempt.error[:140]}"
    if not watch.grasped:
        stance = next((e for e in watch.errors if "both ends blocked" in e), None)
        if stance is not None:
            return f"no_stance: {stance[:140]}"
        return f"no grasp: {watch.errors[-1][:140] if watch.errors else 'no attempt'}"
    if not placed:
        last = watch.errors[-1][:140] if watch.errors else "no error recorded"
        return f"{'hold_carry' if 'slip' in last else 'drop'}: {last}"
    return "ok"


# An estimate or a dock off by more than these [m, deg] is named as the cause of a failed attempt.
ESTIMATE_OFF_M, ESTIMATE_OFF_DEG = 0.05, 5.0
DOCK_OFF_M, DOCK_OFF_DEG = 0.04, 4.0


def _classify(attempt: Attempt) -> str:
    est, dock = attempt.estimate_error or {}, attempt.dock_error or {}
    if any(abs(v) > (ESTIMATE_OFF_DEG if k.endswith("deg") else ESTIMATE_OFF_M) for k, v in est.items()):
        return "estimate"
    if any(abs(v) > (DOCK_OFF_DEG if k.endswith("deg") else DOCK_OFF_M) for k, v in dock.items()):
        return "dock"
    e = attempt.error or ""
    if "closed on nothing" in e or "feels no contact" in e:
        return "move_in"
    if "slipped" in e or "pitched" in e or "slid" in e:
        return "hold_lift"
    if "not docked" in e:
        return "dock"
    if "camera does not see" in e:
        return "verify"
    return "other"
