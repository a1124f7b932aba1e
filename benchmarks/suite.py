"""The generated suite: N buildings from the generator, run as a batch on Ray, summarised.

    python benchmarks/suite.py [--count N] [--seed S] [--workers W] [--json PATH]
                               [--out DIR] [--family NAME ...] [--episode-timeout S]
                               [--address ADDR] [--resume]

Generates ``--count`` scenarios (default 40, seed 1, all families) into ``DIR/scenarios``
with ``bt_envtool.generation``, runs them with the batch runner (``bt-envtool batch``:
one episode per scenario, deterministic, each scenario's seed) into ``DIR/batch``, and
prints the summary table: correct outcomes per family with 95 % Wilson intervals, the
confusion table, the failure classes, times. ``--json`` writes
``{"episodes", "correct_rate", "correct_rate_wilson_low", "reached_goal_rate_solvable",
"infeasible_correct_rate", "error_outcomes", "episodes_per_hour", "median_rtf",
"per_family": {FAMILY: {"episodes", "correct_rate", "wilson_low", "wilson_high",
"outcomes"}}, "failures": [...], ...}``. No success target: it measures.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
# Ray workers import bt_envtool too: hand them this checkout through the environment the
# local Ray inherits.
os.environ["PYTHONPATH"] = os.pathsep.join(p for p in (str(REPO), os.environ.get("PYTHONPATH")) if p)

from bt_envtool.batch.driver import BatchOptions, run_batch  # noqa: E402
from bt_envtool.batch.summary import write_summary  # noqa: E402
from bt_envtool.errors import UserInputError  # noqa: E402


def suite_figures(summary: dict[str, Any], *, seed: int, count: int, families: list[str]) -> dict[str, Any]:
    """The benchmark's JSON from a batch summary (:func:`bt_envtool.batch.summary.build_summary`)."""
    per_family = {
        name: {
            "episodes": f["episodes"],
            "correct_rate": f["correct"]["rate"],
            "wilson_low": f["correct"]["wilson95_low"],
            "wilson_high": f["correct"]["wilson95_high"],
            "outcomes": f["outcomes"],
        }
        for name, f in summary["per_family"].items()
    }
    return {
        "seed": seed,
        "count": count,
        "families": families,
        "episodes": summary["episodes"],
        "correct_rate": summary["correct"]["rate"],
        "correct_rate_wilson_low": summary["correct"]["wilson95_low"],
        "correct_rate_wilson_high": summary["correct"]["wilson95_high"],
        "reached_goal_rate_solvable": summary["reached_goal_rate_solvable"]["rate"],
        "infeasible_correct_rate": summary["infeasible_correct_rate"]["rate"],
        "error_outcomes": summary["error_outcomes"],
        "timeout_outcomes": summary["timeout_outcomes"],
        "episodes_per_hour": summary["batch"]["episodes_per_hour"],
        "median_rtf": summary["times"]["rtf"]["median"],
        "median_sim_time_s": summary["times"]["sim_time_s"]["median"],
        "median_wall_time_s": summary["times"]["wall_time_s"]["median"],
        "per_family": per_family,
        "failures": summary["failures"],
    }


def main() -> int:
    from bt_envtool.generation import FAMILIES, generate, write_suite

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--count", type=int, default=40, help="scenarios to generate (default 40)")
    ap.add_argument("--seed", type=int, default=1, help="generator seed (default 1)")
    ap.add_argument("--workers", type=int, default=None, help="episodes at once (default: the cores)")
    ap.add_argument("--json", type=Path, help="write the figures here")
    ap.add_argument("--out", type=Path, default=Path("suite_out"), help="scenarios and results (default suite_out)")
    ap.add_argument("--family", action="append", choices=list(FAMILIES), help="only these families (repeatable)")
    ap.add_argument("--episode-timeout", type=float, default=1800.0, help="wall seconds per episode (default 1800)")
    ap.add_argument("--address", default=None, help="an existing Ray cluster (default: local Ray)")
    ap.add_argument("--resume", action="store_true", help="keep DIR/batch's finished episodes and run the rest")
    args = ap.parse_args()

    families = list(args.family or FAMILIES)
    scenarios_dir, batch_out = args.out / "scenarios", args.out / "batch"
    if scenarios_dir.is_dir():  # a smaller or other suite written here before must not run along
        for stale in [*scenarios_dir.glob("*.y*ml"), scenarios_dir / "manifest.jsonl"]:
            stale.unlink(missing_ok=True)
    write_suite(scenarios_dir, generate(seed=args.seed, count=args.count, families=families))
    options = BatchOptions(
        workers=args.workers, address=args.address, resume=args.resume, episode_timeout_s=args.episode_timeout
    )
    try:
        result = run_batch(scenarios_dir, batch_out, options)
    except UserInputError as exc:
        print(f"suite: {exc}", file=sys.stderr)
        return 2
    if result.interrupted:
        print(f"suite: interrupted; finished episodes are in {batch_out}/results.jsonl (--resume goes on)")
        return 130
    summary, table = write_summary(batch_out)
    print(table, end="")
    print(f"summary: {batch_out}/summary.json, summary.md, summary.png")
    if args.json:
        figures = suite_figures(summary, seed=args.seed, count=args.count, families=families)
        args.json.write_text(json.dumps(figures, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
