"""Worst-case (minimax) plans, spec mode at the limit, and the duration search; ~4 min on 2 cores.

Run:  .venv/bin/python benchmarks/bench_minimax.py

* minimax plans of the paper's flexible joint (0.1 rad to 0, tf 3.75 s, |u| <= 2.5, k in [0.7, 1.3]),
  nominal free and exact at nominal, against the first-order plan; each worst case re-checked by the
  offline evaluation (``robust-planner evaluate``'s solver, 61 plants);
* a box (k and J2) and the user's crane model (test/models/gantry_crane.py, L and a box L, m);
* spec mode through the command line (E <= 1e-5 over k in [0.7, 1.3], |u| <= 2.5), auto and at a
  fixed 3.75 s, and on the crane;
* (``--duration auto`` is measured by ``bench_mintime.py``.)

Wall times of command lines include the interpreter start and imports (bench_mintime.py measures them).
Written to the ``minimax`` section of BENCHMARKS.md.
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from bench_core import cli, generated_by, write_section  # noqa: E402
from robust_planner.methods.evaluation import end_energies, residual  # noqa: E402
from robust_planner.models import get_model  # noqa: E402
from robust_planner.methods.planning import plan, PlanRequest  # noqa: E402

START, GOAL = [0.1, 0.1, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0]
CRANE = str(ROOT / "test" / "models" / "gantry_crane.py")
CRANE_CFG = str(ROOT / "test" / "models" / "gantry_crane.yaml")
FJ_CFG = str(ROOT / "config" / "flexible_joint.yaml")


def fj_rows() -> list[str]:
    fj = get_model("flexible_joint")
    grid = np.linspace(0.7, 1.3, 61)
    rows = ["| plan (tf 3.75 s, \\|u\\| ≤ 2.5) | worst E over [0.7, 1.3] | at k | offline check (61 plants) | "
            "plan wall (s) | cold wall (s) | convex steps / intervals |", "|---|---|---|---|---|---|---|"]
    for label, terms in [("first order (the paper)", ("k",)), ("minimax, nominal free", ("k=0.7:1.3",)),
                         ("minimax, exact at nominal", ("k=0.7:1.3", "exact"))]:
        t = time.perf_counter()
        res = plan(PlanRequest(fj, START, GOAL, 3.75, terms, 2.5))
        cold = time.perf_counter() - t
        t = time.perf_counter()
        res = plan(PlanRequest(fj, START, GOAL, 3.75, terms, 2.5))
        warm = time.perf_counter() - t
        offline = max(residual(res.profile(), {"k": float(v)}).residual_energy for v in grid)
        worst = res.worst_energy if res.worst_at else offline
        at = dict(res.worst_at).get("k", float(grid[int(np.argmax(end_energies(res.profile(), "k", grid)))]))
        rows.append(f"| {label} | {worst:.4g} | {at:.4g} | {offline:.4g} | {warm:.2f} | {cold:.2f} | "
                    f"{res.message.split(', ')[-1] if res.worst_at else '-'} / {res.mesh_size} |")
    return rows


def box_rows() -> list[str]:
    fj, crane = get_model("flexible_joint"), get_model(CRANE)
    rows = ["| model | terms | tf (s) | limit | worst E | at | wall (s) |", "|---|---|---|---|---|---|---|"]
    for model, x0, xf, tf, terms, lim in [
        (fj, START, GOAL, 4.0, ("k=0.8:1.2", "J2=0.9:1.1"), 2.5),
        (crane, [0, 0, 0, 0], [1, 0, 0, 0], 4.0, ("L=0.8:1.2",), 2.0),
        (crane, [0, 0, 0, 0], [1, 0, 0, 0], 4.0, ("L=0.8:1.2", "exact"), 2.0),
        (crane, [0, 0, 0, 0], [1, 0, 0, 0], 4.0, ("L=0.8:1.2", "m=0.3:0.7"), 2.0),
    ]:
        t = time.perf_counter()
        res = plan(PlanRequest(model, x0, xf, tf, terms, lim))
        wall = time.perf_counter() - t
        at = ", ".join(f"{k}={v:.4g}" for k, v in res.worst_at)
        rows.append(f"| {model.name} | `{','.join(terms)}` | {tf:g} | {lim:g} | {res.worst_energy:.4g} | {at} | "
                    f"{wall:.2f} |")
    return rows


def spec_rows() -> list[str]:
    spec = ["--spec-param", "k", "--spec-range", "0.7:1.3", "--spec-max-energy", "1e-5", "--effort-limit", "2.5"]
    rows = ["| command | exit | wall (s) | result |", "|---|---|---|---|"]
    runs = [
        (["plan", FJ_CFG, *spec, "--duration", "auto"], "flexible joint, E ≤ 1e-5, auto"),
        (["plan", FJ_CFG, *spec, "--duration", "3.75"], "flexible joint, E ≤ 1e-5, at 3.75 s"),
        (["plan", CRANE_CFG, "--spec-param", "L", "--spec-range", "0.8:1.2", "--spec-max-energy", "1e-6",
          "--effort-limit", "2", "--duration", "auto"], "crane, E ≤ 1e-6 over L in [0.8, 1.2], \\|F\\| ≤ 2, auto"),
    ]
    for args, label in runs:
        wall, rc, text, data = cli(args)
        chosen = [ln for ln in text.splitlines() if ln.startswith("chosen:") or "spec not met" in ln]
        rows.append(f"| {label} | {rc} | {wall:.1f} | {(chosen[0] if chosen else text.splitlines()[-1])[:220]} |")
        if rc == 0 and "spec" in data:
            for r in [data["spec"]["chosen"]] + data["spec"]["runners_up"]:
                dur = f"{r['duration']:.3f} s" if r["met"] else "not met"
                rows.append(f"| ↳ {r['method']} | | | {dur}; {r['message'][:150]} |")
    return rows


def main() -> None:
    t0 = time.perf_counter()
    body = [generated_by("bench_minimax.py"), "",
            "## Worst-case (minimax) plans", "",
            "Worst residual energy over k in [0.7, 1.3] (the plan's own re-simulation: 81 plants with RK4 at 16 "
            "steps per input interval, local maxima refined), and the independent offline evaluation "
            "(`evaluation.residual`, solve_ivp rtol 1e-11) on 61 plants. The issue's limits: 2.47e-5 (linearised "
            "global minimum), 8.5e-5 exact at nominal; acceptance 2.55e-5 and 8.7e-5.", "",
            *fj_rows(), "", "Boxes and a user's model (4 states):", "", *box_rows(), "",
            "## Spec mode at the limit", "", *spec_rows(), "",
            "## Duration auto", "", "Moved to the `mintime` section (`benchmarks/bench_mintime.py`): the minimum time "
            "by switching times.", "",
            f"(whole benchmark: {time.perf_counter() - t0:.0f} s)"]
    write_section("minimax", body)
    print("\n".join(body))


if __name__ == "__main__":
    main()
