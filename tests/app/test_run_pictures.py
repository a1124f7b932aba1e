"""The run pictures a person reads: each against a stored golden PNG (within a pixel
tolerance) and with the legend entries that explain every colour, from deterministic
synthetic inputs (``picture_inputs``; no simulator).

After a deliberate change of a picture, regenerate the golden files and look at them::

    BT_ENVTOOL_UPDATE_GOLDEN=1 .venv/bin/python -m pytest tests/app/test_run_pictures.py
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path

import pytest
from matplotlib.figure import Figure
from matplotlib.testing.compare import compare_images
from mpl_toolkits.axes_grid1.anchored_artists import AnchoredSizeBar

from bt_envtool.app.detection_figure import detection_figure, obstruction_rectangle
from bt_envtool.app.map_figures import legend_labels, save_figure, scale_bar_length
from bt_envtool.app.run_pictures import candidates_figure, plan_figure, run_figure, write_pictures
from tests.app import picture_inputs as inputs

GOLDEN = Path(__file__).resolve().parent / "golden"
UPDATE_ENV = "BT_ENVTOOL_UPDATE_GOLDEN"
RMS_TOLERANCE = 2.0  # matplotlib's image comparison: RMS of the pixel differences (0..255)

MAP_LAYERS = [
    "not seen yet (unscanned)",
    "seen free floor",
    "obstruction (hole or spill)",
    "obstacle seen by the camera",
    "wall or furniture (static map)",
]


def _plan() -> Figure:
    return plan_figure(inputs.plan_snapshot(), inputs.GOAL, inputs.SCENARIO)


def _run() -> Figure:
    return run_figure(inputs.recorder(), inputs.costmap(traversable=True), inputs.GOAL, 1, inputs.SCENARIO, 120.0)


def _candidates() -> Figure:
    pose = inputs.recorder().trajectory_pose_at(55.0)
    return candidates_figure(inputs.verdicts(), inputs.costmap(), inputs.GOAL, inputs.SCENARIO, pose)


def _detection() -> Figure:
    return detection_figure(inputs.detection_snapshot(), inputs.SCENARIO)


PICTURES: dict[str, tuple[Callable[[], Figure], list[str]]] = {
    "plan": (_plan, [*MAP_LAYERS, "relaxed plan", "stretch crossing an obstruction", "start", "goal"]),
    "run": (
        _run,
        [
            *MAP_LAYERS[:3],
            "made drivable by a placed object",
            *MAP_LAYERS[3:],
            "candidate position (colour: time seen)",
            "the used object's positions",
            "base trajectory (odometry)",
            "start",
            "goal",
        ],
    ),
    "candidates": (
        _candidates,
        [
            *MAP_LAYERS,
            "target: the object chosen to use",
            "suitable: fits the query, ranked lower",
            "rejected: fails the query (reasons shown)",
            "excluded: manipulation gave up on it",
            "robot (odometry)",
            "goal",
        ],
    ),
    "detection": (
        _detection,
        ["outline of hole 1 (reported polygon on the floor)", "measured length 2.00 m", "measured width 0.50 m"],
    ),
}


@pytest.mark.parametrize("name", sorted(PICTURES))
def test_the_picture_matches_its_golden_image(name: str, tmp_path: Path) -> None:
    draw, _ = PICTURES[name]
    actual = tmp_path / f"{name}.png"
    save_figure(draw(), actual)
    golden = GOLDEN / f"{name}.png"
    if os.environ.get(UPDATE_ENV):
        golden.write_bytes(actual.read_bytes())
    assert golden.exists(), f"no golden {golden.name}; run with {UPDATE_ENV}=1 and look at it"
    problem = compare_images(str(golden), str(actual), tol=RMS_TOLERANCE)
    assert problem is None, f"{name}.png differs from its golden image (if on purpose: {UPDATE_ENV}=1): {problem}"


@pytest.mark.parametrize("name", sorted(PICTURES))
def test_the_legend_explains_every_colour_drawn(name: str) -> None:
    draw, expected = PICTURES[name]
    assert legend_labels(draw()) == expected


@pytest.mark.parametrize("name", ["plan", "run", "candidates"])
def test_map_pictures_have_metre_axes_a_scale_bar_and_a_title(name: str) -> None:
    figure = PICTURES[name][0]()
    ax = figure.axes[0]
    assert (ax.get_xlabel(), ax.get_ylabel()) == ("x [m]", "y [m]")
    assert ax.get_xlim() == (0.0, 12.0) and ax.get_ylim() == (0.0, 8.0)
    bars = [child for child in ax.get_children() if isinstance(child, AnchoredSizeBar)]
    assert [bar.txt_label.get_text() for bar in bars] == ["2 m"]
    title = ax.get_title(loc="left")
    assert title.startswith("damaged_building: ") and " t = " in title


def test_candidate_boxes_are_labelled_with_their_verdicts() -> None:
    figure = _candidates()
    labels = {t.get_text() for t in figure.axes[0].texts}
    assert labels == {"#1 target", "#2 rejected", "#3 rejected", "#4 excluded", "#5 suitable"}
    listed = "\n".join(t.get_text() for t in figure.texts)  # beside the map, with the reasons
    assert "#2 rejected: too_short, too_narrow, too_thick, too_heavy\n#3 rejected: not_flat" in listed


def test_detection_title_gives_the_measured_size() -> None:
    title = _detection().axes[0].get_title(loc="left")
    assert "hole 1 first reported" in title and "measured 2.00 m x 0.50 m" in title and "t = 38.4 s" in title


def test_the_obstruction_rectangle_is_measured_along_its_long_side() -> None:
    length, width, corners = obstruction_rectangle(inputs.HOLE)
    assert (length, width) == pytest.approx((2.0, 0.5), abs=1e-5)
    assert abs(corners[1] - corners[0]).max() == pytest.approx(2.0, abs=1e-5)


@pytest.mark.parametrize(("span", "bar"), [(12.0, 2.0), (30.0, 5.0), (4.0, 1.0), (1.0, 0.2)])
def test_the_scale_bar_is_a_round_length(span: float, bar: float) -> None:
    assert scale_bar_length(span) == pytest.approx(bar)


def test_write_pictures_writes_every_picture_there_is_material_for(tmp_path: Path) -> None:
    recorder = inputs.recorder()
    recorder.first_detection = inputs.detection_snapshot()
    written = write_pictures(tmp_path, recorder, inputs.costmap(), inputs.GOAL, 1, inputs.SCENARIO, 120.0)
    assert written == {name: f"{name}.png" for name in ("detection", "plan", "run", "candidates")}
    for name in written.values():
        assert (tmp_path / name).read_bytes().startswith(b"\x89PNG")
