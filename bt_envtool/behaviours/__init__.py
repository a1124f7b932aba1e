"""Thin py_trees adapters between the blackboard and the skills (see ``shared/STYLE.md``).

Every behaviour reads its declared inputs, starts or polls one skill, writes the result
or an error code, and returns a status. Keys: :mod:`bt_envtool.behaviours.keys`.
"""
