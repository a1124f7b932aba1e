"""Candidate verdicts as candidates.png and the recording show them."""

from __future__ import annotations

import py_trees
from py_trees.common import Access

from bt_envtool.app.candidate_verdicts import judge_candidates
from bt_envtool.app.report import RunRecorder
from bt_envtool.behaviours import keys
from tests.app import picture_inputs as inputs


def test_each_candidate_gets_the_verdict_the_tree_would_give() -> None:
    verdicts = {v.candidate_id: v for v in judge_candidates(inputs.candidates(), inputs.query(), 1, {4})}
    assert {cid: v.verdict for cid, v in verdicts.items()} == {
        1: "target",
        2: "rejected",
        3: "rejected",
        4: "excluded",
        5: "suitable",
    }
    assert verdicts[2].reasons == ("too_short", "too_narrow", "too_thick", "too_heavy")
    assert "top residual 20.0 mm RMS, over the 10.0 mm" in verdicts[3].detail
    assert verdicts[5].label == "#5 suitable" and verdicts[5].detail.startswith("cost ")


def test_without_a_query_nothing_is_judged_but_exclusions_stand() -> None:
    verdicts = judge_candidates(inputs.candidates(), None, None, {4})
    assert [v.verdict for v in verdicts] == ["not judged", "not judged", "not judged", "excluded", "not judged"]


def test_the_run_recorder_keeps_the_latest_verdicts_judged_against_a_query() -> None:
    writer = py_trees.blackboard.Client(name="test_writer")
    for key in (keys.CANDIDATES, keys.CANDIDATES_VERSION, keys.QUERY, keys.TARGET, keys.EXCLUDED_CANDIDATES):
        writer.register_key(key=key, access=Access.WRITE)
    candidates = inputs.candidates()
    writer.set(keys.CANDIDATES, candidates)
    writer.set(keys.CANDIDATES_VERSION, 1)
    recorder = RunRecorder()
    recorder.attach()
    recorder.after_tick(1.0)
    assert recorder.candidate_verdicts is not None and recorder.candidate_verdicts.query is None
    writer.set(keys.QUERY, inputs.query())
    writer.set(keys.TARGET, candidates[0])
    recorder.after_tick(2.0)
    writer.set(keys.CANDIDATES, candidates[1:])  # the target is carried away: out of sight
    writer.set(keys.CANDIDATES_VERSION, 2)
    recorder.after_tick(3.0)
    snapshot = recorder.candidate_verdicts
    assert snapshot is not None and snapshot.stamp == 2.0  # the decision is what candidates.png shows
    assert [v.verdict for v in snapshot.verdicts][:2] == ["target", "rejected"]
    writer.set(keys.QUERY, None)
    writer.set(keys.TARGET, None)
    recorder.after_tick(4.0)
    assert recorder.candidate_verdicts is snapshot
