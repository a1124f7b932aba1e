"""Nothing lost: ``bt-envtool run`` runs the episode in a child process and writes its
report even when the child cannot.

The parent (:func:`run_supervised`) starts :func:`run_episode` in a child
(``multiprocessing``, ``spawn``: a fresh interpreter, no simulator state shared) and
listens on a pipe: the child sends its progress (simulated time, ticks, counts, the tree's
tip, the faults so far) every :data:`PROGRESS_EVERY_TICKS` ticks, and a last message when
its report is written. If the child dies without that message (a segfault inside SAPIEN,
``kill -9``, the out-of-memory killer), the parent writes ``report.json`` itself from the
last progress, outcome ``error``, the reason naming how the child died.

SIGTERM or Ctrl-C (SIGINT) end the run with outcome ``error`` and a reason that starts
with ``interrupted``: the child turns the first signal into :class:`Interrupted`, which
the episode loop ends on like a Ctrl-C, writing its report; later signals are ignored so
they cannot cut that short. The parent passes a SIGTERM or SIGINT on to the child and
waits for it (a Ctrl-C at a terminal reaches both: the child sees it once).
"""

from __future__ import annotations

import logging
import multiprocessing
import os
import signal
import sys
import time
from dataclasses import replace
from multiprocessing.connection import Connection
from pathlib import Path
from types import FrameType
from typing import Any

from bt_envtool.app.report import crash_report, summary_text
from bt_envtool.app.report_files import write_report
from bt_envtool.app.run import RunOptions, run_episode
from bt_envtool.app.views import leaf_description
from bt_envtool.behaviours import keys
from bt_envtool.scenario import Scenario
from bt_envtool.services import normalise_seed

_log = logging.getLogger(__name__)

PROGRESS_EVERY_TICKS = 5  # 4 messages per simulated second at 20 Hz
CHILD_GRACE_S = 60.0  # [s] after a signal, how long the parent waits before it kills the child


class Interrupted(KeyboardInterrupt):
    """SIGTERM or SIGINT in the child: ends the episode like a Ctrl-C; ``signal_name`` says which."""

    def __init__(self, signal_name: str) -> None:
        super().__init__(signal_name)
        self.signal_name = signal_name


def _raise_once(signum: int, frame: FrameType | None) -> None:
    """The child's SIGTERM/SIGINT handler: the first signal raises, later ones are ignored."""
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, signal.SIG_IGN)
    raise Interrupted(signal.Signals(signum).name)


def _child_main(conn: Connection, scenario: Scenario, options: RunOptions, log_level: int) -> None:
    """The child: run the episode, streaming progress; say when the report is written."""
    logging.basicConfig(level=log_level, format="%(levelname)s %(name)s: %(message)s")
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, _raise_once)
    user_stop = options.stop_when

    def progress(episode: Any) -> str | None:
        if episode.ticks % PROGRESS_EVERY_TICKS == 0:
            conn.send({"kind": "progress", **_progress(episode)})
        return user_stop(episode) if user_stop is not None else None

    try:
        result = run_episode(scenario, replace(options, stop_when=progress))
    except Interrupted as exc:  # before the loop started or while the report was written
        conn.send({"kind": "interrupted", "signal": exc.signal_name})
        return
    conn.send({"kind": "done", "outcome": result.outcome})


def _progress(episode: Any) -> dict[str, Any]:
    """What the parent needs to write a report if the child dies now (plain data only)."""
    pose = episode.robot.base_pose()
    counts = episode.recorder.counters()
    counts["ticks"] = episode.ticks
    counts["frames"] = int(episode.recorder.get(keys.FRAME_SEQ, 0))
    return {
        "sim_time_s": float(episode.robot.time),
        "wall_time_s": time.perf_counter() - episode.wall0,
        "setup_s": float(episode.setup_s),
        "seed": int(episode.seed),
        "counts": counts,
        "pose": [pose.x, pose.y, pose.yaw],
        "tip": leaf_description(episode.root),
        "faults": episode.world.faults.records(),
    }


def _death(exitcode: int | None) -> str:
    if exitcode is None:
        return "did not stop"
    if exitcode < 0:
        try:
            return f"was killed by {signal.Signals(-exitcode).name}"
        except ValueError:
            return f"was killed by signal {-exitcode}"
    return f"exited with status {exitcode} without writing its report"


class _Parent:
    """The parent's side: forward signals, collect messages, write the report if needed."""

    def __init__(self, proc: multiprocessing.process.BaseProcess, conn: Connection) -> None:
        self.proc, self.conn = proc, conn
        self.last: dict[str, Any] | None = None
        self.final: dict[str, Any] | None = None
        self.signalled_at: float | None = None
        self.signal_name: str | None = None
        self._eof = False

    def forward(self, signum: int, frame: FrameType | None) -> None:
        self.signal_name = self.signal_name or signal.Signals(signum).name
        self.signalled_at = self.signalled_at or time.monotonic()
        if self.proc.pid is not None and self.proc.is_alive():
            os.kill(self.proc.pid, signum)

    def wait(self) -> None:
        """Until the child has exited and everything it sent is read."""
        while True:
            alive = self.proc.is_alive()
            if not self._read(0.2 if alive else 0.0) and not alive:
                break
            if self.signalled_at is not None and time.monotonic() - self.signalled_at > CHILD_GRACE_S:
                _log.warning("the episode did not stop %.0f s after %s: killing it", CHILD_GRACE_S, self.signal_name)
                self.proc.kill()
                self.signalled_at = None
        self.proc.join()

    def _read(self, timeout: float) -> bool:
        """Read one message (waiting up to ``timeout`` [s]); False when there was none."""
        if self._eof or not self.conn.poll(timeout):
            if self._eof:
                time.sleep(timeout)
            return False
        try:
            message = self.conn.recv()
        except (EOFError, OSError):  # the child's end is closed: it has exited or died
            self._eof = True
            return False
        if message["kind"] == "progress":
            self.last = message
        else:
            self.final = message
        return True


def run_supervised(scenario: Scenario, options: RunOptions, log_level: int = logging.WARNING) -> str:
    """Run one episode in a child process (see the module docstring); the outcome."""
    ctx = multiprocessing.get_context("spawn")
    receive, send = ctx.Pipe(duplex=False)
    proc = ctx.Process(target=_child_main, args=(send, scenario, options, log_level), name="bt-envtool-episode")
    parent = _Parent(proc, receive)
    previous = {sig: signal.signal(sig, parent.forward) for sig in (signal.SIGTERM, signal.SIGINT)}
    try:
        proc.start()
        send.close()
        parent.wait()
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    if parent.final is not None and parent.final["kind"] == "done":
        return str(parent.final["outcome"])
    return _write_crash_report(scenario, options, parent)


def _write_crash_report(scenario: Scenario, options: RunOptions, parent: _Parent) -> str:
    last = parent.last or {}
    sim = float(last.get("sim_time_s", 0.0))
    where = f" at t = {sim:.1f} s" if last else " before the episode started"
    tip = f" (tip: {last['tip']})" if last.get("tip") else ""
    interrupted = (parent.final or {}).get("signal") or parent.signal_name
    if interrupted is not None and parent.proc.exitcode is not None and parent.proc.exitcode >= 0:
        reason = f"interrupted ({interrupted}){where}"
    else:
        reason = f"the episode process {_death(parent.proc.exitcode)}{where}{tip}"
    report = crash_report(
        reason=reason,
        scenario=scenario.name,
        scenario_file=scenario.source,
        seed=int(last.get("seed", normalise_seed(scenario.seed if options.seed is None else options.seed))),
        deterministic=options.deterministic,
        sensor_noise=options.sensor_noise,
        progress=last,
    )
    path: Path | None = None
    if options.out_dir is not None:
        path = options.out_dir / "report.json"
        write_report(path, report)
    sys.stdout.write(summary_text(report, path))
    sys.stdout.flush()
    return "error"
