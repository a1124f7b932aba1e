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

from bt_envtool.errors import UserInputError

_log = logging.getLogger("bt_envtool")

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT = 0, 1, 2
DEFAULT_SCENARIO = "damaged_building"


class _Parser(argparse.ArgumentParser):
    """argparse that reports bad flags as one sentence with exit code 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(EXIT_BAD_INPUT, f"bt-envtool: error: {message}\n")


def _build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="bt-envtool", description=__doc__.splitlines()[0] if __doc__ else None)
    parser.add_argument("-v", "--verbose", action="count", default=0, help="more logging (-vv for debug)")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    scene = sub.add_parser("scene", help="build a scenario in SAPIEN and write pictures and the map")
    scene.add_argument("scenario", nargs="?", default=DEFAULT_SCENARIO, help="shipped name or path to a YAML file")
    scene.add_argument("--out", type=Path, default=Path("out"), help="output directory (default: out)")

    sub.add_parser("scenarios", help="list the shipped scenarios")
    return parser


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


_COMMANDS = {"scene": _cmd_scene, "scenarios": _cmd_scenarios}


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
