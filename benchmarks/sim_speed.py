"""Simulation speed in ``damaged_building``: physics rate, head-camera frame times per shader, memory.

    python benchmarks/sim_speed.py [--json PATH] [--scenario NAME] [--frames N]

Prints a table; ``--json`` writes:

* ``physics_steps_per_s``: PhysX with the PR2's controllers (drives, gravity compensation,
  gripper mimic) running every step while the base drives;
* ``render_ms_640x480_default``, ``render_ms_640x480_minimal``: median head frame
  (``HeadCamera.capture``: update_render, take_picture, read-back, conversion, Kinect noise,
  world point cloud) with each shader, two cameras on the same head measured interleaved
  (alternating which goes first) on the same frames of one run;
* ``render_ms_640x480``, ``render_ms_320x240``: the head camera as the world builds it
  (shader ``head_camera_shader``), at both sizes;
* ``readback_ms``: reading one frame's two buffers back again once rendered, with
  ``get_picture`` (a copy into numpy) and ``get_picture_cuda`` (``null`` with its reason
  where the rendering device is not a CUDA GPU);
* ``minimal_vs_default``: one noise-free frame from both shaders compared (pixels whose
  validity differs, largest depth and world-point gap [mm], largest colour gap [levels]);
* ``render_device`` (the name of the device SAPIEN renders on), ``render_device_cuda``;
* ``first_frame_s`` (shader compilation), ``peak_rss_mb``.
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
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bt_envtool.scenario_loader import load_scenario, resolve_scenario
from sim_sapien.camera import CAMERA_SHADERS, CameraConfig, HeadCamera
from sim_sapien.kinect_noise import KinectNoiseModel, KinectSensor
from sim_sapien.world import SapienWorld, WorldConfig, cuda_render_device, render_device_name


def _capture_ms(world: SapienWorld, camera: HeadCamera) -> float:
    t0 = time.perf_counter()
    camera.capture(world.scene, world.time, world.pr2.base_pose())
    return 1000.0 * (time.perf_counter() - t0)


def _frame_times(world: SapienWorld, cameras: dict[str, HeadCamera], frames: int) -> dict[str, list[float]]:
    """Per camera, the capture times [ms] of ``frames`` frames, the base turning between
    frames; the cameras take turns going first."""
    times: dict[str, list[float]] = {name: [] for name in cameras}
    order = list(cameras)
    for i in range(frames):
        world.pr2.set_base_twist(0.0, 0.0, 0.3 if i % 2 else -0.3)
        world.step(0.05)
        for name in order if i % 2 == 0 else order[::-1]:
            times[name].append(_capture_ms(world, cameras[name]))
    return times


def _buffers(camera: HeadCamera) -> tuple[str, str]:
    return ("Color", "PositionSegmentation" if camera.config.shader == "minimal" else "Position")


def _readback_ms(world: SapienWorld, camera: HeadCamera, repeats: int = 10) -> dict[str, Any]:
    """Reading an already rendered frame's buffers again: get_picture vs get_picture_cuda [ms]."""
    cam = camera.component
    world.scene.update_render()
    cam.take_picture()
    names = _buffers(camera)
    for name in names:
        cam.get_picture(name)  # waits for the render
    out: dict[str, Any] = {}
    for method in ("get_picture", "get_picture_cuda"):
        read = getattr(cam, method)
        try:
            samples = []
            for _ in range(repeats):
                t0 = time.perf_counter()
                for name in names:
                    read(name)
                samples.append(1000.0 * (time.perf_counter() - t0))
            out[method] = round(statistics.median(samples), 2)
        except RuntimeError as exc:
            out[method] = None
            out[f"{method}_unavailable"] = str(exc).splitlines()[0]
    return out


def _shader_check(world: SapienWorld, mount: Any) -> dict[str, float | int]:
    """One noise-free frame from both shaders, compared."""
    cams = {s: HeadCamera(mount, replace(world.config.head_camera, shader=s)) for s in ("default", "minimal")}
    ref, fast = (cams[s].capture(world.scene, world.time, world.pr2.base_pose()) for s in ("default", "minimal"))
    for cam in cams.values():
        mount.remove_component(cam.component)
    valid = ref.valid_mask() & fast.valid_mask()
    gap = np.linalg.norm(fast.points_world[valid] - ref.points_world[valid], axis=-1)
    return {
        "valid_mismatch_px": int((ref.valid_mask() ^ fast.valid_mask()).sum()),
        "depth_max_mm": round(1000.0 * float(np.abs(fast.depth - ref.depth).max()), 3),
        "points_max_mm": round(1000.0 * float(gap.max()), 3),
        "rgb_max_levels": int(np.abs(fast.rgb.astype(int) - ref.rgb.astype(int)).max()),
    }


def _physics_rate(world: SapienWorld, seconds: float) -> float:
    world.reset()
    world.pr2.set_base_twist(0.3, 0.0, 0.1)
    t0 = time.perf_counter()
    steps0 = world.physics_steps
    while world.time < seconds:
        world.step(0.05)
    return (world.physics_steps - steps0) / (time.perf_counter() - t0)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", type=Path)
    ap.add_argument("--scenario", default="damaged_building")
    ap.add_argument("--frames", type=int, default=30)
    ap.add_argument("--physics-seconds", type=float, default=10.0)
    args = ap.parse_args()

    scenario = load_scenario(resolve_scenario(args.scenario))
    world = SapienWorld(scenario)
    own = world.head_camera
    first_s = _capture_ms(world, own) / 1000.0
    mount = world.pr2.links[own.config.mount_link].entity
    noise = KinectNoiseModel(max_range=own.config.far)
    cameras = {own.config.shader: own}
    for shader in CAMERA_SHADERS:
        if shader not in cameras:  # the same work as the world's camera, noise included
            cameras[shader] = HeadCamera(mount, replace(own.config, shader=shader), KinectSensor(world.seed, noise))
            cameras[shader].capture(world.scene, world.time, world.pr2.base_pose())  # compile its shaders
    check = _shader_check(world, mount)
    readback = {shader: _readback_ms(world, cam) for shader, cam in cameras.items()}
    times = _frame_times(world, cameras, args.frames)
    steps_per_s = _physics_rate(world, args.physics_seconds)

    small = SapienWorld(scenario, WorldConfig(head_camera=replace(CameraConfig(), width=320, height=240)))
    times_320 = _frame_times(small, {"own": small.head_camera}, args.frames)["own"]

    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    out: dict[str, Any] = {
        "physics_steps_per_s": round(steps_per_s, 1),
        **{f"render_ms_640x480_{s}": round(statistics.median(t), 2) for s, t in times.items()},
        "render_ms_640x480": round(statistics.median(times[own.config.shader]), 2),
        "render_ms_320x240": round(statistics.median(times_320), 2),
        "head_camera_shader": own.config.shader,
        "render_device": render_device_name(world.scene),
        "render_device_cuda": cuda_render_device() is not None,
        "readback_ms": readback,
        "minimal_vs_default": check,
        "first_frame_s": round(first_s, 3),
        "peak_rss_mb": round(peak_mb, 1),
    }
    _print_table(out, scenario.name, world.config.timestep, args.frames)
    if args.json:
        args.json.write_text(json.dumps(out, indent=2) + "\n")
    return 0


def _print_table(out: dict[str, Any], scenario: str, dt: float, frames: int) -> None:
    rows = [
        (
            f"physics steps/s (dt {dt:.5f} s, PR2 driving)",
            f"{out['physics_steps_per_s']:.0f}",
            f"{out['physics_steps_per_s'] * dt:.1f}x real time",
        ),
        *(
            (f"head frame 640x480 {s}, median [ms]", f"{out[f'render_ms_640x480_{s}']:.1f}", f"{frames}, interleaved")
            for s in CAMERA_SHADERS
        ),
        ("head frame 320x240, median [ms]", f"{out['render_ms_320x240']:.1f}", f"{frames} frames"),
        ("head camera shader", out["head_camera_shader"], out["render_device"]),
        *(
            (f"read-back {s}: get_picture [ms]", f"{r['get_picture']:.1f}", f"cuda: {r['get_picture_cuda']}")
            for s, r in out["readback_ms"].items()
        ),
        ("minimal vs default", f"{out['minimal_vs_default']['depth_max_mm']:.2f}", str(out["minimal_vs_default"])),
        ("first frame latency [s]", f"{out['first_frame_s']:.2f}", "shader compilation"),
        ("peak RSS [MB]", f"{out['peak_rss_mb']:.0f}", "two worlds built"),
    ]
    print(f"sim_speed on {scenario}")
    for name, value, note in rows:
        print(f"  {name:44s} {value:>10s}   {note}")


if __name__ == "__main__":
    sys.exit(main())
