"""``bt-envtool --version`` reports the installed package's version, the one in
pyproject.toml, and CHANGELOG.md has a section for it."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from importlib.metadata import version
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def _project_version() -> str:
    """``version`` in pyproject.toml (its only top-level ``version =`` line)."""
    found = re.findall(r'^version = "([^"]+)"$', (REPO / "pyproject.toml").read_text(), flags=re.MULTILINE)
    assert len(found) == 1
    return str(found[0])


def test_version_flag_prints_the_package_version() -> None:
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    result = subprocess.run(
        [sys.executable, "-m", "bt_envtool.cli", "--version"], env=env, capture_output=True, text=True, timeout=60
    )
    assert result.returncode == 0
    assert result.stdout == f"bt-envtool {version('bt-envtool')}\n"
    # The installed metadata is the project's (scripts/setup.sh reinstalls when pyproject.toml changes).
    assert version("bt-envtool") == _project_version()


def test_changelog_has_a_section_for_the_version() -> None:
    headings = [line for line in (REPO / "CHANGELOG.md").read_text().splitlines() if line.startswith("## ")]
    assert headings[0] == "## Unreleased"
    assert any(heading.startswith(f"## {_project_version()} ") for heading in headings)
