"""The run report's ``failure`` field, read from the blackboard as DeclareInfeasible left it."""

from __future__ import annotations

import py_trees
from py_trees.common import Access

from bt_envtool.app.report import RunRecorder, failure_section
from bt_envtool.batch.failures import FailureClass, classify
from bt_envtool.behaviours import keys


def _blackboard(**values: object) -> RunRecorder:
    client = py_trees.blackboard.Client(name="test")
    for key, value in values.items():
        client.register_key(key=key, access=Access.WRITE)
        client.set(key, value)
    recorder = RunRecorder()
    recorder.attach()
    return recorder


def test_a_coded_failure_names_the_behaviour_and_code() -> None:
    error = keys.TaskError(code="no_path_found", message="no way through", source="PlanCarry", tick=40)
    recorder = _blackboard(**{keys.OUTCOME: "error", keys.ERROR: error, keys.TICK: 41, keys.ATTEMPT_TICK: 30})
    failure = failure_section("error", recorder)
    assert failure == {"behaviour": "PlanCarry", "code": "no_path_found"}
    report = {"outcome": "error", "reason": "PlanCarry failed with no_path_found: no way through", "failure": failure}
    assert classify(report) == FailureClass("no_path_found", "PlanCarry")


def test_a_stale_error_or_an_outcome_the_runner_decided_gives_no_failure_field() -> None:
    old = keys.TaskError(code="grasp_failed", message="slipped", source="Grasp", tick=5)
    recorder = _blackboard(**{keys.OUTCOME: "error", keys.ERROR: old, keys.TICK: 90, keys.ATTEMPT_TICK: 60})
    assert failure_section("error", recorder) is None  # the error predates the attempt that failed
    assert failure_section("fell", recorder) is None  # the tree did not end this run
    assert failure_section("reached_goal", recorder) is None
