"""The escape tree as ``bt-envtool tree --format unicode`` draws it, against a golden file,
so the drawing the docs point to never drifts from the code.

After a deliberate change of the tree, regenerate the golden file and review its diff::

    BT_ENVTOOL_UPDATE_GOLDEN=1 .venv/bin/python -m pytest tests/trees/test_tree_drawing.py

(or ``bt-envtool tree --format unicode > tests/trees/golden/escape_tree.txt``).
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from bt_envtool.app.views import draw_tree
from bt_envtool.cli import main

GOLDEN = Path(__file__).resolve().parent / "golden" / "escape_tree.txt"
UPDATE_ENV = "BT_ENVTOOL_UPDATE_GOLDEN"


def test_the_escape_tree_matches_its_golden_drawing() -> None:
    drawn = draw_tree("trees.escape:create_root", "unicode", None)
    assert drawn is not None
    if os.environ.get(UPDATE_ENV):
        GOLDEN.write_text(drawn, encoding="utf-8")
    expected = GOLDEN.read_text(encoding="utf-8")
    assert drawn == expected, (
        f"the escape tree changed; if on purpose, rerun with {UPDATE_ENV}=1 and review the diff of {GOLDEN.name}"
    )


def test_the_cli_draws_the_golden_tree(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["tree", "--format", "unicode"]) == 0
    assert capsys.readouterr().out == GOLDEN.read_text(encoding="utf-8")
