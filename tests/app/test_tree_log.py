"""``OUT/tree.log``: every snapshot the live tree view prints, with its simulated time, so
the tree's history can be read after a run (the whole-run check is in
tests/e2e/test_run_outputs.py)."""

from __future__ import annotations

import io

import py_trees
from py_trees.common import Status

from bt_envtool.app.views import TreeSnapshots

R, S = Status.RUNNING, Status.SUCCESS


def _tick(snapshots: TreeSnapshots, statuses: list[Status]) -> None:
    root = py_trees.composites.Sequence("Root", memory=False)
    root.add_child(py_trees.behaviours.StatusQueue("Leaf", queue=statuses, eventually=S))
    tree = py_trees.trees.BehaviourTree(root)
    tree.add_visitor(snapshots.visitor)
    tree.add_post_tick_handler(snapshots)
    for _ in range(len(statuses)):
        tree.tick()


def test_the_log_gets_every_snapshot_the_live_view_prints() -> None:
    live, log = io.StringIO(), io.StringIO()
    clock = iter([0.0, 0.05, 0.10, 0.15])
    _tick(TreeSnapshots(live, "ascii", lambda: next(clock), log), [R, R, R, S])
    assert log.getvalue() == live.getvalue()
    assert log.getvalue().count("--- t = ") == 2  # running at 0.00 s, success at 0.05 s
    assert log.getvalue().startswith("--- t = 0.00 s ---\n[-] Root [*]\n    --> Leaf [*]")
    assert "--- t = 0.05 s ---\n" in log.getvalue() and "✓" not in log.getvalue()  # ascii, as the live view


def test_with_the_live_view_off_the_log_still_gets_the_history_in_unicode() -> None:
    live, log = io.StringIO(), io.StringIO()
    snapshots = TreeSnapshots(live, "none", lambda: 2.5, log)
    _tick(snapshots, [R, S])
    assert live.getvalue() == ""
    assert snapshots.printed == 2
    assert log.getvalue().startswith("--- t = 2.50 s ---\n[-] Root [*]\n    --> Leaf [*]")
    assert "[-] Root [✓]" in log.getvalue()
