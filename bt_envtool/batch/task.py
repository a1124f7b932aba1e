"""One episode in a Ray worker: the body of the batch's remote task.

It runs in its own worker process, with its own SAPIEN, in deterministic mode and with
the scenario's seed, through the documented entry point :func:`bt_envtool.run_episode`.
The scenario travels as YAML text and the report and pictures come back as bytes, so a
worker on another machine of a cluster needs neither the scenario folder nor the output
folder: only bt-envtool installed (and a Vulkan driver for SAPIEN).

This module imports neither Ray nor SAPIEN at import time; the driver wraps
:func:`run_scenario_episode` with ``ray.remote``.
"""

from __future__ import annotations

import gc
import os
import socket
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from bt_envtool.faults import FaultSpec

# The process title Ray gives a worker while it runs this task (``ray::<function>``).
TASK_NAME = "run_scenario_episode"


@dataclass(frozen=True)
class EpisodeTask:
    """What a worker needs for one episode.

    Attributes:
        name: the episode's name (for logs).
        yaml_text: the scenario file's content.
        source: the file's path on the driver's machine (for messages and the report).
        time_limit_s: simulated-time limit [s].
        record: also write the episode's Rerun recording (``run.rrd``).
        video: also write ``run.mp4`` or ``run.gif`` (None: no video).
        faults: injected by the world besides the scenario's own ``faults:`` (unannounced).
    """

    name: str
    yaml_text: str
    source: str
    time_limit_s: float
    record: bool = False
    video: str | None = None
    faults: tuple[FaultSpec, ...] = ()


def run_scenario_episode(task: EpisodeTask) -> dict[str, Any]:
    """Run the episode; returns ``{"report": dict, "files": {file name: bytes}, "pid": int,
    "host": str}``: the run report and the pictures written beside it."""
    import yaml

    from bt_envtool.episode_api import run_episode
    from bt_envtool.scenario_loader import parse_scenario

    scenario = parse_scenario(yaml.safe_load(task.yaml_text), task.source)
    with tempfile.TemporaryDirectory(prefix=f"bt-envtool-{task.name}-") as tmp:
        report = run_episode(
            scenario,
            out_dir=tmp,
            time_limit_s=task.time_limit_s,
            deterministic=True,
            record=Path(tmp) / "run.rrd" if task.record else None,
            video=task.video,
            faults=task.faults,
        )
        files = {p.name: p.read_bytes() for p in sorted(Path(tmp).iterdir()) if p.is_file() and p.name != "report.json"}
    gc.collect()  # the episode's world and tree are cycles: free them before the worker's next episode
    return {"report": report, "files": files, "pid": os.getpid(), "host": socket.gethostname()}
