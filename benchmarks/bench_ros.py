"""ROS benchmark: ~/plan service round trip for a warm robust plan, written to BENCHMARKS.md.

Run:  .venv/bin/python benchmarks/bench_ros.py [--calls 20]

Starts planner_node as its own process (loopback discovery, a private domain), waits until it offers
``~/plan`` (it warms its solve process with its configured plan before that), then times the first
``~/plan`` round trip, the next calls in a row, and ``set_parameters_atomically`` round trips.
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(Path(__file__).parent))

from bench_core import private_ros_domain, write_section  # noqa: E402

DOMAIN = private_ros_domain(201, 230)  # before rclpy loads

from robust_planner.ros.client import PlannerClient  # noqa: E402
from robust_planner.files.resources import config_file  # noqa: E402
from robust_planner.ros.launcher import start_node, stop_all  # noqa: E402

CONFIG = config_file("flexible_joint.yaml")


def _timed_plan(client: PlannerClient) -> float:
    t0 = time.perf_counter()
    ok, msg = client.plan(timeout=60.0)
    elapsed = time.perf_counter() - t0
    assert ok, msg
    return elapsed


def measure(calls: int) -> tuple[float, list[float], list[float], int | None]:
    """Start the node, wait for ``~/plan``, time the first call, ``calls`` calls in a row and as many parameter
    round trips; stop it. Returns (first, plan round trips, parameter round trips, exit code)."""
    proc = start_node("planner_node", ["--params-file", str(CONFIG), "-p", "start_from:=parameter", "-p", "effort_limit:=2.5",
                                       "-p", "robust_parameters:=k", "-p", "duration:=3.75"], DOMAIN)
    client = PlannerClient()
    try:
        if not client._plan.wait_for_service(timeout_sec=120.0):  # the node warms its solve process first
            raise SystemExit("planner_node did not offer ~/plan within 120 s")
        first = _timed_plan(client)  # the first call after the start
        plan_rt = [_timed_plan(client) for _ in range(calls)]  # in a row
        param_rt = []
        for _ in range(calls):
            t0 = time.perf_counter()
            ok, _ = client.set_parameters({"sample_period": 0.004})
            param_rt.append(time.perf_counter() - t0)
            assert ok
    finally:
        client.close()
        codes = stop_all([proc])
    print("calls (ms):", [round(t * 1e3, 1) for t in plan_rt])
    return first, plan_rt, param_rt, codes[0]


def _rows(label: str, first: float, plan_rt: list[float]) -> list[str]:
    med = statistics.median(plan_rt)
    return [f"| {label}: `~/plan`, first call after the start | {first * 1e3:.1f} | {first * 1e3:.1f} | "
            f"{first * 1e3:.1f} |",
            f"| {label}: `~/plan` (warm robust plan, includes publishing 939 points) | {med * 1e3:.1f} | "
            f"{min(plan_rt) * 1e3:.1f} | {max(plan_rt) * 1e3:.1f} |"]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--calls", type=int, default=20)
    args = ap.parse_args()
    first, plan_rt, param_rt, code = measure(args.calls)
    os.environ["ROBUST_PLANNER_KERNELS"] = "python"  # the second node: the pure-Python fallback
    slow_first, slow_rt, _, slow_code = measure(args.calls)
    med, slow_med = statistics.median(plan_rt), statistics.median(slow_rt)
    body = [f"planner_node on a private domain (ROS_DOMAIN_ID={DOMAIN}, localhost), robust to k, |u| <= 2.5, "
            f"tf = 3.75 s; the first `~/plan` once the service is offered (the node plans its configured request "
            f"once in its solve process at start), then {args.calls} calls in a row; then the same with a node "
            f"started with `ROBUST_PLANNER_KERNELS=python`; generated {time.strftime('%Y-%m-%d')}; node exit codes "
            f"{code}, {slow_code}.",
            "", "| round trip | median (ms) | min (ms) | max (ms) |", "|---|---|---|---|",
            *_rows("compiled", first, plan_rt), *_rows("pure-Python fallback", slow_first, slow_rt),
            f"| `~/set_parameters_atomically` | {statistics.median(param_rt) * 1e3:.1f} | "
            f"{min(param_rt) * 1e3:.1f} | {max(param_rt) * 1e3:.1f} |", "",
            f"Slowest of the {args.calls} calls in a row: {max(plan_rt) / med:.2f}x their median (fallback: "
            f"{max(slow_rt) / slow_med:.2f}x)."]
    write_section("ros", ["## ROS service round trip", "", *body])
    print("\n".join(body))


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).parent))
    main()
