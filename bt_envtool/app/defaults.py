"""The defaults of a run, in one light module (the CLI imports it without loading the
simulator or py_trees)."""

from __future__ import annotations

DEFAULT_SCENARIO = "damaged_building"  # what `bt-envtool run` / `make run` runs
DEFAULT_TREE = "trees.escape:create_root"  # the paper's flowchart
DEFAULT_TIME_LIMIT_S = 900.0  # [s] of simulated time, then outcome timeout
