"""The batch driver: every scenario of a folder as one Ray task, recorded as it finishes.

At most ``workers`` episodes are in flight; :func:`ray.wait` (one at a time, with a
timeout) hands back each as it finishes, and its line goes to ``OUT/results.jsonl`` at
once. A task that runs past ``episode_timeout_s`` wall seconds (counted from its
submission, world building included) is ended with ``ray.cancel(force=True)``, which
kills its worker, and recorded as ``timeout``; a worker that dies (killed, out of memory,
a crash in SAPIEN) costs only its episode, recorded as ``error``, and Ray starts a new
worker for the next. Ctrl-C cancels what is in flight and keeps what finished.

Worker processes: an episode has its worker process to itself while it runs, with its
own SAPIEN world (built fresh, deterministic, with the scenario's seed); a worker runs
at most ``MAX_CALLS_PER_WORKER`` episodes one after the other and is then replaced.
Measured on the 2-core development machine (loaded): a fresh process per episode
(``max_calls=1``) costs 20-25 s of start-up, imports and first-frame shader compile
against 0.5 s in a warm worker, which halved a batch of short episodes (192 against 344
episodes/hour); a warm worker gave the same runs bit for bit (final poses equal to the
fresh ones'), and its memory levels off (340 -> 440 MB over 12 episodes). Ten episodes
per process keeps most of the speed and still bounds what a leak could accumulate.
"""

from __future__ import annotations

import logging
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from types import ModuleType
from typing import Any

import yaml

from bt_envtool.app.defaults import DEFAULT_TIME_LIMIT_S
from bt_envtool.batch.episodes import EpisodeSpec, discover_episodes
from bt_envtool.batch.ray_session import RaySession, start_ray
from bt_envtool.batch.results import ResultsWriter, batch_report, make_record, read_results, write_run_files
from bt_envtool.batch.task import EpisodeTask, run_scenario_episode
from bt_envtool.errors import ScenarioError, UserInputError
from bt_envtool.faults import FaultSpec
from bt_envtool.scenario_loader import parse_scenario

_log = logging.getLogger(__name__)

MAX_CALLS_PER_WORKER = 10  # episodes per worker process before Ray replaces it
POLL_S = 1.0  # longest wait between progress updates and timeout checks [s]


@dataclass(frozen=True)
class BatchOptions:
    """How to run a batch.

    Attributes:
        workers: episodes in flight at once (None: the CPUs Ray offers; locally the
            machine's cores).
        address: an existing Ray cluster (``HOST:PORT``, ``auto``); None starts a local Ray.
        resume: skip episodes already in ``OUT/results.jsonl``.
        episode_timeout_s: wall seconds after which an episode is ended as ``timeout``
            (None: no limit but the simulated-time limit).
        time_limit_s: each episode's simulated-time limit [s].
        progress: a progress bar on stderr (when stderr is a terminal).
        record: each episode also writes its Rerun recording (``runs/NAME/run.rrd``).
        video: each episode also writes ``run.mp4`` / ``run.gif`` (None: no video).
        faults: injected into every episode besides its scenario's own (``--fault``).
    """

    workers: int | None = None
    address: str | None = None
    resume: bool = False
    episode_timeout_s: float | None = None
    time_limit_s: float = DEFAULT_TIME_LIMIT_S
    progress: bool = True
    record: bool = False
    video: str | None = None
    faults: tuple[FaultSpec, ...] = ()


@dataclass
class BatchResult:
    """What a batch did: the records it wrote (this run only), what it skipped."""

    out: Path
    records: list[dict[str, Any]] = field(default_factory=list)
    skipped: int = 0
    interrupted: bool = False
    wall_s: float = 0.0


@dataclass
class _InFlight:
    spec: EpisodeSpec
    submitted_at: float
    deadline: float | None


def pending_episodes(directory: Path, out: Path, resume: bool) -> tuple[list[EpisodeSpec], int]:
    """The folder's episodes still to run and how many ``--resume`` skips.

    Raises:
        UserInputError: see :func:`discover_episodes`; or ``OUT`` already holds results
            and ``resume`` is off (a batch never mixes two runs by accident).
    """
    specs = discover_episodes(directory)
    done = {r["name"] for r in read_results(out)}
    if done and not resume:
        raise UserInputError(
            f"{out}/results.jsonl already holds {len(done)} episodes; pass --resume to go on, or choose another --out"
        )
    todo = [s for s in specs if s.name not in done]
    return todo, len(specs) - len(todo)


class _Progress:
    """The progress bar (tqdm on stderr): episodes done, correct and reached so far, ETA."""

    def __init__(self, total: int, enabled: bool) -> None:
        from tqdm import tqdm

        self._bar = tqdm(total=total, unit="ep", desc="batch", disable=None if enabled else True, dynamic_ncols=True)
        self.correct = self.labelled = self.reached = 0

    def record(self, record: dict[str, Any]) -> None:
        self.reached += record.get("outcome") == "reached_goal"
        if record.get("correct") is not None:
            self.labelled += 1
            self.correct += bool(record["correct"])
        self._bar.set_postfix_str(f"correct {self.correct}/{self.labelled}, reached goal {self.reached}", refresh=False)
        self._bar.update(1)

    def close(self) -> None:
        self._bar.close()


class _BatchLoop:
    """Submits episodes, waits for them, records them; one instance per batch."""

    def __init__(self, session: RaySession, out: Path, options: BatchOptions, workers: int) -> None:
        self.ray: ModuleType = session.ray
        self.out, self.options, self.workers = out, options, workers
        self.started_at = time.time()
        self.remote = self.ray.remote(num_cpus=1, max_retries=0, max_calls=MAX_CALLS_PER_WORKER)(run_scenario_episode)
        self.in_flight: dict[Any, _InFlight] = {}
        self.records: list[dict[str, Any]] = []

    def run(self, todo: list[EpisodeSpec], writer: ResultsWriter, progress: _Progress) -> None:
        queue = list(todo)
        while queue or self.in_flight:
            while queue and len(self.in_flight) < self.workers:
                self._submit(queue.pop(0), writer, progress)
            if not self.in_flight:
                continue
            ready, _ = self.ray.wait(list(self.in_flight), num_returns=1, timeout=self._wait_s())
            for ref in ready:
                entry = self.in_flight.pop(ref)
                self._save(entry, self._collect(ref, entry), writer, progress)
            self._expire(writer, progress)

    def _submit(self, spec: EpisodeSpec, writer: ResultsWriter, progress: _Progress) -> None:
        now = time.time()
        try:
            text = spec.path.read_text(encoding="utf-8")
            parse_scenario(yaml.safe_load(text), str(spec.path))  # a broken file costs no worker
        except (ScenarioError, OSError, UnicodeDecodeError, yaml.YAMLError) as exc:
            reason = f"the scenario file does not load: {exc}"
            report = batch_report(spec, outcome="error", reason=reason, code="invalid_scenario", wall_time_s=0.0)
            self._save(_InFlight(spec, now, None), (report, {}), writer, progress)
            return
        task = EpisodeTask(
            spec.name,
            text,
            str(spec.path),
            self.options.time_limit_s,
            self.options.record,
            self.options.video,
            self.options.faults,
        )
        timeout = self.options.episode_timeout_s
        ref = self.remote.remote(task)
        self.in_flight[ref] = _InFlight(spec, now, None if timeout is None else now + timeout)

    def _wait_s(self) -> float:
        deadlines = [e.deadline for e in self.in_flight.values() if e.deadline is not None]
        if not deadlines:
            return POLL_S
        return max(0.05, min(POLL_S, min(deadlines) - time.time()))

    def _collect(self, ref: Any, entry: _InFlight) -> tuple[dict[str, Any], dict[str, bytes]]:
        """The finished task's report and files, or a report of why it has none."""
        exceptions = self.ray.exceptions
        wall = time.time() - entry.submitted_at
        try:
            value = self.ray.get(ref)
            return value["report"], value["files"]
        except exceptions.RayTaskError as exc:  # the episode raised in the worker
            cause = exc.cause if isinstance(exc.cause, BaseException) else exc
            if isinstance(cause, UserInputError):
                code, reason = "user_input", str(cause)
            else:
                code, reason = type(cause).__name__, f"{type(cause).__name__} in the worker: {_first_line(cause)}"
        except exceptions.OutOfMemoryError as exc:
            code, reason = "out_of_memory", f"the worker ran out of memory and Ray killed it: {_first_line(exc)}"
        except (exceptions.WorkerCrashedError, exceptions.NodeDiedError, exceptions.LocalRayletDiedError) as exc:
            code = "node_died" if isinstance(exc, exceptions.NodeDiedError) else "worker_crashed"
            reason = f"the worker process died (killed, out of memory or crashed): {type(exc).__name__}"
        except exceptions.RayError as exc:
            code, reason = type(exc).__name__, f"Ray lost the episode: {_first_line(exc)}"
        return batch_report(entry.spec, outcome="error", reason=reason, code=code, wall_time_s=wall), {}

    def _expire(self, writer: ResultsWriter, progress: _Progress) -> None:
        now = time.time()
        for ref, entry in list(self.in_flight.items()):
            if entry.deadline is None or now < entry.deadline:
                continue
            self.ray.cancel(ref, force=True)
            del self.in_flight[ref]
            limit = self.options.episode_timeout_s
            reason = f"the episode ran past --episode-timeout {limit:g} s of wall time and its worker was stopped"
            wall = now - entry.submitted_at
            report = batch_report(
                entry.spec, outcome="timeout", reason=reason, code="episode_timeout", wall_time_s=wall
            )
            self._save(entry, (report, {}), writer, progress)

    def _save(
        self,
        entry: _InFlight,
        outcome: tuple[dict[str, Any], dict[str, bytes]],
        writer: ResultsWriter,
        progress: _Progress,
    ) -> None:
        report, files = outcome
        record = make_record(
            report,
            entry.spec,
            batch_started_at=self.started_at,
            episode_started_at=entry.submitted_at,
            finished_at=time.time(),
        )
        write_run_files(self.out, entry.spec.name, report, files)
        writer.append(record)
        self.records.append(record)
        progress.record(record)
        _log.info("%s: %s (%s)", entry.spec.name, record["outcome"], record.get("reason", ""))

    def cancel_all(self) -> None:
        for ref in list(self.in_flight):
            try:
                self.ray.cancel(ref, force=True)
            except Exception:  # Ray may already have torn the task down
                _log.debug("cancelling an episode failed", exc_info=True)
        self.in_flight.clear()


def _first_line(exc: BaseException) -> str:
    lines = str(exc).strip().splitlines()
    return (lines[0] if lines else type(exc).__name__)[:300]


def run_batch(directory: Path, out: Path, options: BatchOptions | None = None) -> BatchResult:
    """Run every scenario of ``directory`` as one episode on Ray; results go to ``out``.

    Raises:
        UserInputError: a missing or empty folder, a malformed manifest, results already
            in ``out`` without ``resume``, a Ray cluster that cannot be reached.
    """
    options = options or BatchOptions()
    todo, skipped = pending_episodes(directory, out, options.resume)
    result = BatchResult(out=out, skipped=skipped)
    if not todo:
        return result
    cores = options.workers or os.cpu_count() or 1
    session = start_ray(options.address, num_cpus=cores)
    workers = options.workers or session.cpus
    t0 = time.perf_counter()
    loop = _BatchLoop(session, out, options, workers)
    progress = _Progress(len(todo), options.progress)
    try:
        with ResultsWriter(out) as writer:
            loop.run(todo, writer, progress)
    except KeyboardInterrupt:
        result.interrupted = True
        loop.cancel_all()
    finally:
        progress.close()
        result.records = loop.records
        result.wall_s = time.perf_counter() - t0
        session.shutdown()
    return result
