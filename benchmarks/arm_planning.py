"""Benchmark: PR2 arm reaches with RRT-Connect, the sphere/hull collision checker and IK.

Run from the repository root::

    .venv/bin/python benchmarks/arm_planning.py [--repeats N] [--json PATH]

Scene (base frame, torso down): a 0.8 x 1.0 x 0.03 m board at height 0.45-0.48 m centred
0.85 m ahead of the base, on a 0.4 x 0.4 x 0.45 m pedestal. Each arm starts in a "ready"
posture (tool at (0.35, +-0.55, 0.85) m, pointing forward, the other arm tucked) and reaches
a pre-grasp with the hand pointing forward and the fingers above and below the board's
plane:

* ``near edge``: 5 cm before the board's near edge, at y = +-0.30 m;
* ``beside``: next to the board's side, tool at (0.55, +-0.57, 0.465) m;
* ``untuck``: from the real PR2 tuck to the ready posture, right arm first (the left arm
  tucked), then the left arm (the right one at ready).

What is timed: one :func:`plan_arm_motion` call (RRT-Connect, shortening, B-spline
smoothing, densification and the dense re-check) with a different seed per repeat; the
checker is built (and its caches warmed) before the clock starts. Also printed: the cost of
one collision check and of building a checker, and IK times.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bt_envtool.robot import ArmKinematics, JointGroup
from bt_envtool.scenario_loader import load_scenario, resolve_scenario
from bt_envtool.skills.manipulation.arm_collision import ArmCollisionChecker
from bt_envtool.skills.manipulation.arm_planning import ArmPlannerConfig, plan_arm_motion
from bt_envtool.skills.manipulation.ik import solve_ik
from bt_envtool.skills.perception.boxes import OrientedBox

BOARD = OrientedBox((0.85, 0.0, 0.465), (0.8, 1.0, 0.03))
PEDESTAL = OrientedBox((0.85, 0.0, 0.225), (0.4, 0.4, 0.45))
# The real PR2's tuck (pr2_tuck_arms_action): the right arm is not the left's mirror.
RIGHT_TUCKED = np.array([-0.023593, 1.1072800, -1.5566882, -2.124408, -1.4175, -1.8417, 0.21436])
LEFT_TUCKED = np.array([0.06024, 1.248526, 1.789070, -1.683386, -1.7343417, -0.0962141, -0.0864407])


def tool_pose(xyz: tuple[float, float, float], fingers_vertical: bool) -> np.ndarray:
    """A tool pose pointing forward (+x); the fingers open vertically when asked."""
    T = np.eye(4)
    if fingers_vertical:
        T[:3, :3] = Rotation.from_euler("x", 90.0, degrees=True).as_matrix()
    T[:3, 3] = xyz
    return T


def goals(side: float) -> dict[str, np.ndarray]:
    return {
        "near edge": tool_pose((0.40, side * 0.30, 0.465), True),
        "beside": tool_pose((0.55, side * 0.57, 0.465), True),
    }


def time_calls(fn: object, n: int) -> float:
    """Median over 5 runs of the mean time [s] of ``n`` calls of ``fn()``."""
    runs = []
    for _ in range(5):
        t0 = time.perf_counter()
        for _ in range(n):
            fn()  # type: ignore[operator]
        runs.append((time.perf_counter() - t0) / n)
    return statistics.median(runs)


def time_plans(
    start: np.ndarray,
    goal: np.ndarray,
    limits: tuple[np.ndarray, np.ndarray],
    checker: ArmCollisionChecker,
    repeats: int,
    label: str,
) -> dict[str, object]:
    """Plan ``repeats`` times with seeds 1..repeats: median and max time [ms], failures."""
    times, lengths, failures = [], [], 0
    for seed in range(1, repeats + 1):
        t0 = time.perf_counter()
        try:
            path = plan_arm_motion(start, goal, *limits, checker, ArmPlannerConfig(seed=seed))
        except Exception as exc:  # report and go on: a benchmark, not a test
            failures += 1
            print(f"  {label} seed {seed}: {exc}")
            continue
        times.append(time.perf_counter() - t0)
        lengths.append(float(np.sum(np.linalg.norm(np.diff(path, axis=0), axis=1))))
    return {
        "median_ms": 1e3 * statistics.median(times) if times else None,
        "max_ms": 1e3 * max(times) if times else None,
        "median_length_rad": statistics.median(lengths) if lengths else None,
        "failures": failures,
    }


def bench_arm(
    kin: ArmKinematics, group: JointGroup, repeats: int, other_q: np.ndarray
) -> tuple[dict[str, object], np.ndarray]:
    """Timings of one arm and its ready posture; ``other_q``: the other arm's joints while
    this one untucks."""
    side = 1.0 if group is JointGroup.LEFT_ARM else -1.0
    tucked, other_tucked = (LEFT_TUCKED, RIGHT_TUCKED) if side > 0 else (RIGHT_TUCKED, LEFT_TUCKED)
    t0 = time.perf_counter()
    checker = ArmCollisionChecker(kin, group, 0.0, [BOARD, PEDESTAL], other_arm_q=other_tucked)
    build_first_s = time.perf_counter() - t0
    build_s = time_calls(lambda: ArmCollisionChecker(kin, group, 0.0, [BOARD, PEDESTAL], other_arm_q=other_tucked), 3)
    lower, upper = kin.joint_limits(group)
    rng = np.random.default_rng(0)
    t0 = time.perf_counter()
    ready = solve_ik(
        kin, group, tool_pose((0.35, side * 0.55, 0.85), False), 0.0, seed=tucked, rng=rng, is_valid=checker
    )
    ik_s = time.perf_counter() - t0
    out: dict[str, object] = {
        "checker_first_build_ms": 1e3 * build_first_s,
        "checker_build_ms": 1e3 * build_s,
        "check_us_ready": 1e6 * time_calls(lambda: checker(ready), 2000),
        "check_us_tucked": 1e6 * time_calls(lambda: checker(tucked), 500),
        "ik_ready_ms": 1e3 * ik_s,
    }
    for name, pose in goals(side).items():
        t0 = time.perf_counter()
        goal = solve_ik(kin, group, pose, 0.0, seed=ready, rng=rng, is_valid=checker)
        entry: dict[str, object] = {"ik_ms": 1e3 * (time.perf_counter() - t0)}
        entry.update(time_plans(ready, goal, (lower, upper), checker, repeats, f"{group.value} {name}"))
        out[name] = entry
    untuck = ArmCollisionChecker(kin, group, 0.0, [BOARD, PEDESTAL], other_arm_q=other_q)
    out["untuck"] = time_plans(tucked, ready, (lower, upper), untuck, repeats, f"{group.value} untuck")
    return out, ready


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=20)
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args(argv)
    from sim_sapien.robot import SapienRobot
    from sim_sapien.world import SapienWorld

    world = SapienWorld(load_scenario(resolve_scenario("damaged_building")))
    kin = SapienRobot(world).kinematics
    right, right_ready = bench_arm(kin, JointGroup.RIGHT_ARM, args.repeats, LEFT_TUCKED)
    left, _ = bench_arm(kin, JointGroup.LEFT_ARM, args.repeats, right_ready)
    results = {"right_arm": right, "left_arm": left}
    for group, res in results.items():
        print(f"{group}:")
        for key, value in res.items():
            if isinstance(value, dict):
                fields = ", ".join(f"{k} {v:.1f}" if isinstance(v, float) else f"{k} {v}" for k, v in value.items())
                print(f"  {key:>10}: {fields}")
            else:
                print(f"  {key}: {value:.1f}")
    if args.json:
        args.json.write_text(json.dumps(results, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
