"""Several actuated axes (issue 20): the XY gantry crane example through every command, with wall times.

Run:  .venv/bin/python benchmarks/bench_xy_crane.py

The crane of examples/xy_crane.py (trolley 1 kg, bridge 2 kg, load 0.5 kg on a 1 m rope), both carts moved
together (1 m and 0.5 m), robust to the rope length L, |Fx|, |Fy| <= 3 N and the carts' velocity limits
(0.5 and 0.3 m/s, examples/xy_crane.yaml):

1. `plan` at the config's 4 s (the limits inactive), `--duration auto` (the limits binding), spec mode over
   L in [0.8, 1.2] (+-20 %), each re-checked by `evaluate` over 9 rope lengths;
2. `compare` over L in [0.8, 1.2];
3. the node and plant demo: planner_node and plant_node started as `ros2 run` starts them (a private domain,
   localhost), the JointTrajectory with both carts, executed in torque and in position mode on a plant whose
   rope is 10 % longer than planned.
"""
from __future__ import annotations

import json
import os
import random
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from robust_planner.ros import confined_env  # noqa: E402

DOMAIN = random.randint(201, 230)
os.environ.update(confined_env(os.environ, DOMAIN, short_lease=True))  # the benchmark keeps DDS here

from bench_core import write_section  # noqa: E402
from bench_damping import compare_section, run, shell  # noqa: E402

XY = "examples/xy_crane.yaml"
RANGE = ["--param", "L", "--range", "0.8:1.2:9"]


def plan_row(title: str, args: list[str], d: Path, name: str) -> list[str]:
    """One `plan` with its wall time, then `evaluate` of the plan over the rope's range."""
    res, wall = run(args + ["--out", str(d / f"{name}.json")])
    row = [f"### {title}", "", f"`{shell(args + ['--out', f'{name}.json'])}`: exit {res.returncode}, {wall:.1f} s:",
           "", "```text", *res.stdout.strip().splitlines()[:8], *res.stderr.strip().splitlines()[-2:], "```", ""]
    if res.returncode != 0:
        return row
    ev, ev_wall = run(["evaluate", str(d / f"{name}.json"), "--model", "examples/xy_crane.py", *RANGE,
                       "--out", str(d / f"{name}_eval.json")])
    results = json.loads((d / f"{name}_eval.json").read_text())["results"]
    worst = max(results, key=lambda r: r["residual_energy"])
    row += [f"`evaluate` over L in [0.8, 1.2] (9 plants, {ev_wall:.1f} s): worst residual energy "
            f"{worst['residual_energy']:.3e} J at L = {worst['value']:g}.", ""]
    return row


def node_demo(mode: str, d: Path) -> list[str]:
    from robust_planner.ros.client import PlannerClient
    from robust_planner.ros.launcher import start_node, stop_all
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from trajectory_msgs.msg import JointTrajectory

    cfg = str(ROOT / XY)
    t0 = time.perf_counter()
    nodes = [start_node("planner_node", ["--params-file", cfg, "-p", "start_from:=parameter", "-p",
                                         f"publish_effort:={'true' if mode == 'torque' else 'false'}"], DOMAIN,
                        d / f"planner_{mode}.log"),
             start_node("plant_node", ["--params-file", cfg, "-p", f"mode:={mode}", "-p", "settle_time:=5.0",
                                       "-p", "use_sim_time:=true", "-p", "model_parameters.L:=1.1"], DOMAIN,
                        d / f"plant_{mode}.log")]
    client = PlannerClient()
    got: list = []
    qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    client.node.create_subscription(JointTrajectory, "/planner_node/joint_trajectory", got.append, qos)
    try:
        assert client._params.wait_for_service(timeout_sec=60.0)
        up = time.perf_counter() - t0
        t1 = time.perf_counter()
        ok, message = client.plan(timeout=300.0)
        call = time.perf_counter() - t1
        assert ok, message
        report = client.wait_report(1, timeout=300.0)
        traj = got[-1]
    finally:
        client.close()
        codes = stop_all(nodes)
    p2p = ", ".join(f"{k.split('.', 1)[1]} {float(v):.2e}" for k, v in report.items() if k.startswith("peak_to_peak."))
    return [f"| {mode} | {up:.1f} | {call:.2f} | {list(traj.joint_names)} | {len(traj.points)} | "
            f"{len(traj.points[0].effort)} | {float(report['residual_energy']):.3e} | {p2p} | {codes} |"]


STAGES = ("plans", "spec", "compare", "nodes")
"""Each stage writes its own section of BENCHMARKS.md (xy_crane_<stage>), so that they can run apart."""


def stage(name: str, d: Path) -> list[str]:
    if name == "plans":
        return [*plan_row("Plan at the config's 4 s", ["plan", XY], d, "fixed"),
                *plan_row("Minimum time under the limits", ["plan", XY, "--duration", "auto"], d, "auto")]
    if name == "spec":
        # the first-order method: the worst-case method under active velocity limits is the limited direct method
        # over several plant copies of this 8-state model, which IPOPT's limited-memory Hessian does not bring to
        # convergence within its 500 iterations (minutes per probe)
        return plan_row("Spec mode over L +-20 %", ["plan", XY, "--spec-param", "L", "--spec-range", "0.8:1.2",
                                                    "--spec-max-energy", "1e-4", "--duration", "auto",
                                                    "--spec-methods", "first"], d, "spec")
    if name == "compare":
        return compare_section("Compare over L in [0.8, 1.2]", ["compare", XY, "--param", "L", "--range", "0.8:1.2:5"],
                               d / "cmp")
    rows = ["### The node and plant demo, both carts", "",
            "planner_node and plant_node from examples/xy_crane.yaml, the plant's rope L = 1.1 m (the plan's "
            "1.0 m), sim time, 5 s settle window; up: start until the planner's services answer; call: the "
            "first `~/plan` round trip (derivation from the cache included).", "",
            "| plant mode | up (s) | first ~/plan (s) | JointTrajectory joints | points | effort entries | "
            "residual energy (J) | residual peak-to-peak | exit codes |", "|---|---|---|---|---|---|---|---|---|"]
    for mode in ("torque", "position"):
        rows += node_demo(mode, d)
    return rows


def main() -> None:
    import argparse

    ap = argparse.ArgumentParser()
    ap.add_argument("--stages", default=",".join(STAGES), help=f"comma-separated, of {', '.join(STAGES)}")
    args = ap.parse_args()
    head = ["## Several actuated axes: the XY gantry crane", "", "Generated by `benchmarks/bench_xy_crane.py` on "
            "this 2-core machine: examples/xy_crane.py (8 states, inputs Fx and Fy, each driving its own cart), "
            "robust to the rope length L, |Fx|, |Fy| <= 3 N, carts at most 0.5 and 0.3 m/s. Wall times of "
            "whole commands (a fresh process each, the derived system from the cache after the first).", ""]
    write_section("xy_crane", head)
    for name in args.stages.split(","):
        with tempfile.TemporaryDirectory() as tmp:
            body = stage(name, Path(tmp))
        write_section(f"xy_crane_{name}", body)
        print("\n".join(body), flush=True)


if __name__ == "__main__":
    main()
