"""The ``scene`` job: build a scenario in SAPIEN, settle physics, write pictures and the map."""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from pathlib import Path

from bt_envtool.app.scene_pictures import colorize_depth, save_depth_mm, save_rgb
from bt_envtool.scenario import Scenario
from bt_envtool.skills.map.static_map import build_occupancy, save_map_server

_log = logging.getLogger(__name__)


@dataclass(frozen=True)
class SceneOutputs:
    third_person: Path
    head_rgb: Path
    head_depth: Path
    head_depth_view: Path
    map_yaml: Path
    map_pgm: Path
    supported: bool
    build_s: float


def write_scene(scenario: Scenario, out_dir: Path, settle_s: float = 1.0) -> SceneOutputs:
    """Build ``scenario``, let it settle for ``settle_s`` [s] of simulated time, write the outputs."""
    from sim_sapien.world import SapienWorld  # the simulator is only needed here

    out_dir.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    world = SapienWorld(scenario)
    world.step(settle_s)
    build_s = time.perf_counter() - t0
    frame = world.head_camera.capture(world.scene, world.time, world.pr2.base_pose())
    paths = SceneOutputs(
        third_person=out_dir / "third_person.png",
        head_rgb=out_dir / "head_rgb.png",
        head_depth=out_dir / "head_depth.png",
        head_depth_view=out_dir / "head_depth_view.png",
        map_yaml=out_dir / "map.yaml",
        map_pgm=out_dir / "map.pgm",
        supported=world.support().supported,
        build_s=build_s,
    )
    save_rgb(paths.third_person, world.render_third_person())
    save_rgb(paths.head_rgb, frame.rgb)
    save_depth_mm(paths.head_depth, frame.depth)
    save_rgb(paths.head_depth_view, colorize_depth(frame.depth))
    grid, occupied = build_occupancy(scenario.map)
    save_map_server(paths.map_yaml, grid, occupied, image_name=paths.map_pgm.name)
    _log.info("scene %s built and settled in %.1f s", scenario.name, build_s)
    return paths
