"""Motion library benchmark: the shipped example (12 moves x 3 payloads, robust to k, |u| <= 2.5, auto) planned
serially, by the local pool of 2 workers and on a local Ray cluster; a node answering from it. To BENCHMARKS.md.

Run (as root, for the cluster's network namespace):  .venv/bin/python benchmarks/bench_library.py

Walls of ``robust-planner library examples/flexible_joint_library.yaml --out DIR`` into fresh folders:
``--workers 1`` (serial), ``--workers 2`` (the default here) and ``--address`` of a Ray cluster started for
the run (``ray start --head``, 2 CPUs, in a network namespace with only its loopback, so it binds to nothing
else; stopped afterwards). The rows of the three must be identical. Then a planner_node with ``library`` set
(private domain, loopback) is asked for a library move and for one off the library through ``~/plan_motion``:
the round trip, and the node's own time for the answer (the ``library`` phase of its time split).
"""
from __future__ import annotations

import json
import math
import os
import re
import secrets
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(Path(__file__).parent))

from bench_core import private_ros_domain, write_section  # noqa: E402

DOMAIN = private_ros_domain(231, 232)  # before rclpy loads

from robust_planner.ros.client import PlannerClient  # noqa: E402
from robust_planner.ros.launcher import start_node, stop_all  # noqa: E402

EXAMPLE = ROOT / "examples" / "flexible_joint_library.yaml"
CLI = [sys.executable, "-m", "robust_planner.cli", "library", str(EXAMPLE)]
RAY = str(Path(sys.executable).with_name("ray"))
CALLS = 20


def _library(out: Path, *args: str, prefix: tuple[str, ...] = (), env: dict | None = None) -> float:
    t0 = time.perf_counter()
    res = subprocess.run([*prefix, *CLI, "--out", str(out), *args], capture_output=True, text=True, env=env,
                         timeout=3600)
    if res.returncode != 0:
        raise SystemExit(f"library {args}: {res.stdout}{res.stderr[-2000:]}")
    return time.perf_counter() - t0


def _rows(out: Path) -> list[dict]:
    return json.loads((out / "index.json").read_text())["entries"]


def one_cli_call_per_entry(lib: Path, tmp: Path) -> float:
    """The wall of planning every entry as today without a library: one `robust-planner plan` call each."""
    t0 = time.perf_counter()
    for i, r in enumerate(_rows(lib)):
        q = r["request"]
        res = subprocess.run([sys.executable, "-m", "robust_planner.cli", "plan", str(ROOT / "config" / "flexible_joint.yaml"),
                              "--start", ",".join(map(str, q["start_positions"])),
                              "--goal", ",".join(map(str, q["goal_positions"])),
                              "--set", f"J2={q['model_parameters']['J2']}", "--robust", q["robust_parameters"],
                              "--effort-limit", str(q["effort_limit"]), "--duration", str(q["duration"]),
                              "--out", str(tmp / f"plan{i}.json")], capture_output=True, text=True, timeout=600)
        if res.returncode != 0:
            raise SystemExit(f"plan {r['name']}: {res.stderr[-1000:]}")
    return time.perf_counter() - t0


def contention(tmp: Path) -> tuple[float, float]:
    """(seconds of planning in one serial run alone, the mean of two serial runs at once): what two processes
    on this machine's two cores cost each other, whatever schedules them."""
    def planning(out: Path) -> float:
        return sum(json.loads(f.read_text())["run"]["seconds"] for f in (out / "entries").glob("*.json")
                   if not f.name.endswith(".plan.json"))

    _library(tmp / "alone", "--workers", "1")
    both = [subprocess.Popen([*CLI, "--out", str(tmp / f"both{i}"), "--workers", "1"], stdout=subprocess.DEVNULL,
                             stderr=subprocess.DEVNULL) for i in range(2)]
    for p in both:
        p.wait(timeout=3600)
    return planning(tmp / "alone"), (planning(tmp / "both0") + planning(tmp / "both1")) / 2


def on_ray(out: Path) -> float:
    """The wall of the library on a Ray cluster started (and stopped) here, in its own network namespace."""
    ns, temp = f"rpbench{secrets.token_hex(3)}", f"/tmp/rp_ray_{secrets.token_hex(4)}"
    env = {**os.environ, "RAY_AUTH_TOKEN": secrets.token_hex(32), "RAY_USAGE_STATS_ENABLED": "0"}
    run = ["ip", "netns", "exec", ns]
    subprocess.run(["ip", "netns", "add", ns], check=True)
    try:
        subprocess.run(["ip", "-n", ns, "link", "set", "lo", "up"], check=True)
        subprocess.run([*run, RAY, "start", "--head", "--node-ip-address=127.0.0.1", "--port=46379", "--num-cpus=2",
                        f"--temp-dir={temp}", "--include-dashboard=false", "--disable-usage-stats",
                        "--object-store-memory=200000000"], env=env, check=True, capture_output=True, timeout=180)
        try:
            return _library(out, "--address", "127.0.0.1:46379", prefix=tuple(run), env=env)
        finally:
            subprocess.run([*run, RAY, "stop", "--force"], env=env, capture_output=True, timeout=180)
    finally:
        subprocess.run(["ip", "netns", "del", ns], capture_output=True)


def node_answers(lib: Path) -> tuple[list[float], list[float], float]:
    """(round trips of a library move (s), the node's own answer times (s), an online plan's round trip (s))."""
    from robust_planner_interfaces.srv import PlanMotion
    from sensor_msgs.msg import JointState

    procs = [start_node("planner_node", ["--params-file", str(ROOT / "config" / "flexible_joint.yaml"), "-p",
                                         f"library:={lib}", "-p", "robust_parameters:=k", "-p", "duration:=auto",
                                         "-p", "effort_limit:=2.5", "-p", "model_parameters.J2:=0.8",
                                         "-p", "start_from:=parameter", "-p", "start_positions:=[0.1]"], DOMAIN)]
    client = PlannerClient()
    trips, inside = [], []
    try:
        if not client._plan.wait_for_service(timeout_sec=120.0):
            raise SystemExit("planner_node did not offer ~/plan within 120 s")

        def ask(q: float):
            req = PlanMotion.Request(goal=JointState(name=["motor", "link"], position=[q, q]), duration=0.0,
                                     effort_limit=math.nan)
            t0 = time.perf_counter()
            res = client.plan_motion(req, 120.0)
            return time.perf_counter() - t0, res

        ask(0.0)  # the typed client's first call (discovery) is not timed
        for _ in range(CALLS):
            wall, res = ask(0.0)
            assert res.success and "from library entry" in res.message, res.message
            trips.append(wall)
            inside.append(float(re.search(r"library ([0-9.]+)", res.message.split("time split")[1]).group(1)) / 1e3)
        online, res = ask(0.05)
        assert res.success and "from library entry" not in res.message, res.message
    finally:
        client.close()
        stop_all(procs)
    return trips, inside, online


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        serial = _library(d / "serial", "--workers", "1")
        pool = _library(d / "pool", "--workers", "2")
        ray = on_ray(d / "ray")
        same = _rows(d / "serial") == _rows(d / "pool") == _rows(d / "ray")
        calls = one_cli_call_per_entry(d / "pool", d)
        alone, together = contention(d)
        n = len(_rows(d / "pool"))
        trips, inside, online = node_answers(d / "pool")
    ms = lambda v: f"{statistics.median(v) * 1e3:.2f} (max {max(v) * 1e3:.2f})"  # noqa: E731
    body = [f"`examples/flexible_joint_library.yaml`: {n} entries (4 stations, every ordered move, J2 in 0.8, 1.0, "
            "1.2), robust to k, |u| <= 2.5, duration auto; `robust-planner library ... --out DIR` into fresh "
            f"folders on this 2-core machine (`benchmarks/bench_library.py`, generated {time.strftime('%Y-%m-%d')}).",
            "", "| where | wall (s) | vs serial |", "|---|---|---|",
            f"| `--workers 1` (serial) | {serial:.1f} | 1.00 |",
            f"| `--workers 2` (local process pool, the default here) | {pool:.1f} | {pool / serial:.2f} |",
            f"| `--address` of a local Ray cluster (2 CPUs) | {ray:.1f} | {ray / serial:.2f} |",
            f"| one `robust-planner plan` call per entry (without a library) | {calls:.1f} | {calls / serial:.2f} |",
            "", f"Index rows identical across the three: {same}. Against one CLI call per entry the pool takes "
            f"{pool / calls:.2f} of the wall. Against `--workers 1` the gain is bounded by the machine: one serial "
            f"run alone plans its entries in {alone:.1f} s, two serial runs at the same time take {together:.1f} s "
            f"each ({together / alone:.2f}x: the two cores slow each other down on this workload, whatever schedules "
            "it), so two workers can reach at best about "
            f"{together / alone / 2:.2f} of the serial planning time.", "",
            f"A planner_node with `library` set, {CALLS} `~/plan_motion` calls of a library move (pick>home, light "
            f"payload): round trip {ms(trips)} ms; the node's own answer (lookup, sampling at 4 ms) "
            f"{ms(inside)} ms. A goal off the library is planned online: {online * 1e3:.0f} ms."]
    write_section("library", ["## Motion library: pool, Ray, and a node answering from it", "", *body])
    print("\n".join(body))
    if not same:
        raise SystemExit("the index rows differ between serial, pool and Ray")


if __name__ == "__main__":
    main()
