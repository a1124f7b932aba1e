"""Behaviour trees: each module exposes ``create_root(**params) -> py_trees.behaviour.Behaviour``
(``bt-envtool run --tree MODULE:FUNCTION`` builds one with :func:`bt_envtool.app.tree_loading.build_tree`)."""
