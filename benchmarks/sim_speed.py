"""Simulation speed in ``damaged_building``: physics rate, head-camera frame times, memory.

    python benchmarks/sim_speed.py [--json PATH] [--scenario NAME] [--frames N]

Prints a table; ``--json`` writes {"physics_steps_per_s", "render_ms_640x480",
"render_ms_320x240", "first_frame_s", "peak_rss_mb"}. The physics figure includes the
PR2's controllers (drives, gravity compensation, gripper mimic) running every step while
the base drives; render figures include the colour + position read-back and the
conversion to a world point cloud.
"""

from __future__ import annotations

import argparse
import json
import resource
import statistics
import sys
import time
from dataclasses import replace
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bt_envtool.scenario_loader import load_scenario, resolve_scenario
from sim_sapien.camera import CameraConfig
from sim_sapien.world import SapienWorld, WorldConfig


def _frame_times(world: SapienWorld, frames: int) -> tuple[float, list[float]]:
    t0 = time.perf_counter()
    world.head_camera.capture(world.scene, world.time, world.pr2.base_pose())
    first = time.perf_counter() - t0
    times = []
    for i in range(frames):
        world.pr2.set_base_twist(0.0, 0.0, 0.3 if i % 2 else -0.3)
        world.step(0.05)
        t0 = time.perf_counter()
        world.head_camera.capture(world.scene, world.time, world.pr2.base_pose())
        times.append(1000.0 * (time.perf_counter() - t0))
    return first, times


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", type=Path)
    ap.add_argument("--scenario", default="damaged_building")
    ap.add_argument("--frames", type=int, default=30)
    ap.add_argument("--physics-seconds", type=float, default=10.0)
    args = ap.parse_args()

    scenario = load_scenario(resolve_scenario(args.scenario))
    world = SapienWorld(scenario)
    first_s, times_640 = _frame_times(world, args.frames)

    world.reset()
    world.pr2.set_base_twist(0.3, 0.0, 0.1)
    t0 = time.perf_counter()
    steps0 = world.physics_steps
    while world.time < args.physics_seconds:
        world.step(0.05)
    wall = time.perf_counter() - t0
    steps_per_s = (world.physics_steps - steps0) / wall

    small = SapienWorld(scenario, WorldConfig(head_camera=replace(CameraConfig(), width=320, height=240)))
    _, times_320 = _frame_times(small, args.frames)

    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    out = {
        "physics_steps_per_s": round(steps_per_s, 1),
        "render_ms_640x480": round(statistics.median(times_640), 2),
        "render_ms_320x240": round(statistics.median(times_320), 2),
        "first_frame_s": round(first_s, 3),
        "peak_rss_mb": round(peak_mb, 1),
    }
    dt = world.config.timestep
    rows = [
        (
            f"physics steps/s (dt {dt:.5f} s, PR2 driving)",
            f"{out['physics_steps_per_s']:.0f}",
            f"{steps_per_s * dt:.1f}x real time",
        ),
        ("head frame 640x480, median [ms]", f"{out['render_ms_640x480']:.1f}", f"{args.frames} frames"),
        ("head frame 320x240, median [ms]", f"{out['render_ms_320x240']:.1f}", f"{args.frames} frames"),
        ("first frame latency [s]", f"{out['first_frame_s']:.2f}", "shader compilation"),
        ("peak RSS [MB]", f"{out['peak_rss_mb']:.0f}", "two worlds built"),
    ]
    print(f"sim_speed on {scenario.name}")
    for name, value, note in rows:
        print(f"  {name:44s} {value:>10s}   {note}")
    if args.json:
        args.json.write_text(json.dumps(out, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
