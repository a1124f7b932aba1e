"""The documented Python entry point, bt_envtool.run_episode, without running an episode."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

import bt_envtool
from bt_envtool.errors import UserInputError

REPO = Path(__file__).resolve().parents[2]


def test_importing_the_package_and_naming_the_entry_point_imports_no_simulator() -> None:
    code = (
        "import sys, bt_envtool\n"
        "assert callable(bt_envtool.run_episode)\n"
        "from bt_envtool import run_episode\n"
        "heavy = [m for m in ('sapien', 'ray', 'py_trees', 'bt_envtool.app.run') if m in sys.modules]\n"
        "print(heavy)\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "[]"


def test_an_unknown_option_or_scenario_is_a_user_input_error() -> None:
    with pytest.raises(UserInputError, match="unexpected keyword argument 'colour'"):
        bt_envtool.run_episode("open_corridor", colour="red")
    with pytest.raises(UserInputError, match="unknown scenario"):
        bt_envtool.run_episode("no_such_building")


def test_an_unknown_attribute_still_raises() -> None:
    with pytest.raises(AttributeError, match="no attribute 'walk'"):
        bt_envtool.walk  # noqa: B018
