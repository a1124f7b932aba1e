"""The Rerun recorder on a synthetic blackboard (no simulator): what it reads from the
blackboard comes back from the .rrd file under the documented entities, with the labels
a user reads in the viewer. The whole-run recording is tested in tests/e2e/test_run_outputs.py."""

from __future__ import annotations

import py_trees
import pytest
from py_trees.common import Access

from bt_envtool.app.recording import RunRecording
from bt_envtool.app.recording_scene import LAYER_ENTITIES
from bt_envtool.behaviours import keys
from bt_envtool.geometry import Pose2D
from bt_envtool.services import TimingRecorder
from bt_envtool.skills.manipulation.grasp_stance import GraspStance
from bt_envtool.skills.map.footprint import loaded_base
from bt_envtool.skills.navigation.carry_planning import CarryRoute, load_polygon
from tests.app import picture_inputs as inputs
from tests.app.rrd_contents import EntityData, labels, read_recording, texts

FOOTPRINT = loaded_base(load_polygon(1.0, 0.8, 0.9))  # the base carrying a 1.0 x 0.8 m board


def _blackboard(frame_seq: int) -> None:
    client = py_trees.blackboard.Client(name="test_writer")
    snapshot = inputs.detection_snapshot()
    candidates = inputs.candidates()
    values = {
        keys.BASE_POSE: Pose2D(7.2, 6.0, 0.0),
        keys.FRAME: snapshot.frame,
        keys.FRAME_SEQ: frame_seq,
        keys.OBSTRUCTIONS: [snapshot.obstruction],
        keys.OBSTRUCTIONS_VERSION: 1,
        keys.CANDIDATES: candidates,
        keys.CANDIDATES_VERSION: 1,
        keys.PLAN: inputs.plan_snapshot().plan,
        keys.PLAN_VERSION: 1,
        keys.COSTMAP: inputs.costmap(traversable=frame_seq > 1),
        keys.QUERY: inputs.query(),
        keys.TARGET: candidates[0],
        keys.EXCLUDED_CANDIDATES: frozenset({4}),
        keys.STANCE: GraspStance(Pose2D(2.8, 5.5, 0.0), Pose2D(2.4, 5.5, 0.0), 0.7),
        keys.CROSSING_POSE: Pose2D(9.25, 6.0, 0.0),
        keys.CARRY_ROUTE: CarryRoute((Pose2D(3.0, 5.5, 0.0), Pose2D(8.5, 6.0, 0.0)), FOOTPRINT),
        keys.DROP_POSE: Pose2D(8.4, 6.0, 0.0),
    }
    for key, value in values.items():
        client.register_key(key=key, access=Access.WRITE)
        client.set(key, value)


@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory) -> dict[str, EntityData]:
    py_trees.blackboard.Blackboard.clear()
    path = tmp_path_factory.mktemp("recording") / "synthetic.rrd"
    recorder = RunRecording(path, inputs.costmap(), name="synthetic")
    recorder.attach()
    root = py_trees.behaviours.Running(name="FollowPath")
    timings = TimingRecorder()
    for tick, stamp in enumerate((0.0, 0.05, 1.0)):
        _blackboard(frame_seq=1 + tick)
        root.tick_once()
        timings.record("obstruction_detection", 0.01 * (tick + 1))
        recorder.after_tick(stamp, root, timings)
    recorder.close(1.0, "timeout", "the simulated time limit of 1 s was reached")
    py_trees.blackboard.Blackboard.clear()
    return read_recording(path)


def test_candidate_boxes_carry_their_verdicts(recording: dict[str, EntityData]) -> None:
    boxes = recording["world/candidates"]
    assert set(labels(boxes)) >= {"#1 target", "#4 excluded", "#5 suitable", "#3 rejected: not_flat"}


def test_plan_obstructions_and_targets_are_labelled(recording: dict[str, EntityData]) -> None:
    assert labels(recording["world/plan/violating_stretch"]) == ["crosses obstruction 1"]
    assert labels(recording["world/plan/path"]) == ["relaxed plan: crosses 1"]
    assert labels(recording["world/obstructions"]) == ["hole 1"]
    for entity in ("grasp_stance", "carry_crossing", "carry_route", "drop_pose"):
        assert recording[f"world/targets/{entity}"].rows >= 1, entity
    assert set(labels(recording["world/targets/drop_pose"])) == {"drop pose (base)"}


def test_every_costmap_layer_has_an_image_named_by_its_meaning(recording: dict[str, EntityData]) -> None:
    for entity in LAYER_ENTITIES.values():
        assert "Image:buffer" in recording[entity].columns, entity
    assert recording[LAYER_ENTITIES["static"]].static
    assert recording[LAYER_ENTITIES["traversable"]].times_s == [0.0, 1.0]  # logged again when it changed


def test_camera_images_pinhole_and_points_are_logged_per_frame(recording: dict[str, EntityData]) -> None:
    assert recording["world/head_camera/rgb"].columns["EncodedImage:media_type"][0] == ["image/jpeg"]
    assert len(recording["world/head_camera/rgb"].times_s) == 3
    assert "Pinhole:image_from_camera" in recording["world/head_camera"].columns
    assert "DepthImage:buffer" in recording["world/head_camera_depth/depth"].columns
    points = recording["world/points"].columns["Points3D:positions"][0]
    assert 1000 < len(points) <= 64 * 48


def test_tree_status_and_timings_follow_the_ticks(recording: dict[str, EntityData]) -> None:
    status = texts(recording["tree/status"])
    assert status[:3] == ["RUNNING: FollowPath: running"] * 3
    assert status[-1].startswith("run ended: timeout")
    assert recording["tree/status"].times_s[:3] == [0.0, 0.05, 1.0]
    assert recording["timings/obstruction_detection"].columns["Scalars:scalars"] == [[0.01], [0.02], [0.03]]
