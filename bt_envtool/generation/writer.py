"""The text of a scenario file (format 1, ``shared/scenario-format.md``), written by hand
so that it reads like the shipped ones and the same scenario always gives the same bytes:
fixed key order, lengths to the millimetre, angles to 1e-4 rad, flow style for walls and
boxes, one block per object.
"""

from __future__ import annotations

import textwrap
from collections.abc import Iterable

from bt_envtool.scenario import Scenario, SceneObject


def number(value: float, decimals: int = 3) -> str:
    """``value`` rounded to ``decimals`` in its shortest form (``2.0``, ``0.125``, never ``-0.0``)."""
    r = round(float(value), decimals)
    return repr(0.0 if r == 0 else r)


def _seq(values: Iterable[float], decimals: int = 3) -> str:
    return "[" + ", ".join(number(v, decimals) for v in values) + "]"


def _pose(pose: tuple[float, ...]) -> str:
    return "[" + ", ".join([number(v) for v in pose[:-1]] + [number(pose[-1], 4)]) + "]"


def _object(obj: SceneObject) -> list[str]:
    lines = [
        f"    - name: {obj.name}",
        f"      shape: {obj.shape}",
        f"      size: {_seq(obj.size)}",
        f"      pose: {_pose(obj.pose)}",
    ]
    if not obj.static:
        lines.append(f"      mass: {number(obj.mass)}")
    lines += [
        f"      friction: {number(obj.friction)}",
        f"      color: {_seq(obj.color, 2)}",
        f"      static: {'true' if obj.static else 'false'}",
    ]
    return lines


def scenario_yaml(s: Scenario) -> str:
    """The YAML text of ``s``."""
    lines = [
        "format: 1",
        f"name: {s.name}",
        "description: >-",
        *textwrap.wrap(s.description, 88, initial_indent="  ", subsequent_indent="  "),
        f"seed: {s.seed}",
        "",
        "map:",
        f"  size: {_seq(s.map.size)}",
        f"  resolution: {number(s.map.resolution)}",
        f"  wall_height: {number(s.map.wall_height)}",
        "  walls:",
        *(f"    - {{from: {_seq(w.start)}, to: {_seq(w.end)}, thickness: {number(w.thickness)}}}" for w in s.map.walls),
    ]
    if s.map.boxes:
        lines.append("  boxes:")
        lines += [
            f"    - {{center: {_seq(b.center)}, size: {_seq(b.size)}, yaw: {number(b.yaw, 4)}}}" for b in s.map.boxes
        ]
    r, g = s.robot, s.goal
    lines += [
        "",
        "robot:",
        f"  start: {_pose((r.x, r.y, r.yaw))}",
        f"  torso: {number(r.torso)}",
        "",
        "goal:",
        f"  position: {_seq(g.position)}",
        f"  tolerance: {number(g.tolerance)}",
        "",
        "unknown:",
    ]
    u = s.unknown
    if u.holes:
        lines.append("  holes:")
        for h in u.holes:
            lines += [f"    - polygon: [{', '.join(_seq(p) for p in h.polygon)}]", f"      depth: {number(h.depth)}"]
    if u.spills:
        lines.append("  spills:")
        for sp in u.spills:
            lines += [
                f"    - polygon: [{', '.join(_seq(p) for p in sp.polygon)}]",
                f"      friction: {number(sp.friction)}",
                f"      color: {_seq(sp.color, 2)}",
            ]
    lines.append("  objects:" if u.objects else "  objects: []")
    for obj in u.objects:
        lines += _object(obj)
    return "\n".join(lines) + "\n"
