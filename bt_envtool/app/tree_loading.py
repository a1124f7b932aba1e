"""Resolving ``--tree MODULE:FUNCTION`` and building the tree it names.

A tree module exposes ``create_root(**params) -> py_trees.behaviour.Behaviour`` (see
:mod:`trees`); building one needs no simulator, so ``bt-envtool tree`` draws it and the
runner builds it before the world. Every mistake in the spec or the parameters is a
:class:`~bt_envtool.errors.UserInputError` in one sentence.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import Any

from py_trees.behaviour import Behaviour

from bt_envtool.app.defaults import DEFAULT_TREE
from bt_envtool.errors import UserInputError


def load_tree_factory(spec: str) -> Callable[..., Behaviour]:
    """The function named by ``MODULE:FUNCTION``, or :class:`UserInputError` in one sentence."""
    module_name, sep, function_name = spec.partition(":")
    if not sep or not module_name or not function_name:
        raise UserInputError(f"--tree must look like MODULE:FUNCTION (e.g. {DEFAULT_TREE}), got {spec!r}")
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        raise UserInputError(f"--tree {spec}: cannot import module {module_name!r} ({exc})") from exc
    factory = getattr(module, function_name, None)
    if not callable(factory):
        raise UserInputError(f"--tree {spec}: module {module_name!r} has no function {function_name!r}")
    return factory  # type: ignore[no-any-return]


def build_tree(spec: str = DEFAULT_TREE, params: dict[str, Any] | None = None) -> Behaviour:
    """Call the tree function; bad parameters or a result that is not a behaviour are
    user input errors."""
    factory = load_tree_factory(spec)
    try:
        root = factory(**(params or {}))
    except TypeError as exc:
        raise UserInputError(f"--tree {spec}: {exc}") from exc
    if not isinstance(root, Behaviour):
        raise UserInputError(f"--tree {spec} returned {type(root).__name__}, not a py_trees behaviour")
    return root
