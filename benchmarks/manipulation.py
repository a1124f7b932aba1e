"""Grasp and drop success in ``damaged_building``, with the board's start pose perturbed,
or (``--wide``) boards of any size the generator draws, at any yaw.

    python benchmarks/manipulation.py [--wide] [--json PATH] [--trials N] [--seed S] [--first K]

Each trial moves the board on its pedestal by up to +-3 cm and +-5 degrees (seeded); with
``--wide`` it draws the board as the building generator draws a tool (0.8-1.4 m long,
0.75-0.9 m wide, 2-3 kg, 3 cm thick, a uniform random yaw) on a pedestal 0.40-0.55 m high
whose top it overhangs on every side, both up to 0.5 m from the shipped board's place in
x and y (:func:`wide`). It runs the escape tree in SAPIEN
until the placement was checked (or the attempt ended), and records, from the behaviours
and from the simulator's ground truth (scoring only; :mod:`grasp_watch` also says where a
failure came from):

* grasp planning time for both arms (IK, RRT-Connect, straight lines; paper: 1.3 s);
* grasp success: VerifyGrasp succeeded (the camera saw the board rise with the hands);
* drop success: VerifyPlacement succeeded (the camera saw it bridge the hole with the
  bearing margin on both sides) and the ground truth agrees it lies across the hole;
* slip at lift: how far the left gripper's pads moved on the board between closing the
  fingers and the end of the grasp [mm] (ground truth: the tool frame's origin expressed in
  the board's frame, before and after; the board's pitch in the grip is not slip).

Prints a line per trial (with ``--wide``: the board drawn, the estimate's and the dock's
errors, where each hand closed on the board, the cause of a failure) and a table;
``--json`` writes {"trials", "grasp_plan_s_median", "grasp_success_rate",
"drop_success_rate", "slip_at_lift_mm_median"}, and with ``--wide`` also
"wide_grasp_success_rate", "wide_drop_success_rate" with their targets
("wide_grasp_success_target" 0.95, "wide_drop_success_target" 0.90, "wide_targets_met"),
"causes" and "rows". ``--first K``
starts at trial K (1-based) of the same seeded sequence, to rerun one trial.
"""

from __future__ import annotations

import argparse
import dataclasses
import io
import json
import logging
import math
import statistics
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from grasp_watch import BOARD, TrialWatch, failure_cause

from bt_envtool.app.run import RunOptions, run_episode
from bt_envtool.generation.drawing import Draw
from bt_envtool.generation.placement import pedestal_for
from bt_envtool.generation.tools import LENGTH_MARGIN, MIN_OVERHANG, THICKNESS, TOOL_LENGTH, TOOL_MASS, TOOL_WIDTH
from bt_envtool.scenario import Scenario
from bt_envtool.scenario_loader import load_scenario, resolve_scenario
from bt_envtool.skills.affordance.inverse_affordance import AffordanceConfig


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


WIDE_GRASP_TARGET, WIDE_DROP_TARGET = 0.95, 0.90  # issue 12's targets for the wide trials

# The hole is narrowed so that the shortest board drawn resolves it with the generator's
# length margin (0.8 m >= 0.45 m + 2 x 0.15 m bearing + 0.05 m).
WIDE_HOLE_X = (9.0, 9.0 + TOOL_LENGTH[0] - LENGTH_MARGIN - 2 * AffordanceConfig().bearing_margin)


# The board's centre is drawn this far [m] from the shipped board's, in x and in y: the room
# keeps both ends reachable for most yaws, and the crate blocks one end for some.
WIDE_SHIFT = 0.5


def wide(scenario: Scenario, seed: int, trial: int) -> tuple[Scenario, dict[str, float]]:
    """``damaged_building`` with a board drawn as the generator draws a tool (length, width,
    mass in the generator's ranges, a uniform yaw) on a pedestal drawn by
    :func:`~bt_envtool.generation.placement.pedestal_for` (0.40-0.55 m high, its top inside
    the board by ``MIN_OVERHANG``), both centred up to ``WIDE_SHIFT`` [m] in x and y from
    where the shipped board lies; and the drawn numbers (``dx``, ``dy``: the shift [m])."""
    draw = Draw(f"bt-envtool/benchmarks/manipulation-wide/{seed}/{trial}")
    length, width = draw.uniform(*TOOL_LENGTH), draw.uniform(*TOOL_WIDTH)
    mass, yaw = round(draw.uniform(*TOOL_MASS), 2), draw.angle()
    along, across, height = pedestal_for(draw, length, width, MIN_OVERHANG)
    dx, dy = draw.uniform(-WIDE_SHIFT, WIDE_SHIFT), draw.uniform(-WIDE_SHIFT, WIDE_SHIFT)
    objects = []
    for obj in scenario.unknown.objects:
        if obj.name == "pedestal":
            x, y = obj.pose[0] + dx, obj.pose[1] + dy
            obj = dataclasses.replace(obj, size=(along, across, height), pose=(x, y, 0.0, yaw))
        elif obj.name == BOARD:
            x, y = obj.pose[0] + dx, obj.pose[1] + dy
            obj = dataclasses.replace(obj, size=(length, width, THICKNESS), pose=(x, y, height, yaw), mass=mass)
        objects.append(obj)
    (x0, x1), hole = WIDE_HOLE_X, scenario.unknown.holes[0]
    ys = [p[1] for p in hole.polygon]
    polygon = ((x0, min(ys)), (x1, min(ys)), (x1, max(ys)), (x0, max(ys)))
    unknown = dataclasses.replace(
        scenario.unknown, objects=tuple(objects), holes=(dataclasses.replace(hole, polygon=polygon),)
    )
    drawn = {
        "length": length,
        "width": width,
        "mass": mass,
        "yaw_deg": math.degrees(yaw),
        "pedestal_h": height,
        "dx": dx,
        "dy": dy,
    }
    return dataclasses.replace(scenario, unknown=unknown), drawn


def _fmt(d: dict[str, float] | None, scale: float = 100.0) -> str:
    """Errors as ``k=v`` (lengths in cm, angles in degrees)."""
    if d is None:
        return "-"
    return " ".join(f"{k[:5]}={v:+.1f}" if k.endswith("deg") else f"{k[:5]}={scale * v:+.1f}" for k, v in d.items())


def describe(watch: TrialWatch) -> list[str]:
    """One line per grasp attempt: the estimate's error, the dock's, where each hand closed."""
    lines = []
    for i, a in enumerate(watch.attempts):
        hands = " ".join(
            f"{arm}:{100 * h['beyond_near_edge']:.1f}/{100 * h['inside_side_edge']:.1f}cm"
            + ("" if h["touch"] else "(no touch)")
            for arm, h in a.hands.items()
        )
        lift = "" if a.lift_pitch_deg is None else f" lift pitch {a.lift_pitch_deg:.1f} deg slip {a.slip_mm:.1f} mm"
        lift += "" if a.board_moved is None else f" board moved [{_fmt(a.board_moved)}]"
        lines.append(
            f"      attempt {i + 1}: estimate[{_fmt(a.estimate_error)}] dock[{_fmt(a.dock_error)}] "
            f"hands along/inset [{hands}]{lift}{'  ERROR ' + a.error[:120] if a.error else ''}"
        )
    return lines


def run_trial(scenario: Scenario, out_dir: Path | None = None) -> tuple[dict[str, Any], TrialWatch, str]:
    watch = TrialWatch()
    t0 = time.perf_counter()
    result = run_episode(
        scenario,
        RunOptions(out_dir=out_dir, view="none", progress=False, pictures=out_dir is not None, stop_when=watch),
        stdout=io.StringIO(),
        stderr=io.StringIO(),
    )
    truth = result.report["ground_truth"].get("object") or {}
    across = bool(truth.get("across_obstruction")) and truth.get("name") == BOARD
    placed = bool(watch.placed) and across
    row = {
        "grasped": watch.grasped,
        "placed": placed,
        "plan_s": watch.grasp_plan_s,
        "slip_mm": watch.attempts[-1].slip_mm if watch.grasped and watch.attempts else None,
        "lift_pitch_deg": watch.attempts[-1].lift_pitch_deg if watch.grasped and watch.attempts else None,
        "carry_pitch_deg": watch.carry_pitch_deg if watch.grasped else None,
        "carry_slip_mm": watch.carry_slip_mm if watch.grasped else None,
        "attempts": result.report["counts"]["grasp_attempts"],
        "wall_s": time.perf_counter() - t0,
        "cause": failure_cause(watch, placed),
    }
    return row, watch, result.reason


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", type=Path)
    ap.add_argument("--trials", type=int, default=20)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--wide", action="store_true", help="boards of any size the generator draws, at any yaw")
    ap.add_argument("--first", type=int, default=1, help="start at this trial (1-based) of the seeded sequence")
    ap.add_argument("--out", type=Path, help="write each trial's run outputs (report.json, tree.log) under here")
    ap.add_argument("--log", type=Path, help="write the executive's INFO log here")
    args = ap.parse_args()
    if args.log:
        logging.basicConfig(filename=args.log, level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    if args.trials < 1 or args.first < 1:
        print("benchmarks/manipulation.py: --trials and --first must be at least 1", file=sys.stderr)
        return 2
    base = load_scenario(resolve_scenario("damaged_building"))
    rng = np.random.default_rng(args.seed)
    rows = []
    for trial in range(args.first - 1 + args.trials):
        drawn: dict[str, float] = {}
        if args.wide:
            scenario, drawn = wide(base, args.seed, trial)
        else:
            scenario = perturbed(base, rng)
        if trial < args.first - 1:
            continue
        row, watch, reason = run_trial(scenario, None if args.out is None else args.out / f"trial_{trial + 1:02d}")
        row.update({"trial": trial + 1, **{f"board_{k}": v for k, v in drawn.items()}})
        rows.append(row)
        board = (
            f"board {drawn['length']:.2f} x {drawn['width']:.2f} m {drawn['mass']:.1f} kg yaw {drawn['yaw_deg']:+4.0f} "
            f"h {drawn['pedestal_h']:.2f} at {drawn['dx']:+.2f} {drawn['dy']:+.2f}  "
            if drawn
            else ""
        )
        verdict = f"grasp {'ok ' if row['grasped'] else 'NO '} drop {'ok ' if row['placed'] else 'NO '}"
        print(
            f"trial {trial + 1:2d}: {board}{verdict}"
            f" plan {row['plan_s'] or float('nan'):.3f} s  slip {row['slip_mm'] or float('nan'):5.1f} mm  "
            f"attempts {row['attempts']}  ({row['wall_s']:.0f} s wall; {reason})",
            flush=True,
        )
        if args.wide:
            errors = [f"      error: {e[:160]}" for e in watch.errors]
            print("\n".join([*describe(watch), *errors, f"      cause: {row['cause']}"]), flush=True)
    print_summary(rows, args)
    return 0


def print_summary(rows: list[dict[str, Any]], args: argparse.Namespace) -> None:
    plans = [r["plan_s"] for r in rows if r["plan_s"] is not None]
    slips = [r["slip_mm"] for r in rows if r["slip_mm"] is not None]
    grasp_rate = round(sum(r["grasped"] for r in rows) / len(rows), 3)
    drop_rate = round(sum(r["placed"] for r in rows) / len(rows), 3)
    out: dict[str, Any] = {
        "trials": len(rows),
        "grasp_plan_s_median": round(statistics.median(plans), 4) if plans else None,
        "grasp_success_rate": grasp_rate,
        "drop_success_rate": drop_rate,
        "slip_at_lift_mm_median": round(statistics.median(slips), 2) if slips else None,
    }
    what = "boards 0.8-1.4 x 0.75-0.9 m at any yaw" if args.wide else "board +-3 cm, +-5 deg"
    print(f"\nmanipulation in damaged_building, {len(rows)} trials ({what})")
    print(f"  {'':34s} {'paper':>8s} {'ours':>8s} {'target':>8s}")
    print(
        f"  {'grasp planning, both arms [s]':34s} {1.3:8.2f} {out['grasp_plan_s_median'] or float('nan'):8.3f} "
        f"{'<= 0.3':>8s}"
    )
    print(f"  {'grasp success rate':34s} {'-':>8s} {grasp_rate:8.2f} {'>= 0.95':>8s}")
    print(f"  {'drop success rate (verified)':34s} {'-':>8s} {drop_rate:8.2f} {'>= 0.90':>8s}")
    print(f"  {'slip at lift, median [mm]':34s} {'-':>8s} {out['slip_at_lift_mm_median'] or float('nan'):8.1f}")
    if args.wide:
        pitches = [r["lift_pitch_deg"] for r in rows if r["lift_pitch_deg"] is not None]
        carry = [r["carry_pitch_deg"] for r in rows if r["carry_pitch_deg"] is not None]
        causes: dict[str, int] = {}
        for r in rows:
            key = r["cause"].split(":")[0]
            causes[key] = causes.get(key, 0) + 1
        print(f"  {'board pitch at lift, max [deg]':34s} {'-':>8s} {max(pitches, default=float('nan')):8.1f}")
        print(f"  {'board pitch in the carry, max [deg]':34s} {'-':>8s} {max(carry, default=float('nan')):8.1f}")
        print(f"  first failure causes: {', '.join(f'{k} {v}' for k, v in sorted(causes.items()))}")
        out.update(
            {
                "wide_grasp_success_rate": grasp_rate,
                "wide_grasp_success_target": WIDE_GRASP_TARGET,
                "wide_drop_success_rate": drop_rate,
                "wide_drop_success_target": WIDE_DROP_TARGET,
                "wide_targets_met": grasp_rate >= WIDE_GRASP_TARGET and drop_rate >= WIDE_DROP_TARGET,
                "causes": causes,
                "rows": rows,
            }
        )
    if args.json:
        args.json.write_text(json.dumps(out, indent=2) + "\n")


if __name__ == "__main__":
    sys.exit(main())
