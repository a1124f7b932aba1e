"""The escape tree drawn as a picture the py_trees way: ``bt-envtool tree --format svg|png``
and py_trees' own ``py-trees-render``. Both need Graphviz's ``dot``, which
scripts/setup.sh installs (scripts/install_graphviz.sh)."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
from PIL import Image

from trees.escape import create_root

REPO = Path(__file__).resolve().parents[1]
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
SVG_NS = "{http://www.w3.org/2000/svg}"

pytestmark = pytest.mark.skipif(
    shutil.which("dot") is None,
    reason="Graphviz's `dot` is not installed; scripts/setup.sh installs it (scripts/install_graphviz.sh)",
)


def _run(cmd: list[str], cwd: Path) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    return subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, check=True, timeout=120)


def _bt_envtool(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return _run([sys.executable, "-m", "bt_envtool.cli", *args], cwd)


def _node_names() -> set[str]:
    return {node.name for node in create_root().iterate()}


def _svg_labels(path: Path) -> list[str]:
    """The text of every label in the SVG (dot writes one <text> per node label)."""
    root = ET.parse(path).getroot()
    assert root.tag == f"{SVG_NS}svg"
    return [text.text or "" for text in root.iter(f"{SVG_NS}text")]


def _missing_nodes(labels: list[str]) -> set[str]:
    """Tree nodes without a label; py_trees prefixes some labels with a symbol (Ⓜ)."""
    return {name for name in _node_names() if not any(lab == name or lab.endswith(" " + name) for lab in labels)}


def _svg_size_pt(path: Path) -> tuple[float, float]:
    root = ET.parse(path).getroot()
    return float(root.attrib["width"].removesuffix("pt")), float(root.attrib["height"].removesuffix("pt"))


def test_bt_envtool_tree_svg_labels_every_node(tmp_path: Path) -> None:
    out = tmp_path / "pictures" / "escape.svg"
    result = _bt_envtool("tree", "--format", "svg", "--out", str(out), cwd=tmp_path)
    assert result.stdout.strip() == str(out)
    labels = _svg_labels(out)
    assert len(_node_names()) > 50
    assert _missing_nodes(labels) == set()


def test_bt_envtool_tree_png_is_a_readable_picture(tmp_path: Path) -> None:
    png, svg = tmp_path / "escape.png", tmp_path / "escape.svg"
    _bt_envtool("tree", "--format", "png", "--out", str(png), cwd=tmp_path)
    _bt_envtool("tree", "--format", "svg", "--out", str(svg), cwd=tmp_path)
    assert png.read_bytes()[:8] == PNG_SIGNATURE
    with Image.open(png) as image:
        image.load()
        width, height = image.size
    # Big enough to read some 60 nodes at dot's 9 pt labels, not a thumbnail.
    assert width >= 1000 and height >= 400
    # The same drawing as the SVG.
    svg_width, svg_height = _svg_size_pt(svg)
    assert width / height == pytest.approx(svg_width / svg_height, rel=0.01)


def test_py_trees_render_draws_the_escape_tree(tmp_path: Path) -> None:
    render = Path(sys.executable).with_name("py-trees-render")
    result = _run([str(render), "trees.escape.create_root"], cwd=tmp_path)
    files = {path.name for path in tmp_path.iterdir()}
    assert files == {"escape.dot", "escape.png", "escape.svg"}, result.stdout
    assert (tmp_path / "escape.png").read_bytes()[:8] == PNG_SIGNATURE
    assert _missing_nodes(_svg_labels(tmp_path / "escape.svg")) == set()
