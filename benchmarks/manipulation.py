"""Grasp and drop success in ``damaged_building``, with the board's start pose perturbed.

    python benchmarks/manipulation.py [--json PATH] [--trials N] [--seed S]

Each trial moves the board on its pedestal by up to +-3 cm and +-5 degrees (seeded), runs
the escape tree in SAPIEN until the placement was checked (or the attempt ended), and
records, from the behaviours and from the simulator's ground truth (scoring only):

* grasp planning time for both arms (IK, RRT-Connect, straight lines; paper: 1.3 s);
* grasp success: VerifyGrasp succeeded (the camera saw the board rise with the hands);
* drop success: VerifyPlacement succeeded (the camera saw it bridge the hole with the
  bearing margin on both sides) and the ground truth agrees it lies across the hole;
* slip at lift: how far the left gripper's pads moved on the board between closing the
  fingers and the end of the grasp [mm] (ground truth: the tool frame's origin expressed in
  the board's frame, before and after; the board's pitch in the grip is not slip).

Prints a table; ``--json`` writes {"trials", "grasp_plan_s_median", "grasp_success_rate",
"drop_success_rate", "slip_at_lift_mm_median"}.
"""

from __future__ import annotations

import argparse
import dataclasses
import io
import json
import math
import statistics
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bt_envtool.app.run import RunOptions, run_episode
from bt_envtool.scenario import Scenario
from bt_envtool.scenario_loader import load_scenario, resolve_scenario

BOARD = "board_a"


def perturbed(scenario: Scenario, rng: np.random.Generator) -> Scenario:
    """The scenario with the board moved by up to 3 cm and 5 degrees on its pedestal."""
    objects = []
    for obj in scenario.unknown.objects:
        if obj.name == BOARD:
            x, y, z, yaw = obj.pose
            dx, dy = rng.uniform(-0.03, 0.03, 2)
            dyaw = math.radians(rng.uniform(-5.0, 5.0))
            obj = dataclasses.replace(obj, pose=(x + dx, y + dy, z, yaw + dyaw))
        objects.append(obj)
    return dataclasses.replace(scenario, unknown=dataclasses.replace(scenario.unknown, objects=tuple(objects)))


def find(root: Any, name: str) -> Any:
    return next(node for node in root.iterate() if node.name == name)


class TrialWatch:
    """Watches one episode (``RunOptions.stop_when``) and keeps what the benchmark measures."""

    def __init__(self) -> None:
        self.grasped = False
        self.placed: bool | None = None
        self.closed_rel: np.ndarray | None = None
        self.slip_mm: float | None = None
        self.grasp_plan_s: float | None = None

    def _hand_on_board(self, episode: Any) -> np.ndarray:
        """The left tool frame's origin in the board's frame [m]."""
        hand = episode.world.pr2.links["l_gripper_tool_frame"].entity_pose.to_transformation_matrix()
        return (np.linalg.inv(episode.world.object_pose(BOARD)) @ hand)[:3, 3]

    def __call__(self, episode: Any) -> str | None:
        grasp, verify, placement = (find(episode.root, n) for n in ("GraspObject", "VerifyGrasp", "VerifyPlacement"))
        phase = grasp.feedback_message
        if phase == "checking the grip" and self.closed_rel is None:
            self.closed_rel = self._hand_on_board(episode)
        if verify.status.name == "SUCCESS" and not self.grasped:
            self.grasped = True
            if self.closed_rel is not None:
                self.slip_mm = float(1000 * np.linalg.norm(self._hand_on_board(episode) - self.closed_rel))
        timings = episode.services.timings.summary()
        if "grasp_planning" in timings and self.grasp_plan_s is None:
            self.grasp_plan_s = timings["grasp_planning"].median_s
        if placement.status.name in ("SUCCESS", "FAILURE"):
            self.placed = placement.status.name == "SUCCESS"
            return f"placement checked: {'bridges' if self.placed else 'misplaced'}"
        if episode.robot.time > 400.0:
            return "trial time limit"
        return None


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", type=Path)
    ap.add_argument("--trials", type=int, default=20)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    if args.trials < 1:
        print("benchmarks/manipulation.py: --trials must be at least 1", file=sys.stderr)
        return 2
    base = load_scenario(resolve_scenario("damaged_building"))
    rng = np.random.default_rng(args.seed)
    rows = []
    for trial in range(args.trials):
        scenario = perturbed(base, rng)
        watch = TrialWatch()
        t0 = time.perf_counter()
        result = run_episode(
            scenario,
            RunOptions(out_dir=None, view="none", progress=False, stop_when=watch),
            stdout=io.StringIO(),
            stderr=io.StringIO(),
        )
        truth = result.report["ground_truth"].get("object") or {}
        across = bool(truth.get("across_obstruction"))
        rows.append(
            {
                "grasped": watch.grasped,
                "placed": bool(watch.placed) and across,
                "plan_s": watch.grasp_plan_s,
                "slip_mm": watch.slip_mm,
                "attempts": result.report["counts"]["grasp_attempts"],
                "wall_s": time.perf_counter() - t0,
            }
        )
        r = rows[-1]
        print(
            f"trial {trial + 1:2d}: grasp {'ok ' if r['grasped'] else 'NO '} drop {'ok ' if r['placed'] else 'NO '}"
            f" plan {r['plan_s'] or float('nan'):.3f} s  slip {r['slip_mm'] or float('nan'):5.1f} mm  "
            f"attempts {r['attempts']}  ({r['wall_s']:.0f} s wall; {result.reason})",
            flush=True,
        )
    plans = [r["plan_s"] for r in rows if r["plan_s"] is not None]
    slips = [r["slip_mm"] for r in rows if r["slip_mm"] is not None]
    out = {
        "trials": len(rows),
        "grasp_plan_s_median": round(statistics.median(plans), 4) if plans else None,
        "grasp_success_rate": round(sum(r["grasped"] for r in rows) / len(rows), 3),
        "drop_success_rate": round(sum(r["placed"] for r in rows) / len(rows), 3),
        "slip_at_lift_mm_median": round(statistics.median(slips), 2) if slips else None,
    }
    print(f"\nmanipulation in damaged_building, {len(rows)} trials (board +-3 cm, +-5 deg)")
    print(f"  {'':34s} {'paper':>8s} {'ours':>8s} {'target':>8s}")
    print(
        f"  {'grasp planning, both arms [s]':34s} {1.3:8.2f} {out['grasp_plan_s_median'] or float('nan'):8.3f} "
        f"{'<= 0.3':>8s}"
    )
    print(f"  {'grasp success rate':34s} {'-':>8s} {out['grasp_success_rate']:8.2f} {'>= 0.95':>8s}")
    print(f"  {'drop success rate (verified)':34s} {'-':>8s} {out['drop_success_rate']:8.2f} {'>= 0.90':>8s}")
    print(f"  {'slip at lift, median [mm]':34s} {'-':>8s} {out['slip_at_lift_mm_median'] or float('nan'):8.1f}")
    if args.json:
        args.json.write_text(json.dumps(out, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
