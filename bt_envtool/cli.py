"""The ``bt-envtool`` command line.

Exit codes: 0 success (the goal reached, for ``run``), 1 task failed, 2 bad input.
Bad input (a malformed scenario, an unknown name or flag, no Vulkan driver) is one
sentence on stderr, never a traceback.
"""

from __future__ import annotations

import argparse
import logging
import sys
from collections.abc import Sequence
from pathlib import Path

from bt_envtool.app.defaults import DEFAULT_SCENARIO, DEFAULT_TIME_LIMIT_S, DEFAULT_TREE
from bt_envtool.errors import UserInputError
from bt_envtool.faults import FORMS, FaultSpec, FaultSpecError, parse_fault
from bt_envtool.robot_model import SENSOR_NOISE_MODELS

_log = logging.getLogger("bt_envtool")

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT = 0, 1, 2
TREE_FORMATS = ("ascii", "unicode", "dot", "png", "svg")


class _Parser(argparse.ArgumentParser):
    """argparse that reports bad flags as one sentence with exit code 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(EXIT_BAD_INPUT, f"bt-envtool: error: {message}\n")


def _build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="bt-envtool", description=__doc__.splitlines()[0] if __doc__ else None)
    parser.add_argument("-v", "--verbose", action="count", default=0, help="more logging (-vv for debug)")
    parser.add_argument("--version", action="version", version=f"%(prog)s {_version()}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    scene = sub.add_parser("scene", help="build a scenario in SAPIEN and write pictures and the map")
    scene.add_argument("scenario", nargs="?", default=DEFAULT_SCENARIO, help="shipped name or path to a YAML file")
    scene.add_argument("--out", type=Path, default=Path("out"), help="output directory (default: out)")

    sub.add_parser("scenarios", help="list the shipped scenarios")

    _add_run_command(sub)

    tree = sub.add_parser("tree", help="draw a behaviour tree (no simulator needed)")
    tree.add_argument(
        "--tree",
        default=DEFAULT_TREE,
        metavar="MODULE:FUNCTION",
        help=f"the function that builds the tree (default: {DEFAULT_TREE})",
    )
    tree.add_argument("--format", choices=TREE_FORMATS, default="unicode", help="output format (default: unicode)")
    tree.add_argument(
        "--out",
        type=Path,
        default=None,
        help="write to this file (default: stdout for text formats, tree.<format> for png/svg)",
    )

    generate = sub.add_parser("generate", help="write N generated scenarios and their manifest.jsonl")
    generate.add_argument("--seed", type=int, required=True, help="suite seed (an integer >= 0)")
    generate.add_argument("--count", type=int, required=True, metavar="N", help="how many scenarios (> 0)")
    generate.add_argument("--out", type=Path, required=True, metavar="DIR", help="directory for the files")
    generate.add_argument(
        "--family",
        action="extend",
        nargs="+",
        metavar="NAME",
        default=None,
        help="only these families, dealt round-robin (default: all)",
    )

    _add_batch_commands(sub)
    return parser


def _add_run_command(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    run = sub.add_parser("run", help="run a scenario headless with the behaviour tree; exit 0 = goal reached")
    run.add_argument("scenario", nargs="?", default=DEFAULT_SCENARIO, help="shipped name or path to a YAML file")
    run.add_argument(
        "--tree",
        default=DEFAULT_TREE,
        metavar="MODULE:FUNCTION",
        help=f"the function that builds the tree (default: {DEFAULT_TREE})",
    )
    run.add_argument("--seed", type=int, default=None, help="override the scenario's seed")
    run.add_argument("--out", type=Path, default=Path("out"), help="report and pictures go here (default: out)")
    run.add_argument(
        "--view",
        choices=("ascii", "unicode", "none"),
        default="unicode",
        help="live tree snapshots on stdout (default: unicode); every snapshot also goes to OUT/tree.log",
    )
    _add_recording_options(run)
    run.add_argument(
        "--time-limit",
        type=_positive_float,
        default=DEFAULT_TIME_LIMIT_S,
        metavar="S",
        help=f"simulated-time limit [s] (default: {DEFAULT_TIME_LIMIT_S:.0f})",
    )
    run.add_argument("--no-progress", action="store_true", help="no progress line on stderr")
    run.add_argument(
        "--sensor-noise",
        choices=SENSOR_NOISE_MODELS,
        default="kinect",
        help="the head camera's depth noise (default: kinect, a Kinect v1's measured noise; none: exact)",
    )
    _add_fault_option(run, "inject a fault, unannounced")
    run.add_argument(
        "--async-compute",
        action="store_true",
        help="let the world run on while the robot plans (like a real robot; not reproducible)",
    )


def _add_fault_option(parser: argparse.ArgumentParser, what: str) -> None:
    """--fault SPEC (repeatable), parsed here so that a malformed one exits 2."""
    parser.add_argument(
        "--fault",
        action="append",
        type=_fault,
        default=[],
        metavar="SPEC",
        help=f"{what} (repeatable): " + ", ".join(FORMS),
    )


def _add_recording_options(parser: argparse.ArgumentParser) -> None:
    """--video, --record and --record-every (what a run records besides its report)."""
    parser.add_argument(
        "--video",
        nargs="?",
        const="mp4",
        choices=("mp4", "gif"),
        default=None,
        help="also write run.mp4 (or run.gif with --video gif): third-person view and head camera every 0.5 s",
    )
    parser.add_argument(
        "--record",
        type=Path,
        default=None,
        metavar="FILE.rrd",
        help="write a Rerun recording of the run (open it with `rerun FILE.rrd`)",
    )
    parser.add_argument(
        "--record-every",
        type=_positive_int,
        default=1,
        metavar="N",
        help="log every N-th head camera frame's images into the recording (default: 1, every frame)",
    )


def _version() -> str:
    """The installed distribution's version (its metadata, written from pyproject.toml)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("bt-envtool")
    except PackageNotFoundError:
        return "(not installed: run scripts/setup.sh)"


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {text}")
    return value


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not value > 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"must be a positive finite number, got {text}")
    return value


def _fault(text: str) -> FaultSpec:
    try:
        return parse_fault(text)
    except FaultSpecError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _cmd_scene(args: argparse.Namespace) -> int:
    from bt_envtool.app.scene import write_scene
    from bt_envtool.scenario_loader import load_scenario, resolve_scenario

    scenario = load_scenario(resolve_scenario(args.scenario))
    out = write_scene(scenario, args.out)
    lines = [
        f"scene {scenario.name}: built and settled in {out.build_s:.1f} s; robot "
        + ("standing on the floor" if out.supported else "NOT supported"),
        f"  {out.third_person}   third-person view",
        f"  {out.head_rgb}       head camera colour (640x480)",
        f"  {out.head_depth}     head camera depth, 16-bit millimetres ({out.head_depth_view.name}: false colour)",
        f"  {out.map_pgm} + {out.map_yaml.name}   the static map (ROS map_server format)",
    ]
    sys.stdout.write("\n".join(lines) + "\n")
    return EXIT_OK


def _cmd_scenarios(args: argparse.Namespace) -> int:
    from bt_envtool.scenario_loader import load_scenario, shipped_scenarios

    for name, path in shipped_scenarios().items():
        scenario = load_scenario(path)
        first = scenario.description.strip().split(". ")[0].rstrip(".")
        sys.stdout.write(f"{name:18s} {first}.\n")
    return EXIT_OK


def _cmd_run(args: argparse.Namespace) -> int:
    from bt_envtool.app.report_files import check_output_dir
    from bt_envtool.app.run import RunOptions
    from bt_envtool.app.supervise import run_supervised
    from bt_envtool.app.tree_loading import build_tree
    from bt_envtool.scenario_loader import load_scenario, resolve_scenario

    scenario = load_scenario(resolve_scenario(args.scenario))
    check_output_dir(args.out)
    build_tree(args.tree)  # a bad --tree is one sentence here, before the episode process starts
    options = RunOptions(
        tree=args.tree,
        seed=args.seed,
        out_dir=args.out,
        view=args.view,
        video=args.video,
        record=args.record,
        record_every=args.record_every,
        time_limit_s=args.time_limit,
        progress=not args.no_progress,
        deterministic=not args.async_compute,
        sensor_noise=args.sensor_noise,
        faults=tuple(args.fault),
    )
    outcome = run_supervised(scenario, options, logging.getLogger().level)
    return EXIT_OK if outcome == "reached_goal" else EXIT_FAILED


def _cmd_tree(args: argparse.Namespace) -> int:
    from bt_envtool.app.views import draw_tree

    out = args.out
    if out is None and args.format in ("png", "svg"):
        out = Path(f"tree.{args.format}")
    text = draw_tree(args.tree, args.format, out)
    if text is not None:
        sys.stdout.write(text)
    else:
        sys.stdout.write(f"{out}\n")
    return EXIT_OK


def _cmd_generate(args: argparse.Namespace) -> int:
    from bt_envtool.generation import FAMILIES, GenerationError, generate, write_suite

    unknown = [f for f in args.family or () if f not in FAMILIES]
    if unknown:
        raise UserInputError(f"unknown --family {', '.join(unknown)} (families: {', '.join(FAMILIES)})")
    if args.count <= 0 or args.seed < 0:
        raise UserInputError(f"--count must be > 0 and --seed >= 0, got --count {args.count} --seed {args.seed}")
    try:
        scenarios = generate(args.seed, args.count, args.family)
    except GenerationError as exc:
        sys.stderr.write(f"bt-envtool: {exc}\n")
        return EXIT_FAILED
    manifest = write_suite(args.out, scenarios)
    sys.stdout.write(f"wrote {len(scenarios)} scenario files and {manifest.name} to {args.out}\n")
    return EXIT_OK


_COMMANDS = {
    "scene": _cmd_scene,
    "scenarios": _cmd_scenarios,
    "run": _cmd_run,
    "tree": _cmd_tree,
    "generate": _cmd_generate,
}


# --- batch evaluation: `batch` and `summarize` ----------------------------------------------
EXIT_INTERRUPTED = 130


def _add_batch_commands(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    batch = sub.add_parser("batch", help="run every scenario of a folder as one episode on Ray, then summarise")
    batch.add_argument("dir", type=Path, metavar="DIR", help="folder of scenario files (and manifest.jsonl)")
    batch.add_argument(
        "--workers", type=_positive_int, default=None, metavar="N", help="episodes at once (default: the cores)"
    )
    batch.add_argument(
        "--address", default=None, metavar="ADDR", help="join this Ray cluster (HOST:PORT or auto; default: local Ray)"
    )
    batch.add_argument("--out", type=Path, default=Path("batch_out"), help="results go here (default: batch_out)")
    batch.add_argument("--resume", action="store_true", help="skip the episodes already in OUT/results.jsonl")
    batch.add_argument(
        "--episode-timeout",
        type=_positive_float,
        default=None,
        metavar="S",
        help="end an episode after S wall seconds as outcome timeout (default: no limit)",
    )
    batch.add_argument(
        "--time-limit",
        type=_positive_float,
        default=DEFAULT_TIME_LIMIT_S,
        metavar="S",
        help=f"each episode's simulated-time limit [s] (default: {DEFAULT_TIME_LIMIT_S:.0f})",
    )
    batch.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    batch.add_argument("--record", action="store_true", help="each episode also writes OUT/runs/NAME/run.rrd (Rerun)")
    batch.add_argument(
        "--video", nargs="?", const="mp4", choices=("mp4", "gif"), default=None, help="each episode also writes run.mp4"
    )
    _add_fault_option(batch, "inject a fault into every episode, unannounced")
    summarize = sub.add_parser("summarize", help="write OUT/summary.json, .md, .png from OUT/results.jsonl")
    summarize.add_argument("out", type=Path, metavar="OUT", help="a batch's output folder")


def _cmd_batch(args: argparse.Namespace) -> int:
    from bt_envtool.batch.driver import BatchOptions, run_batch
    from bt_envtool.batch.summary import write_summary

    options = BatchOptions(
        workers=args.workers,
        address=args.address,
        resume=args.resume,
        episode_timeout_s=args.episode_timeout,
        time_limit_s=args.time_limit,
        progress=not args.no_progress,
        record=args.record,
        video=args.video,
        faults=tuple(args.fault),
    )
    try:
        result = run_batch(args.dir, args.out, options)
    except KeyboardInterrupt:  # while Ray was starting: nothing ran yet
        sys.stderr.write("bt-envtool: interrupted before any episode finished\n")
        return EXIT_INTERRUPTED
    if result.interrupted:
        sys.stderr.write(
            f"bt-envtool: interrupted; {len(result.records)} finished episodes are in {args.out}/results.jsonl "
            f"(`bt-envtool batch {args.dir} --out {args.out} --resume` goes on)\n"
        )
        return EXIT_INTERRUPTED
    if not result.records and result.skipped:
        sys.stderr.write(f"bt-envtool: all {result.skipped} episodes are already in {args.out}/results.jsonl\n")
    _, table = write_summary(args.out)
    sys.stdout.write(table + f"summary: {args.out}/summary.json, summary.md, summary.png\n")
    return EXIT_OK


def _cmd_summarize(args: argparse.Namespace) -> int:
    from bt_envtool.batch.results import RESULTS, read_results
    from bt_envtool.batch.summary import write_summary

    if not read_results(args.out):
        raise UserInputError(f"{args.out} has no episodes in {RESULTS} to summarise")
    _, table = write_summary(args.out)
    sys.stdout.write(table + f"summary: {args.out}/summary.json, summary.md, summary.png\n")
    return EXIT_OK


_COMMANDS.update(batch=_cmd_batch, summarize=_cmd_summarize)


def main(argv: Sequence[str] | None = None) -> int:
    args = _build_parser().parse_args(argv)
    level = logging.WARNING - 10 * min(args.verbose, 2)
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s")
    try:
        return _COMMANDS[args.command](args)
    except UserInputError as exc:
        sys.stderr.write(f"bt-envtool: {exc}\n")
        return EXIT_BAD_INPUT


if __name__ == "__main__":
    sys.exit(main())
