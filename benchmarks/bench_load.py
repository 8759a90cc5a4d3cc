"""Load benchmark: bursts of concurrent callers and a soak of sequential calls, written to BENCHMARKS.md.

Run:  .venv/bin/python benchmarks/bench_load.py [--soak 10000] [--every 1000]

Starts planner_node and plant_node with their defaults (the planner plans from the plant's measured state) on
a private domain over loopback, then

* bursts (:func:`robust_planner.ros.load.burst`): 40 client nodes with one call each, with a deep client
  QoS (as ``PlannerClient``) and with rclpy's default (depth 10), and 50 nodes with 4 calls each; every answer
  counted by what the clients received (planned, busy, refused, never answered) with its latency from the
  burst's start;
* a soak: ``--soak`` ``~/plan`` calls in a row from one client, the latency of each, and every ``--every``
  calls the resident memory (VmRSS) of the planner, its solve process, the plant and this client.

Memory growth is reported per 1000 calls, as a least-squares slope over the checkpoints after the first
(the first ``--every`` calls fill caches and allocator pools).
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
from robust_planner.ros.launcher import start_node, stop_all  # noqa: E402
from robust_planner.ros.load import BurstResult, Target, burst  # noqa: E402
from robust_planner.ros.qos import SERVICE_QOS  # noqa: E402


def rss_mib(pid: int) -> float:
    """Resident memory of process ``pid`` (MiB), from /proc; NaN when it is gone."""
    try:
        for line in open(f"/proc/{pid}/status"):
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return float("nan")


def children(pid: int) -> list[int]:
    """Processes whose parent is ``pid``."""
    out = []
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                if int(open(f"/proc/{d}/stat").read().rsplit(")", 1)[1].split()[1]) == pid:
                    out.append(int(d))
            except OSError:
                continue
    return out


def slope_per_1000(calls: list[int], mib: list[float]) -> float:
    """Least-squares slope of ``mib`` against ``calls``, in MiB per 1000 calls."""
    n = len(calls)
    mx, my = sum(calls) / n, sum(mib) / n
    sxx = sum((x - mx) ** 2 for x in calls)
    return 1000.0 * sum((x - mx) * (y - my) for x, y in zip(calls, mib)) / sxx if sxx else float("nan")


def pct(values: list[float], q: float) -> float:
    s = sorted(values)
    return s[min(len(s) - 1, int(round(q * (len(s) - 1))))]


def _median_max(latencies: list[float]) -> str:
    """``median / max`` in ms, or ``-`` for none."""
    return f"{statistics.median(latencies) * 1e3:.0f} / {max(latencies) * 1e3:.0f}" if latencies else "-"


def _burst_row(label: str, result: BurstResult) -> str:
    c = result.counts
    ok = [a.latency for a in result.answers if a.kind == "ok" and a.latency is not None]
    busy = [a.latency for a in result.answers if a.kind == "busy" and a.latency is not None]
    return (f"| {label} | {len(result.answers)} | {c['ok']} | {c['busy']} | {c['refused']} | {c['unanswered']} | "
            f"{_median_max(ok)} | {_median_max(busy)} |")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--soak", type=int, default=10000, help="calls in a row (10000)")
    ap.add_argument("--every", type=int, default=1000, help="memory checkpoint period in calls (1000)")
    args = ap.parse_args()
    import tempfile

    logs = Path(tempfile.mkdtemp(prefix="bench-load-"))  # the node logs (10 000 plans), kept out of the clone
    print("node logs in", logs, flush=True)
    planner = start_node("planner_node", [], DOMAIN, logs / "load_planner.log")
    plant = start_node("plant_node", [], DOMAIN, logs / "load_plant.log")
    client = PlannerClient(handle_signals=False)
    try:
        if not client._plan.wait_for_service(timeout_sec=120.0):
            raise SystemExit("planner_node did not offer ~/plan within 120 s")
        deadline = time.monotonic() + 60.0
        while not client.plan(60.0)[0]:  # refused until the plant's first /joint_states reaches the planner
            if time.monotonic() > deadline:
                raise SystemExit("no plan from the measured state within 60 s")
        bursts = [("40 nodes x 1 call, deep client QoS", burst(40, 1, 120.0, Target(qos=SERVICE_QOS))),
                  ("40 nodes x 1 call, rclpy's default client QoS (depth 10)", burst(40, 1, 120.0)),
                  ("50 nodes x 4 calls, deep client QoS", burst(50, 4, 120.0, Target(qos=SERVICE_QOS)))]
        for label, r in bursts:
            print(label, r.message, flush=True)
        solve_pid = children(planner.pid)
        procs = {"planner_node": planner.pid, "solve process": solve_pid[0] if solve_pid else -1,
                 "plant_node": plant.pid, "client (this process)": os.getpid()}
        marks: list[int] = [0]
        memory = {name: [rss_mib(pid)] for name, pid in procs.items()}
        latencies: list[float] = []
        outcomes = {"planned": 0, "refused": 0, "unanswered": 0}
        t_soak = time.monotonic()
        for i in range(1, args.soak + 1):
            t0 = time.perf_counter()
            try:
                ok, message = client.plan(60.0)
                outcomes["planned" if ok else "refused"] += 1
                if not ok and outcomes["refused"] <= 3:
                    print("refused:", message, flush=True)
            except TimeoutError:
                outcomes["unanswered"] += 1
            latencies.append(time.perf_counter() - t0)
            if i % args.every == 0:
                marks.append(i)
                for name, pid in procs.items():
                    memory[name].append(rss_mib(pid))
                print(i, {k: round(v[-1], 1) for k, v in memory.items()},
                      f"median {statistics.median(latencies[-args.every:]) * 1e3:.1f} ms", flush=True)
        soak_s = time.monotonic() - t_soak
    finally:
        client.close()
        codes = stop_all([planner, plant])
    body = [f"planner_node and plant_node with their defaults (planning from the measured state) on a private "
            f"domain (ROS_DOMAIN_ID={DOMAIN}, localhost); generated by `benchmarks/bench_load.py --soak {args.soak}` "
            f"on {time.strftime('%Y-%m-%d')}; node exit codes {codes}.", "",
            "**Bursts**: every request sent at the same moment, answers counted by what the clients received "
            "(`queue_depth` 16: at least 17 planned, the rest `busy` at once); latency from the burst's start.", "",
            "| burst | calls | planned | busy | refused | never answered | planned: median / max (ms) | "
            "busy: median / max (ms) |", "|---|---|---|---|---|---|---|---|",
            *[_burst_row(label, r) for label, r in bursts], "",
            f"**Soak**: {args.soak} `~/plan` calls in a row in {soak_s:.0f} s: {outcomes['planned']} planned, "
            f"{outcomes['refused']} refused, {outcomes['unanswered']} never answered; round trip median "
            f"{statistics.median(latencies) * 1e3:.1f} ms, 99th percentile {pct(latencies, 0.99) * 1e3:.1f} ms, "
            f"max {max(latencies) * 1e3:.1f} ms.", "",
            "| process | RSS at the start (MiB) | after the first " + f"{args.every} calls | at the end | growth per "
            "1000 calls after the first checkpoint (MiB) |", "|---|---|---|---|---|"]
    for name, mib in memory.items():
        growth = slope_per_1000(marks[1:], mib[1:]) if len(marks) > 2 else float("nan")
        body.append(f"| {name} | {mib[0]:.1f} | {mib[1] if len(mib) > 1 else float('nan'):.1f} | {mib[-1]:.1f} | "
                    f"{growth:+.3f} |")
    body += ["", "RSS at every checkpoint (MiB), calls " + ", ".join(map(str, marks)) + ":", ""]
    body += [f"- {name}: " + ", ".join(f"{v:.1f}" for v in mib) for name, mib in memory.items()]
    write_section("load", ["## Load: bursts and a soak at the nodes", "", *body])
    print("\n".join(body))


if __name__ == "__main__":
    main()
