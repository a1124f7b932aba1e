"""What a run leaves besides report.json, from one short SAPIEN run of ``detour`` (7 s of
simulated time: the robot drives, sees the hole and plans around it) with ``--record``,
``--video`` and the live view on: the Rerun recording read back with Rerun's own API, the
MP4 read back with imageio, and ``tree.log``."""

from __future__ import annotations

import io
import re
from dataclasses import dataclass
from pathlib import Path

import imageio.v2 as imageio
import numpy as np
import pytest

from bt_envtool.app.recording_scene import LAYER_ENTITIES
from bt_envtool.app.run import RunOptions, RunResult, run_episode
from bt_envtool.app.video import BANNER, PANEL_HEIGHT, VIDEO_PERIOD_S
from bt_envtool.scenario_loader import load_scenario, resolve_scenario
from tests.app.rrd_contents import EntityData, labels, read_recording, texts

pytestmark = [pytest.mark.e2e, pytest.mark.sim, pytest.mark.slow]

TIME_LIMIT_S = 7.0


@dataclass
class Outputs:
    result: RunResult
    out: Path
    stdout: str
    recording: dict[str, EntityData]


@pytest.fixture(scope="module")
def outputs(tmp_path_factory: pytest.TempPathFactory) -> Outputs:
    out = tmp_path_factory.mktemp("run_outputs") / "detour"
    options = RunOptions(
        out_dir=out, view="ascii", progress=False, video="mp4", record=out / "run.rrd", time_limit_s=TIME_LIMIT_S
    )
    stdout = io.StringIO()
    result = run_episode(load_scenario(resolve_scenario("detour")), options, stdout=stdout)
    return Outputs(result, out, stdout.getvalue(), read_recording(out / "run.rrd"))


def test_the_run_went_as_a_short_detour_run_goes(outputs: Outputs) -> None:
    report = outputs.result.report
    assert report["outcome"] == "timeout" and report["sim_time_s"] == pytest.approx(TIME_LIMIT_S)
    assert [o["kind"] for o in report["obstructions"]] == ["hole"]


def test_the_recording_has_the_entities_a_user_looks_at(outputs: Outputs) -> None:
    rec = outputs.recording
    expected = [
        "world/head_camera/rgb",
        "world/head_camera_depth/depth",
        "world/points",
        "world/robot/odometry",
        "world/robot/trajectory",
        "world/plan/path",
        "world/plan/violating_stretch",
        "world/obstructions",
        "map/plan/path",
        "map/robot",
        "tree/status",
        "timings/obstruction_detection",
        "timings/relaxed_planning_open",
        *LAYER_ENTITIES.values(),
    ]
    assert [e for e in expected if e not in rec] == []
    assert "Pinhole:image_from_camera" in rec["world/head_camera"].columns
    assert labels(rec["world/obstructions"])[-1] == "hole 1"
    frames = outputs.result.report["counts"]["frames"]
    assert len(rec["world/head_camera/rgb"].times_s) == len(rec["world/points"].times_s) == frames


def test_the_robot_links_have_meshes_and_move(outputs: Outputs) -> None:
    rec = outputs.recording
    meshes = [
        e for e, d in rec.items() if e.startswith("world/robot/links/") and "Mesh3D:vertex_positions" in d.columns
    ]
    assert len(meshes) > 40  # the PR2's visual meshes (base, torso, head, arms, grippers)
    base = np.array(rec["world/robot/links/base_link"].columns["Transform3D:translation"])[:, 0]
    assert np.linalg.norm(base[-1, :2] - base[0, :2]) > 0.5  # the base drove
    assert len(rec["world/robot/links/l_gripper_palm_link"].times_s) == outputs.result.report["counts"]["frames"]


def test_the_timeline_spans_the_run(outputs: Outputs) -> None:
    times = [t for d in outputs.recording.values() for t in d.times_s]
    assert min(times) == 0.0 and max(times) == pytest.approx(outputs.result.sim_time_s, abs=1e-6)
    status = outputs.recording["tree/status"]
    assert len(status.times_s) == outputs.result.report["counts"]["ticks"] + 1  # a line per tick, then the outcome
    assert texts(status)[-1].startswith("run ended: timeout")


def test_the_mp4_has_a_frame_every_half_second_of_both_views(outputs: Outputs) -> None:
    assert outputs.result.report["pictures"]["video"] == "run.mp4"
    reader = imageio.get_reader(outputs.out / "run.mp4", format="FFMPEG")
    frames = [frame for frame in reader]  # not list(): the reader says its length is inf
    assert len(frames) == int(TIME_LIMIT_S / VIDEO_PERIOD_S)  # at 0.05, 0.55, ..., 6.55 s
    assert frames[0].shape == (PANEL_HEIGHT + BANNER, 720 + 640, 3)


def test_tree_log_holds_every_snapshot_the_live_view_printed(outputs: Outputs) -> None:
    log = (outputs.out / "tree.log").read_text(encoding="utf-8")
    assert outputs.stdout.startswith(log)  # the live view printed the same snapshots, then the summary
    stamps = [float(t) for t in re.findall(r"^--- t = ([0-9.]+) s ---$", log, flags=re.MULTILINE)]
    assert len(stamps) >= 3 and stamps[0] == 0.0 and stamps == sorted(stamps)
    assert stamps[-1] <= TIME_LIMIT_S
    assert "RelaxedPlan" in log and "FollowPath" in log
