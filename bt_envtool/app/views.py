"""Live views of a run: tree snapshots (stdout) and a one-line progress display (stderr).

Display functions return strings (so they can be tested); the two small classes are
post-tick handlers that decide *when* to write them. Introspection only: nothing here
changes the tree.
"""

from __future__ import annotations

import math
import shutil
import time
import uuid
from collections.abc import Callable
from pathlib import Path
from typing import Literal, TextIO

import py_trees
from py_trees.behaviour import Behaviour
from py_trees.common import Status
from py_trees.visitors import SnapshotVisitor

from bt_envtool.app.tree_loading import build_tree
from bt_envtool.errors import UserInputError
from bt_envtool.geometry import Pose2D

ViewStyle = Literal["ascii", "unicode", "none"]


def render_tree(
    root: Behaviour,
    style: ViewStyle,
    visited: dict[uuid.UUID, Status] | None = None,
    previously_visited: dict[uuid.UUID, Status] | None = None,
    show_status: bool = False,
) -> str:
    """The tree as text; with ``visited`` only the nodes ticked this time show their status
    and feedback message (py_trees' live-view convention)."""
    if style == "ascii":
        return py_trees.display.ascii_tree(
            root, show_status=show_status, visited=visited, previously_visited=previously_visited
        )
    return py_trees.display.unicode_tree(
        root, show_status=show_status, visited=visited, previously_visited=previously_visited
    )


def status_signature(visited: dict[uuid.UUID, Status], tip: Behaviour | None) -> tuple[object, ...]:
    """What a snapshot is about: which nodes were ticked, their statuses, and the tip
    (feedback messages are left out: they change every tick while a robot drives)."""
    return (tuple(visited.items()), tip.id if tip is not None else None)


class TreeSnapshots:
    """Post-tick handler: writes the tree (statuses + feedback of the nodes ticked) when
    the statuses changed since the last snapshot, headed by the simulated time.

    Every snapshot goes to ``stream`` (the live view; ``style`` ``none``: off) and to
    ``log`` (e.g. ``OUT/tree.log``, the tree's history to read after the run; written in
    ``style``, or unicode when the live view is off)."""

    def __init__(self, stream: TextIO, style: ViewStyle, clock: Callable[[], float], log: TextIO | None = None) -> None:
        self.stream, self.style, self.clock, self.log = stream, style, clock, log
        self.visitor = SnapshotVisitor()
        self._last: tuple[object, ...] | None = None
        self.printed = 0

    def __call__(self, tree: py_trees.trees.BehaviourTree) -> None:
        if self.style == "none" and self.log is None:
            return
        signature = status_signature(self.visitor.visited, tree.root.tip())
        if signature == self._last:
            return
        self._last = signature
        style: ViewStyle = "unicode" if self.style == "none" else self.style
        text = render_tree(tree.root, style, self.visitor.visited, self.visitor.previously_visited)
        snapshot = f"--- t = {self.clock():.2f} s ---\n{text}"
        streams = ([] if self.style == "none" else [self.stream]) + ([] if self.log is None else [self.log])
        for out in streams:
            out.write(snapshot)
            out.flush()
        self.printed += 1


def progress_line(sim_s: float, wall_s: float, pose: Pose2D | None, leaf: str) -> str:
    """``t 12.3 s | wall 8.1 s | RTF 1.52 | (3.21, 4.05, 90 deg) | FollowPath: 6.2 m to go``."""
    rtf = sim_s / wall_s if wall_s > 0 else math.inf
    where = "(?)" if pose is None else f"({pose.x:5.2f}, {pose.y:5.2f}, {math.degrees(pose.yaw):4.0f} deg)"
    return f"t {sim_s:6.1f} s | wall {wall_s:6.1f} s | RTF {rtf:4.2f} | {where} | {leaf}"


def leaf_description(root: Behaviour) -> str:
    """The tree's tip (the deepest running or last ticked behaviour) and its feedback."""
    tip = root.tip()
    if tip is None:
        return "-"
    return f"{tip.name}: {tip.feedback_message}" if tip.feedback_message else tip.name


class ProgressDisplay:
    """One progress line on stderr: rewritten in place (carriage return) on a terminal at
    most ``tty_hz`` times a second; elsewhere a new line every ``line_every_s`` [s] of
    simulated time."""

    def __init__(self, stream: TextIO, enabled: bool = True, tty_hz: float = 8.0, line_every_s: float = 15.0) -> None:
        self.stream = stream
        self.enabled = enabled
        self.tty = bool(getattr(stream, "isatty", lambda: False)())
        self.tty_period = 1.0 / tty_hz
        self.line_every_s = line_every_s
        self._last_wall = -math.inf
        self._next_sim = 0.0
        self._width = 0

    def update(self, sim_s: float, wall_s: float, pose: Pose2D | None, leaf: str, force: bool = False) -> None:
        if not self.enabled:
            return
        line = progress_line(sim_s, wall_s, pose, leaf)
        if self.tty:
            now = time.monotonic()
            if not force and now - self._last_wall < self.tty_period:
                return
            self._last_wall = now
            columns = shutil.get_terminal_size((120, 20)).columns - 1
            line = line[:columns]
            pad = max(self._width - len(line), 0)
            self._width = len(line)
            self.stream.write("\r" + line + " " * pad)
        else:
            if not force and sim_s < self._next_sim:
                return
            self._next_sim = sim_s + self.line_every_s
            self.stream.write(line + "\n")
        self.stream.flush()

    def close(self) -> None:
        if self.enabled and self.tty and self._width:
            self.stream.write("\n")
            self.stream.flush()


TreeFormat = Literal["ascii", "unicode", "dot", "png", "svg"]


def draw_tree(spec: str, fmt: TreeFormat, out: Path | None) -> str | None:
    """Draw the tree built by ``spec`` (``MODULE:FUNCTION``) without a simulator. Text
    formats come back as a string unless ``out`` is given; png/svg need Graphviz's ``dot``
    program and are written to ``out``. Returns None when a file was written."""
    root = build_tree(spec)
    if fmt in ("ascii", "unicode"):
        text = render_tree(root, fmt)
    else:
        graph = py_trees.display.dot_tree(root)
        if fmt == "dot":
            text = str(graph.to_string())
        else:
            if shutil.which("dot") is None:
                raise UserInputError(
                    f"--format {fmt} needs Graphviz's `dot` program, which is not installed "
                    "(Debian: apt-get install graphviz); --format dot writes the graph as text"
                )
            if out is None:
                raise UserInputError(f"--format {fmt} needs --out FILE")
            out.parent.mkdir(parents=True, exist_ok=True)
            graph.write(str(out), format=fmt)
            return None
    if out is None:
        return text
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text)
    return None
