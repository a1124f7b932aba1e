"""Whole episodes: each shipped scenario run by the escape tree, as ``bt-envtool run`` runs it.

    python benchmarks/episode.py [--json PATH] [--scenario NAME ...] [--time-limit S] [--out DIR]

For each scenario: the outcome, simulated time, wall time of the control loop (world
building and shader warm-up excluded, reported apart as setup) and the real-time factor
(simulated over wall time), the camera rate, and per head frame the median milliseconds
of its capture and of perception (from the report's timings: ``frame_capture``,
``depth_filter``; ``frame_points``, ``scanned_space``, ``obstruction_detection``,
``candidate_evaluation``). ``frame_ms_median`` is the sum of those parts' medians, each
part once per frame (candidate evaluation runs on the compute thread beside the tick, so
the sum is an upper bound of the frame's wall time). Target: damaged_building at RTF >=
1.0 with the camera at >= 5 Hz. ``--json`` writes ``{"scenarios": {NAME: {"outcome",
"sim_s", "wall_s", "rtf", "setup_s", "camera_hz", "frame_ms_median",
"perception_ms_median", "frame_parts_ms": {PART: median}}}}``.
Runs are deterministic (the default of ``bt-envtool run``): wall time includes the time
the robot spends planning while simulated time stands still.
"""

from __future__ import annotations

import argparse
import io
import json
import sys
import tempfile
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bt_envtool.app.run import RunOptions, run_episode
from bt_envtool.scenario_loader import load_scenario, shipped_scenarios

CAPTURE_PARTS = ("frame_capture", "depth_filter")
PERCEPTION_PARTS = ("frame_points", "scanned_space", "obstruction_detection", "candidate_evaluation")


def frame_figures(timings: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """Per-frame medians [ms] from a report's ``timings`` section: each part's, perception's
    (their sum) and the whole frame's (capture plus perception); parts a run never timed
    are left out."""
    parts = {
        name: round(1000.0 * float(timings[name]["median_s"]), 2)
        for name in (*CAPTURE_PARTS, *PERCEPTION_PARTS)
        if timings.get(name, {}).get("count")
    }
    perception = sum(v for k, v in parts.items() if k in PERCEPTION_PARTS)
    return {
        "frame_ms_median": round(sum(parts.values()), 2),
        "perception_ms_median": round(perception, 2),
        "frame_parts_ms": parts,
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", type=Path)
    ap.add_argument("--scenario", action="append", help="only these (repeatable); default: all shipped")
    ap.add_argument("--time-limit", type=float, default=900.0, help="simulated-time limit per run [s]")
    ap.add_argument("--out", type=Path, default=None, help="keep each run's report and pictures under DIR/NAME")
    args = ap.parse_args()

    shipped = shipped_scenarios()
    names = args.scenario or list(shipped)
    unknown = [n for n in names if n not in shipped]
    if unknown:
        print(f"unknown scenario(s): {', '.join(unknown)} (shipped: {', '.join(shipped)})", file=sys.stderr)
        return 2
    results: dict[str, dict[str, object]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        root = args.out or Path(tmp)
        for name in names:
            scenario = load_scenario(shipped[name])
            options = RunOptions(out_dir=root / name, view="none", progress=False, time_limit_s=args.time_limit)
            result = run_episode(scenario, options, stdout=io.StringIO())
            report = result.report
            results[name] = {
                "outcome": result.outcome,
                "sim_s": round(result.sim_time_s, 2),
                "wall_s": round(result.wall_time_s, 2),
                "rtf": report["rtf"],
                "setup_s": report["setup_s"],
                "camera_hz": report["camera_hz"],
                **frame_figures(report["timings"]),
            }
            r = results[name]
            print(
                f"{name:18s} {r['outcome']:22s} sim {r['sim_s']:7.1f} s  wall {r['wall_s']:7.1f} s  "
                f"RTF {r['rtf']:5.2f}  camera {r['camera_hz']:.1f} Hz  frame {r['frame_ms_median']:.1f} ms "
                f"(perception {r['perception_ms_median']:.1f} ms)  (setup {r['setup_s']:.1f} s)",
                flush=True,
            )
    if args.json:
        args.json.write_text(json.dumps({"scenarios": results}, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
