"""Error codes: one enum, documented, the only spelling of a code in the sources, and the
same strings in the report as before it existed."""

from __future__ import annotations

import ast
import json
from pathlib import Path

import pytest

from bt_envtool import errors
from bt_envtool.behaviours import keys
from bt_envtool.behaviours.tool_use import FINAL_CODES
from bt_envtool.errors import ErrorCode, SkillError

REPO = Path(__file__).resolve().parents[1]
SOURCE_DIRS = ("bt_envtool", "trees", "sim_sapien")

# The strings reports, logs and recovery conditions used before the enum: they must not change.
REPORTED_STRINGS = {
    "skill_error",
    "planning_error",
    "start_occupied",
    "goal_occupied",
    "no_path_found",
    "obstacles_block_the_way",
    "planning_timeout",
    "manipulation_error",
    "invalid_candidate",
    "ik_failed",
    "arm_planning_failed",
    "grasp_failed",
    "object_slipped",
    "drop_misplaced",
    "unreachable_drop_pose",
    "manipulation_timeout",
    "no_goal",
    "no_path",
    "path_blocked",
    "exploration_exhausted",
    "no_waypoint",
    "waypoint_unreachable",
    "tool_use_attempts_exhausted",
    "no_obstruction",
    "unknown_obstruction",
    "affordance_failed",
    "query_unsatisfiable",
    "no_placement",
    "no_suitable_candidate",
    "no_target",
    "no_held_object",
    "unreachable_goal",
    "no_carry_route",
    "obstruction_grew",
}


def _source_files() -> list[Path]:
    return sorted(p for d in SOURCE_DIRS for p in (REPO / d).rglob("*.py"))


def _string_literals(tree: ast.AST) -> list[ast.Constant]:
    """String constants that are not docstrings (nor other bare string statements) nor the
    value of a keyword argument other than ``code`` (``reason="no_path"`` is a detail)."""
    skipped = {
        id(node.value)
        for node in ast.walk(tree)
        if isinstance(node, ast.Expr) and isinstance(node.value, ast.Constant) and isinstance(node.value.value, str)
    }
    skipped |= {id(node.value) for node in ast.walk(tree) if isinstance(node, ast.keyword) and node.arg != "code"}
    return [
        node
        for node in ast.walk(tree)
        if isinstance(node, ast.Constant) and isinstance(node.value, str) and id(node) not in skipped
    ]


def test_the_codes_keep_the_strings_reports_show() -> None:
    assert {code.value for code in ErrorCode} == REPORTED_STRINGS
    assert json.dumps({"code": ErrorCode.NO_PATH_FOUND}) == '{"code": "no_path_found"}'
    assert f"{ErrorCode.OBJECT_SLIPPED}: it slid" == "object_slipped: it slid"


def test_every_code_is_documented_in_the_enum_docstring() -> None:
    doc = ErrorCode.__doc__ or ""
    undocumented = [code.value for code in ErrorCode if f"``{code.value}``" not in doc]
    assert undocumented == []


def test_every_skill_error_names_its_own_code() -> None:
    classes = [c for c in vars(errors).values() if isinstance(c, type) and issubclass(c, SkillError)]
    assert len(classes) > 10
    for cls in classes:
        assert isinstance(cls.code, ErrorCode), cls.__name__
    codes = [cls.code for cls in classes]
    assert len(codes) == len(set(codes)), "two SkillError classes share a code"


def test_recovery_sets_hold_error_codes() -> None:
    assert keys.INFEASIBLE_CODES <= FINAL_CODES
    assert all(isinstance(code, ErrorCode) for code in FINAL_CODES)


@pytest.mark.parametrize("path", _source_files(), ids=lambda p: str(p.relative_to(REPO)))
def test_no_error_code_is_spelled_as_a_bare_string(path: Path) -> None:
    """Codes are ``ErrorCode`` members everywhere: no ``fail("...")`` with a literal, and
    no string literal (outside docstrings and the enum itself) that spells a code."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    enum_body: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ClassDef) and node.name == "ErrorCode":
            enum_body |= {id(n) for n in ast.walk(node)}
    problems = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and node.args:
            func = node.func
            name = func.attr if isinstance(func, ast.Attribute) else getattr(func, "id", None)
            first = node.args[0]
            if name == "fail" and isinstance(first, ast.Constant) and isinstance(first.value, str):
                problems.append(f"line {node.lineno}: fail({first.value!r}, ...)")
    for const in _string_literals(tree):
        if const.value in REPORTED_STRINGS and id(const) not in enum_body:
            problems.append(f"line {const.lineno}: {const.value!r} (use ErrorCode)")
    assert problems == []
