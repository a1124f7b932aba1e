"""benchmarks/episode.py's per-frame figures from a run report's timings section."""

from __future__ import annotations

from benchmarks.episode import frame_figures


def test_frame_figures_add_capture_and_perception_medians_in_ms() -> None:
    timings = {
        "frame_capture": {"count": 10, "median_s": 0.081},
        "depth_filter": {"count": 10, "median_s": 0.008},
        "frame_points": {"count": 10, "median_s": 0.003},
        "scanned_space": {"count": 10, "median_s": 0.004},
        "obstruction_detection": {"count": 10, "median_s": 0.002},
        "candidate_evaluation": {"count": 9, "median_s": 0.0025},
        "relaxed_planning_open": {"count": 3, "median_s": 0.5},  # not a per-frame part
        "grasp_planning": {"count": 0},
    }
    got = frame_figures(timings)
    assert got["perception_ms_median"] == 11.5
    assert got["frame_ms_median"] == 100.5
    assert set(got["frame_parts_ms"]) == {
        "frame_capture",
        "depth_filter",
        "frame_points",
        "scanned_space",
        "obstruction_detection",
        "candidate_evaluation",
    }


def test_parts_a_run_never_timed_are_left_out() -> None:
    got = frame_figures({"frame_capture": {"count": 4, "median_s": 0.03}, "scanned_space": {"count": 0}})
    assert got == {"frame_ms_median": 30.0, "perception_ms_median": 0.0, "frame_parts_ms": {"frame_capture": 30.0}}
