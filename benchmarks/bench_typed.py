"""Typed interfaces benchmark: ``~/plan_motion`` against ``~/plan``, and ``~/move`` end to end; to BENCHMARKS.md.

Run:  .venv/bin/python benchmarks/bench_typed.py [--calls 20] [--moves 3]

planner_node and plant_node (settle 1 s) on a private domain, loopback. Times, for the same warm robust plan
(robust to k, |u| <= 2.5, tf = 3.75 s, from start_positions): ``~/plan`` round trips (the plan published, a
line of text back) and ``~/plan_motion`` round trips (the plan's 939 points in the response, not published),
alternated; then ``~/move`` from the goal's acceptance to its result, against the move's own length
(tf + the settle window): what the action adds to the move is the planning, the stamped start
(``start_delay`` or 0.5 s) and the wait for the plant's report.
"""
from __future__ import annotations

import argparse
import math
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(Path(__file__).parent))

from bench_core import private_ros_domain, write_section  # noqa: E402

DOMAIN = private_ros_domain(231, 232)  # before rclpy loads

from robust_planner.files.resources import config_file  # noqa: E402
from robust_planner.ros.client import PlannerClient  # noqa: E402
from robust_planner.ros.launcher import start_node, stop_all  # noqa: E402

CONFIG = config_file("flexible_joint.yaml")
SETTLE = 1.0


def _ms(values: list[float]) -> str:
    return f"{statistics.median(values) * 1e3:.1f} | {min(values) * 1e3:.1f} | {max(values) * 1e3:.1f}"


def measure(calls: int, moves: int) -> tuple[list[float], list[float], list[tuple[float, float]], list[int | None]]:
    """(``~/plan`` round trips, ``~/plan_motion`` round trips, (move wall, tf + settle) per move, exit codes)."""
    from robust_planner_interfaces.action import Move
    from robust_planner_interfaces.srv import PlanMotion
    from sensor_msgs.msg import JointState

    procs = [start_node("planner_node", ["--params-file", str(CONFIG), "-p", "start_from:=parameter", "-p",
                                         "effort_limit:=2.5", "-p", "robust_parameters:=k", "-p", "duration:=3.75"],
                        DOMAIN),
             start_node("plant_node", ["--params-file", str(CONFIG), "-p", f"settle_time:={SETTLE}"], DOMAIN)]
    client = PlannerClient()
    plan, typed, moved = [], [], []
    try:
        if not client._plan.wait_for_service(timeout_sec=120.0):
            raise SystemExit("planner_node did not offer ~/plan within 120 s")
        req = PlanMotion.Request(duration=math.nan, effort_limit=math.nan)
        client.plan_motion(req, 60.0)  # the typed client's first call (discovery) is not timed
        for _ in range(calls):
            t0 = time.perf_counter()
            ok, message = client.plan(60.0)
            plan.append(time.perf_counter() - t0)
            assert ok, message
            t0 = time.perf_counter()
            res = client.plan_motion(req, 60.0)
            typed.append(time.perf_counter() - t0)
            assert res.success and len(res.trajectory.points) > 900, res.message
        reports = len(client.reports)
        client.wait_report(reports + 1, 60.0)  # the last ~/plan's move ends: the plant at rest at 0
        client.set_parameters({"start_from": "measured"})
        for i in range(moves):
            q = 0.0 if i % 2 else 0.1
            goal = Move.Goal(goal=JointState(name=["motor", "link"], position=[q, q]), duration=3.75,
                             effort_limit=math.nan, settle_time=SETTLE)
            t0 = time.perf_counter()
            status, result = client.move(goal, 120.0)
            wall = time.perf_counter() - t0
            assert result is not None and result.success, result and result.message
            moved.append((wall, result.duration + SETTLE))
    finally:
        client.close()
        codes = stop_all(procs)
    return plan, typed, moved, codes


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--calls", type=int, default=20)
    ap.add_argument("--moves", type=int, default=3)
    args = ap.parse_args()
    plan, typed, moved, codes = measure(args.calls, args.moves)
    over = [wall - length for wall, length in moved]
    body = [f"planner_node and plant_node (settle {SETTLE:g} s) on a private domain (localhost), robust to k, "
            f"|u| <= 2.5, tf = 3.75 s; {args.calls} `~/plan` and `~/plan_motion` calls alternated, then "
            f"{args.moves} `~/move` goals from the measured state (`benchmarks/bench_typed.py`, generated "
            f"{time.strftime('%Y-%m-%d')}; node exit codes {codes}).",
            "", "| round trip | median (ms) | min (ms) | max (ms) |", "|---|---|---|---|",
            f"| `~/plan` (published, a line of text back) | {_ms(plan)} |",
            f"| `~/plan_motion` (939 points and the figures in the response) | {_ms(typed)} |",
            f"| `~/move`: acceptance to result, beyond tf + settle | {_ms(over)} |", "",
            f"A move of {moved[0][1]:.2f} s (tf + settle) took {statistics.median([w for w, _ in moved]):.2f} s "
            "from the goal to its result: the rest is the plan, its stamped start 0.5 s after the measurement, "
            "and the plant's report."]
    write_section("typed", ["## Typed interfaces: `~/plan_motion` and `~/move`", "", *body])
    print("\n".join(body))


if __name__ == "__main__":
    main()
