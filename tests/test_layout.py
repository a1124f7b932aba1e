"""The package's shape, read from the sources (ast, nothing imported): imports point one
way and modules and functions stay small.

(a) Imports, over every module of ``bt_envtool/``, ``trees/`` and ``sim_sapien/`` (every
    ``import`` statement counts: at the top, inside functions, under ``TYPE_CHECKING``):

    * no import cycle between modules;
    * no module under ``bt_envtool/skills/`` imports ``py_trees`` or ``sapien``, and nothing
      outside ``sim_sapien/`` imports ``sapien``;
    * skills import only skills and the ``bt_envtool`` top-level modules they build on
      (:data:`SKILL_BASE_MODULES`), never behaviours, services, the app, trees or the
      simulator; behaviours and trees never import the app or the simulator, and the
      simulator never imports behaviours, services, trees or the app
      (:data:`FORBIDDEN_IMPORTS`);
    * the skills subpackages import one way, ``map <- perception <- {navigation,
      manipulation} <- affordance``: navigation and manipulation never import each other,
      affordance may import navigation and perception (:data:`SKILL_ORDER`).

(b) Sizes: a module holds at most :data:`MAX_MODULE_LINES` lines; a function (or method)
    at most :data:`MAX_FUNCTION_LINES` lines, unless its docstring contains the phrase
    "one piece" (and says there why it must be one piece).

Known offenders, being split on other branches, are listed in the allow-lists below so that
this test passes meanwhile; an entry that no longer offends fails the test until removed.
"""

from __future__ import annotations

import ast
from collections.abc import Iterator
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PACKAGES = ("bt_envtool", "trees", "sim_sapien")
MAX_MODULE_LINES = 450
MAX_FUNCTION_LINES = 80
ONE_PIECE = "one piece"

# The bt_envtool top-level modules a skill may build on (plain types, geometry, errors).
SKILL_BASE_MODULES = frozenset(
    {
        "bt_envtool",
        "bt_envtool.errors",
        "bt_envtool.geometry",
        "bt_envtool.robot",
        "bt_envtool.robot_model",
        "bt_envtool.scenario",
    }
)
# Which skills subpackages each one may import (itself included).
SKILL_ORDER: dict[str, frozenset[str]] = {
    "map": frozenset({"map"}),
    "perception": frozenset({"map", "perception"}),
    "navigation": frozenset({"map", "perception", "navigation"}),
    "manipulation": frozenset({"map", "perception", "manipulation"}),
    "affordance": frozenset({"map", "perception", "navigation", "affordance"}),
}

# Layers above may import layers below, never the reverse (prefixes of dotted module names).
FORBIDDEN_IMPORTS: dict[str, tuple[str, ...]] = {
    "bt_envtool.behaviours": ("bt_envtool.app", "bt_envtool.cli", "trees", "sim_sapien"),
    "trees": ("bt_envtool.app", "bt_envtool.cli", "sim_sapien"),
    "sim_sapien": ("bt_envtool.behaviours", "bt_envtool.app", "bt_envtool.cli", "bt_envtool.services", "trees"),
}


@dataclass(frozen=True)
class Module:
    name: str  # dotted, e.g. bt_envtool.skills.map.grid
    path: Path
    tree: ast.Module
    lines: int

    @property
    def rel(self) -> str:
        return self.path.relative_to(REPO).as_posix()


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(REPO).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


@cache
def modules() -> dict[str, Module]:
    out = {}
    for package in PACKAGES:
        for path in sorted((REPO / package).rglob("*.py")):
            text = path.read_text(encoding="utf-8")
            name = _module_name(path)
            out[name] = Module(name, path, ast.parse(text, filename=str(path)), len(text.splitlines()))
    return out


def _is_package(module: Module) -> bool:
    return module.path.name == "__init__.py"


def imported_names(module: Module) -> Iterator[str]:
    """Every dotted name an import statement of ``module`` names: ``import a.b`` gives
    ``a.b``; ``from a import b`` gives ``a.b`` (a submodule or a name in ``a``)."""
    for node in ast.walk(module.tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield alias.name
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                package = module.name if _is_package(module) else module.name.rpartition(".")[0]
                for _ in range(node.level - 1):
                    package = package.rpartition(".")[0]
                base = f"{package}.{node.module}" if node.module else package
            else:
                base = node.module or ""
            yield base
            for alias in node.names:
                yield f"{base}.{alias.name}"


def internal_imports(module: Module) -> set[str]:
    """The modules of this repository that ``module`` imports (the deepest existing module
    for each imported name), itself excluded."""
    known = modules()
    out = set()
    for name in imported_names(module):
        while name and name not in known:
            name = name.rpartition(".")[0]
        if name and name != module.name:
            out.add(name)
    return out


def import_graph() -> dict[str, set[str]]:
    return {name: internal_imports(m) for name, m in modules().items()}


def import_cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                out.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def _skill_subpackage(name: str) -> str | None:
    parts = name.split(".")
    return parts[2] if len(parts) > 2 and parts[:2] == ["bt_envtool", "skills"] else None


# --- (a) imports -----------------------------------------------------------------------------
def test_the_walk_sees_the_layers() -> None:
    found = modules()
    for name in ("bt_envtool.errors", "bt_envtool.skills.map.grid", "bt_envtool.app.run", "trees.escape"):
        assert name in found
    graph = import_graph()
    assert "bt_envtool.app.tree_loading" in graph["bt_envtool.app.views"]
    assert "bt_envtool.skills.map.costmap" in graph["bt_envtool.behaviours.sensing"]


def test_no_import_cycle() -> None:
    assert import_cycles(import_graph()) == []


def test_the_cycle_finder_finds_a_cycle() -> None:
    assert import_cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_skills_never_import_py_trees_or_sapien() -> None:
    offenders = [
        f"{m.rel}: {name}"
        for m in modules().values()
        if _skill_subpackage(m.name) is not None or m.name == "bt_envtool.skills"
        for name in imported_names(m)
        if name.split(".")[0] in ("py_trees", "sapien")
    ]
    assert offenders == []


def test_only_sim_sapien_imports_sapien() -> None:
    offenders = [
        f"{m.rel}: {name}"
        for m in modules().values()
        if not m.name.startswith("sim_sapien")
        for name in imported_names(m)
        if name.split(".")[0] == "sapien"
    ]
    assert offenders == []


def test_skills_import_only_skills_and_their_base_modules() -> None:
    offenders = [
        f"{name} -> {target}"
        for name, targets in import_graph().items()
        if name.startswith("bt_envtool.skills")
        for target in sorted(targets)
        if not target.startswith("bt_envtool.skills") and target not in SKILL_BASE_MODULES
    ]
    assert offenders == []


def _under(name: str, prefix: str) -> bool:
    return name == prefix or name.startswith(prefix + ".")


def test_layers_import_downwards() -> None:
    offenders = [
        f"{name} -> {target}"
        for name, targets in import_graph().items()
        for layer, forbidden in FORBIDDEN_IMPORTS.items()
        if _under(name, layer)
        for target in sorted(targets)
        if any(_under(target, f) for f in forbidden)
    ]
    assert offenders == []


def test_skills_subpackages_import_one_way() -> None:
    violations = set()
    for name, targets in import_graph().items():
        own = _skill_subpackage(name)
        if own is None:
            continue
        assert own in SKILL_ORDER, f"{name}: skills subpackage {own!r} is not in SKILL_ORDER"
        for target in targets:
            theirs = _skill_subpackage(target)
            if theirs is not None and theirs not in SKILL_ORDER[own]:
                violations.add(f"{name} -> {target}")
    assert not violations, f"against the order {SKILL_ORDER}: {sorted(violations)}"


# --- (b) sizes -------------------------------------------------------------------------------
def _functions(tree: ast.AST, prefix: str = "") -> Iterator[tuple[str, ast.FunctionDef | ast.AsyncFunctionDef]]:
    for node in ast.iter_child_nodes(tree):
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
            yield prefix + node.name, node
            yield from _functions(node, f"{prefix}{node.name}.")
        elif isinstance(node, ast.ClassDef):
            yield from _functions(node, f"{prefix}{node.name}.")
        else:
            yield from _functions(node, prefix)


def long_modules() -> set[str]:
    return {m.rel for m in modules().values() if m.lines > MAX_MODULE_LINES}


def functions_too_long(rel: str, tree: ast.AST) -> set[str]:
    """``rel::Qual.name`` of each function over the limit whose docstring does not say
    it is one piece."""
    out = set()
    for qualname, node in _functions(tree):
        length = (node.end_lineno or node.lineno) - node.lineno + 1
        if length > MAX_FUNCTION_LINES and ONE_PIECE not in (ast.get_docstring(node) or ""):
            out.add(f"{rel}::{qualname}")
    return out


def long_functions() -> set[str]:
    return set().union(*(functions_too_long(m.rel, m.tree) for m in modules().values()))


def test_modules_stay_small() -> None:
    found = sorted(long_modules())
    assert not found, f"over {MAX_MODULE_LINES} lines, split by concept: {found}"


def test_functions_stay_small_unless_they_say_why() -> None:
    found = sorted(long_functions())
    assert not found, f"over {MAX_FUNCTION_LINES} lines, split or say in the docstring why it is {ONE_PIECE}: {found}"


@pytest.mark.parametrize(
    ("statements", "doc", "flagged"),
    [(85, "", True), (85, "Kept as one piece: the steps share one state.", False), (70, "", False)],
)
def test_the_size_check_counts_methods_and_reads_their_docstring(statements: int, doc: str, flagged: bool) -> None:
    body = "\n".join(f"        x{i} = {i}" for i in range(statements))
    tree = ast.parse(f'class C:\n    def f(self):\n        """{doc}"""\n{body}\n')
    assert functions_too_long("m.py", tree) == ({"m.py::C.f"} if flagged else set())
