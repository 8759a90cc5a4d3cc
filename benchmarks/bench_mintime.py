"""Duration auto (minimum time) by switching times; ~2 min on 2 cores.

Run:  .venv/bin/python benchmarks/bench_mintime.py

* in process: ``plan`` with ``duration="auto"`` (robust k and nominal flexible joint, |u| <= 2.5; the user's crane,
  |F| <= 2, nominal and robust L), the median of 5 warm calls, and once the collocation search it
  replaces (the switching-time method declined), for its duration and time;
* the command line: a fixed-duration plan (3.75 s) and ``--duration auto`` in the same run (median of
  3 each, interpreter start and imports included), and an infeasible limit;
* ``~/plan`` of planner_node with ``duration: auto`` against ``duration: 3.75`` (median of 5 warm
  round trips each, the first, cold one reported apart).

Written to the ``mintime`` section of BENCHMARKS.md.
"""
from __future__ import annotations

import random
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

import os  # noqa: E402

from robust_planner.ros import confined_env  # noqa: E402

DOMAIN = random.randint(201, 230)
os.environ.update(confined_env(os.environ, DOMAIN, short_lease=True))  # the benchmark keeps DDS here

from bench_core import cli, generated_by, startup_wall, write_section  # noqa: E402
from robust_planner.methods import mintime  # noqa: E402
from robust_planner.models import get_model  # noqa: E402
from robust_planner.methods.planning import AUTO, PlanRequest, plan  # noqa: E402

START, GOAL = [0.1, 0.1, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0]
CRANE = str(ROOT / "test" / "models" / "gantry_crane.py")
FJ_CFG = str(ROOT / "config" / "flexible_joint.yaml")


def in_process_rows() -> list[str]:
    fj, crane = get_model("flexible_joint"), get_model(CRANE)
    rows = ["| request | tf (s) | switches | goal error | first call (s) | warm median of 5 (s) |",
            "|---|---|---|---|---|---|"]
    cases = [("flexible joint, robust k, \\|u\\| ≤ 2.5", fj, START, GOAL, 2.5, ("k",)),
             ("flexible joint, nominal, \\|u\\| ≤ 2.5", fj, START, GOAL, 2.5, ()),
             ("flexible joint, robust k, \\|u\\| ≤ 50 (continuation in the limit)", fj, START, GOAL, 50.0, ("k",)),
             ("flexible joint, robust k, \\|u\\| ≤ 1000 (continuation in the limit)", fj, START, GOAL, 1000.0,
              ("k",)),
             ("crane (user model), nominal, \\|F\\| ≤ 2", crane, [0, 0, 0, 0], [1, 0, 0, 0], 2.0, ()),
             ("crane, robust L, \\|F\\| ≤ 2", crane, [0, 0, 0, 0], [1, 0, 0, 0], 2.0, ("L",)),
             ("crane, copies L@0.8, L@1.2, \\|F\\| ≤ 2", crane, [0, 0, 0, 0], [1, 0, 0, 0], 2.0, ("L@0.8", "L@1.2"))]
    for label, m, a, b, lim, robust in cases:
        t = time.perf_counter()
        res = plan(PlanRequest(m, a, b, AUTO, robust, lim))
        first = time.perf_counter() - t
        warm = []
        for _ in range(5):
            t = time.perf_counter()
            res = plan(PlanRequest(m, a, b, AUTO, robust, lim))
            warm.append(time.perf_counter() - t)
        rows.append(f"| {label} | {res.duration:.6f} | {res.mesh_size - 1 if res.trajectory is not None else '-'} | "
                    f"{res.goal_error:.1e} | {first:.2f} | {statistics.median(warm):.3f} |")
    from robust_planner.errors import InfeasibleError

    t = time.perf_counter()
    try:
        plan(PlanRequest(fj, START, GOAL, AUTO, ("k",), 1e-4))
        verdict = "planned?"
    except InfeasibleError:
        verdict = "refused (InfeasibleError)"
    rows.append(f"| flexible joint, robust k, \\|u\\| ≤ 1e-4 (infeasible) | {verdict} | - | - | "
                f"{time.perf_counter() - t:.2f} | - |")
    # the collocation search the switching times replace (still the fallback)
    real = mintime.solve
    mintime.solve = lambda *a, **k: mintime.MinTimeOutcome(False, "declined for the benchmark")  # type: ignore
    try:
        t = time.perf_counter()
        old = plan(PlanRequest(fj, START, GOAL, AUTO, ("k",), 2.5))
        wall = time.perf_counter() - t
    finally:
        mintime.solve = real  # type: ignore
    rows.append(f"| ↳ the collocation search (fallback), robust k | {old.duration:.6f} | - | {old.goal_error:.1e} | "
                f"{wall:.2f} | (mesh {old.mesh_size}) |")
    return rows


def cli_rows() -> list[str]:
    rows = ["| command (flexible joint, robust k) | exit | wall, median of 3 (s) | tf (s) | solve_time_s |",
            "|---|---|---|---|---|"]
    base = ["plan", FJ_CFG, "--robust", "k"]
    walls = {}
    for extra, label in [(["--effort-limit", "2.5", "--duration", "3.75"], "fixed 3.75 s, \\|u\\| ≤ 2.5"),
                         (["--effort-limit", "2.5", "--duration", "auto"], "`--duration auto`, \\|u\\| ≤ 2.5"),
                         (["--effort-limit", "0.0001", "--duration", "auto"], "`--duration auto`, \\|u\\| ≤ 1e-4 "
                                                                             "(infeasible)")]:
        runs = [cli(base + extra) for _ in range(3)]
        wall = statistics.median(r[0] for r in runs)
        walls[label] = wall
        rc, data = runs[-1][1], runs[-1][3]
        tf = data.get("duration", float("nan"))
        rows.append(f"| {label} | {rc} | {wall:.2f} | {tf if isinstance(tf, float) else float('nan'):.5f} | "
                    f"{data.get('solve_time_s', float('nan')):.3f} |")
    fixed, auto = list(walls.values())[:2]
    rows += ["", f"Ratio auto / fixed (same run): **{auto / fixed:.2f}** (target ≤ 5). Of each command, "
             f"{startup_wall():.2f} s is the interpreter start and imports (`robust-planner --help`, median of 3, "
             "same run)."]
    return rows


def node_rows() -> list[str]:
    from robust_planner.ros.client import PlannerClient
    from robust_planner.files.resources import config_file
    from robust_planner.ros.launcher import start_node, stop_all

    CONFIG = config_file("flexible_joint.yaml")

    rows = ["| planner_node `duration` | node start to the first `~/plan` reply (s) | warm median of 5 (s) |", "|---|---|---|"]
    client = PlannerClient()
    try:
        for duration in ("3.75", "auto"):
            proc = start_node("planner_node", ["--params-file", str(CONFIG), "-p", "start_from:=parameter", "-p", "effort_limit:=2.5",
                                               "-p", "robust_parameters:=k", "-p", f"duration:={duration}"], DOMAIN)
            try:
                t = time.perf_counter()
                ok, msg = client.plan(timeout=120.0)
                first = time.perf_counter() - t
                assert ok, msg
                warm = []
                for _ in range(5):
                    t = time.perf_counter()
                    ok, msg = client.plan(timeout=120.0)
                    warm.append(time.perf_counter() - t)
                    assert ok, msg
            finally:
                stop_all([proc])
            rows.append(f"| {duration} | {first:.2f} | {statistics.median(warm):.3f} |")
    finally:
        client.close()
    return rows


def main() -> None:
    t0 = time.perf_counter()
    body = [generated_by("bench_mintime.py"), "",
            "## Duration auto: the minimum time by switching times", "",
            "In process (`plan` with `duration=\"auto\"`; bang-bang plans re-integrated by DOP853 at rtol 1e-11):", "",
            *in_process_rows(), "", "Through the command line:", "", *cli_rows(), "",
            "Through `~/plan` (request to response, the trajectory published):", "", *node_rows(), "",
            f"(whole benchmark: {time.perf_counter() - t0:.0f} s)"]
    write_section("mintime", body)
    print("\n".join(body))


if __name__ == "__main__":
    main()
