"""Fault specs: every form reads into what it says, a malformed one is one sentence (and
exit code 2 on the command line), and a scenario's ``faults:`` list is checked with the
field path named; files without it mean what they meant."""

from __future__ import annotations

import copy
from typing import Any

import pytest

from bt_envtool.cli import EXIT_BAD_INPUT, main
from bt_envtool.errors import ScenarioError, UserInputError
from bt_envtool.faults import STALL_DURATION_S, FaultSpec, FaultSpecError, parse_fault
from bt_envtool.scenario_loader import parse_scenario
from tests.test_scenario_loader import MINIMAL


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("slip@carry", FaultSpec("slip")),
        ("nudge@drop", FaultSpec("nudge")),
        ("frames:0.3", FaultSpec("frames", share=0.3)),
        ("frames:1", FaultSpec("frames", share=1.0)),
        ("blackout@12:5.5", FaultSpec("blackout", start_s=12.0, duration_s=5.5)),
        ("stall@dock", FaultSpec("stall", duration_s=STALL_DURATION_S)),
        ("crate@path", FaultSpec("crate")),
        ("  crate@path ", FaultSpec("crate")),
    ],
)
def test_every_form_reads_into_what_it_says_and_prints_back(text: str, expected: FaultSpec) -> None:
    spec = parse_fault(text)
    assert spec == expected
    assert parse_fault(str(spec)) == spec


@pytest.mark.parametrize(
    ("text", "fragment"),
    [
        ("slp@carry", "unknown fault 'slp@carry' (faults: slip@carry, nudge@drop, frames:P, blackout@T:D"),
        ("slip", "slip is written slip@carry"),
        ("slip@drop", "slip is written slip@carry"),
        ("frames", "it is written frames:P"),
        ("frames:0", "must lie in (0, 1], got 0"),
        ("frames:1.5", "must lie in (0, 1], got 1.5"),
        ("frames:lots", "must be a number, got 'lots'"),
        ("frames:inf", "must be finite"),
        ("blackout@10", "a blackout is written blackout@T:D"),
        ("blackout@-1:5", "needs T >= 0 and D > 0 seconds, got T -1, D 5"),
        ("blackout@1:0", "needs T >= 0 and D > 0 seconds"),
        ("", "unknown fault ''"),
    ],
)
def test_a_malformed_spec_is_one_sentence(text: str, fragment: str) -> None:
    with pytest.raises(FaultSpecError) as err:
        parse_fault(text)
    message = str(err.value)
    assert fragment in message and "\n" not in message
    assert isinstance(err.value, UserInputError)


def test_a_malformed_fault_flag_exits_2_with_one_sentence(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as stop:
        main(["run", "open_corridor", "--fault", "crate@path", "--fault", "blackout@3"])
    assert stop.value.code == EXIT_BAD_INPUT
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [
        "bt-envtool: error: argument --fault: fault 'blackout@3': a blackout is written blackout@T:D "
        "(start T and duration D in s)"
    ]


def _with_faults(value: object) -> dict[str, Any]:
    data = copy.deepcopy(MINIMAL)
    data["faults"] = value
    return data


def test_a_scenario_lists_its_faults_and_a_file_without_them_has_none() -> None:
    scenario = parse_scenario(_with_faults(["slip@carry", "frames:0.3", "blackout@20:4"]), "s.yaml")
    assert [str(f) for f in scenario.faults] == ["slip@carry", "frames:0.3", "blackout@20:4"]
    assert parse_scenario(copy.deepcopy(MINIMAL), "m.yaml").faults == ()
    assert parse_scenario(_with_faults([]), "e.yaml").faults == ()


@pytest.mark.parametrize(
    ("value", "field", "fragment"),
    [
        (["slip@carry", "frames:2"], "faults[1]", "the share of frames lost P must lie in (0, 1], got 2"),
        (["crate@path", 3], "faults[1]", "must be a fault spec string such as slip@carry, got 3"),
        ("slip@carry", "faults", "must be a list of fault specs"),
        ([{"slip": "carry"}], "faults[0]", "must be a fault spec string"),
    ],
)
def test_a_bad_faults_field_names_its_path(value: object, field: str, fragment: str) -> None:
    with pytest.raises(ScenarioError) as err:
        parse_scenario(_with_faults(value), "bad.yaml")
    assert err.value.field == field
    assert fragment in err.value.problem
    assert str(err.value).startswith(f"bad.yaml: {field}: ")
