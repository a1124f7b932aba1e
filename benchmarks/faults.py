"""Benchmark: does the robot survive the world's injected faults?

    .venv/bin/python benchmarks/faults.py [--trials N] [--json PATH] [--out DIR] [--workers K]

Per trial ``i`` (seed ``i``): ``damaged_building`` and one generated ``bridge`` building
(``generate(i, 1, ["bridge"])``), each run once per fault with ``bt-envtool run --seed i
--fault SPEC`` (the real command, in its own process: a crash or a hang cannot take the
benchmark down) and, unless ``--no-baseline``, once without a fault. The faults:
``slip@carry``, ``nudge@drop``, ``frames:0.3``, ``blackout@T:10`` (T drawn in 10-40 s from
the trial's seed), ``stall@dock`` and ``crate@path``. The head camera has the Kinect's noise.

Figures (``--json``): ``slip_recovered_rate`` and ``nudge_recovered_rate`` (the goal
reached, among the runs where the slip / nudge was injected), ``frames30_success_rate``,
``blackout_success_rate``, ``stall_success_rate`` and ``crate_success_rate`` (the goal
reached, among all runs with that fault), ``hangs`` (runs past ``--wall-limit`` of wall
time, stopped), ``tracebacks`` (runs that ended on an exception or whose process died),
``trials``; besides, ``baseline_success_rate`` (no fault), each fault's success rate among
the runs where it was injected, and per run its outcome, reason and what the world
injected. ``--only KIND`` runs only some faults. Targets: slips
>= 90 %, nudges >= 80 %, 30 % frames lost >= 90 %, blackout / stall / crate >= 90 %,
0 hangs, 0 tracebacks. A run is one to a few minutes of wall time on two cores.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from bt_envtool.generation import generate  # noqa: E402

FAULTS = {
    "slip": "slip@carry",
    "nudge": "nudge@drop",
    "frames30": "frames:0.3",
    "blackout": "blackout@{t}:10",
    "stall": "stall@dock",
    "crate": "crate@path",
}
EXCEPTION = re.compile(r"^[A-Z]\w*(Error|Exception|Interrupt)\b")


@dataclass
class Episode:
    """One run: what was asked and what came of it."""

    scenario: str
    seed: int
    fault: str  # a key of FAULTS, or "baseline"
    spec: str | None
    outcome: str = "-"
    reason: str = ""
    sim_time_s: float = 0.0
    wall_s: float = 0.0
    injected: bool = False
    injected_at_s: float | None = None
    detail: str = ""
    hang: bool = False
    traceback: bool = False
    counts: dict[str, int] = field(default_factory=dict)


def scenarios_for(trial: int, folder: Path) -> list[tuple[str, str]]:
    """(name, file or shipped name) of the trial's two buildings (the bridge one written out)."""
    bridge = generate(trial, 1, ["bridge"])[0]
    path = folder / f"{bridge.name}.yaml"
    path.write_text(bridge.yaml_text)
    return [("damaged_building", "damaged_building"), (f"bridge:{bridge.name}", str(path))]


def _run(episode: Episode, scenario: str, out: Path, wall_limit: float, time_limit: float) -> Episode:
    cmd = [sys.executable, "-m", "bt_envtool.cli", "run", scenario, "--seed", str(episode.seed)]
    cmd += ["--out", str(out), "--view", "none", "--no-progress", "--time-limit", str(time_limit)]
    if episode.spec is not None:
        cmd += ["--fault", episode.spec]
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=env)
    try:
        _, stderr = proc.communicate(timeout=wall_limit)
    except subprocess.TimeoutExpired:
        episode.hang = True
        proc.terminate()  # the run writes its report on SIGTERM
        try:
            _, stderr = proc.communicate(timeout=120)
        except subprocess.TimeoutExpired:
            proc.kill()
            _, stderr = proc.communicate()
    episode.wall_s = round(time.perf_counter() - t0, 1)
    report_path = out / "report.json"
    if not report_path.is_file():
        episode.outcome, episode.reason, episode.traceback = "error", f"no report (exit {proc.returncode})", True
        return episode
    report = json.loads(report_path.read_text())
    episode.outcome, episode.reason = report["outcome"], report["reason"]
    episode.sim_time_s, episode.counts = report["sim_time_s"], report["counts"]
    for record in report.get("faults", []):
        episode.injected, episode.injected_at_s = record["injected"], record["at_s"]
        episode.detail = record.get("detail", "")
    died = episode.reason.startswith("the episode process")
    raised = "Traceback (most recent call last)" in (stderr or "") or bool(EXCEPTION.match(episode.reason))
    episode.traceback = died or raised
    return episode


def _rate(episodes: list[Episode], fault: str, injected_only: bool) -> float | None:
    chosen = [e for e in episodes if e.fault == fault and not e.hang and (e.injected or not injected_only)]
    if not chosen:
        return None
    return round(sum(e.outcome == "reached_goal" for e in chosen) / len(chosen), 3)


def figures(episodes: list[Episode], trials: int) -> dict[str, Any]:
    out: dict[str, Any] = {
        "slip_recovered_rate": _rate(episodes, "slip", injected_only=True),
        "nudge_recovered_rate": _rate(episodes, "nudge", injected_only=True),
        "frames30_success_rate": _rate(episodes, "frames30", injected_only=False),
        "blackout_success_rate": _rate(episodes, "blackout", injected_only=False),
        "stall_success_rate": _rate(episodes, "stall", injected_only=False),
        "crate_success_rate": _rate(episodes, "crate", injected_only=False),
        "hangs": sum(e.hang for e in episodes),
        "tracebacks": sum(e.traceback for e in episodes),
        "trials": trials,
    }
    out["baseline_success_rate"] = _rate(episodes, "baseline", injected_only=False)
    out["success_rate_when_injected"] = {f: _rate(episodes, f, injected_only=True) for f in FAULTS}
    out["injected"] = {f: sum(e.injected for e in episodes if e.fault == f) for f in FAULTS}
    out["runs"] = {f: sum(e.fault == f for e in episodes) for f in (*FAULTS, "baseline")}
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=10, help="seeds per scenario and fault (default 10)")
    ap.add_argument("--json", type=Path, help="write the figures and every run here")
    ap.add_argument("--out", type=Path, default=Path("out/faults"), help="each run's report goes under DIR")
    ap.add_argument("--workers", type=int, default=1, help="runs at once (default 1)")
    ap.add_argument("--wall-limit", type=float, default=1800.0, help="a run past this [s] of wall time is a hang")
    ap.add_argument("--time-limit", type=float, default=900.0, help="simulated-time limit per run [s]")
    ap.add_argument("--no-baseline", action="store_true", help="skip the runs without a fault")
    ap.add_argument("--only", action="append", choices=[*FAULTS], help="only these faults (repeatable; default: all)")
    ap.add_argument("--first-trial", type=int, default=0, help="seed of the first trial (default 0)")
    args = ap.parse_args()
    if args.trials < 1 or args.workers < 1:
        print("--trials and --workers must be at least 1", file=sys.stderr)
        return 2
    args.out.mkdir(parents=True, exist_ok=True)
    jobs: list[tuple[Episode, str, Path]] = []
    for trial in range(args.first_trial, args.first_trial + args.trials):
        blackout_t = float(np.random.default_rng([trial, 0xB1]).uniform(10.0, 40.0))
        for name, scenario in scenarios_for(trial, args.out):
            kinds = [*(args.only or FAULTS)] + ([] if args.no_baseline else ["baseline"])
            for kind in kinds:
                spec = None if kind == "baseline" else FAULTS[kind].format(t=round(blackout_t, 1))
                out = args.out / f"{name.replace(':', '_')}_s{trial}_{kind}"
                jobs.append((Episode(name, trial, kind, spec), scenario, out))
    t0 = time.perf_counter()
    print(f"{len(jobs)} runs, {args.workers} at a time")
    done: list[Episode] = []

    def one(job: tuple[Episode, str, Path]) -> Episode:
        episode = _run(job[0], job[1], job[2], args.wall_limit, args.time_limit)
        flag = " HANG" if episode.hang else (" TRACEBACK" if episode.traceback else "")
        when = f" at {episode.injected_at_s:.1f} s" if episode.injected and episode.injected_at_s is not None else ""
        print(
            f"  {episode.scenario:24s} seed {episode.seed} {episode.fault:9s} -> {episode.outcome:20s} "
            f"{episode.wall_s:6.0f} s wall, injected {episode.injected}{when}{flag}: {episode.reason[:110]}",
            flush=True,
        )
        return episode

    with ThreadPoolExecutor(max_workers=args.workers) as pool:
        done = list(pool.map(one, jobs))
    result = figures(done, args.trials)
    print(f"done in {(time.perf_counter() - t0) / 60:.1f} min")
    for key, value in result.items():
        print(f"  {key}: {value}")
    if args.json:
        args.json.write_text(json.dumps({**result, "episodes": [asdict(e) for e in done]}, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
