"""Core benchmark: the paper's tables and the plan latency, written to BENCHMARKS.md.

Run:  .venv/bin/python benchmarks/bench_core.py [--repeats 15]

* latency of each paper case: cold (first plan in a fresh process, symbolic
  derivation included) and warm (derived functions cached), medians;
* accuracy of the robust constrained flexible-joint cost J against a
  reference solved with tol = 1e-7;
* residual tables of paper sections III and IV, two-parameter robustness.
"""
from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from robust_planner.methods.evaluation import residual  # noqa: E402
from robust_planner.models import get_model  # noqa: E402
from robust_planner.analysis.plotting import plot_sweep  # noqa: E402
from robust_planner.methods.planning import DEFAULT_TOL, plan, PlanOptions, PlanRequest  # noqa: E402

FJ_S, FJ_G = [0.1, 0.1, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0]
MS_S, MS_G = [1.0, 0.0], [0.0, 0.0]
CASES = {
    "III nominal (mass-spring, tf=2)": ("mass_spring", MS_S, MS_G, 2.0, (), None),
    "III robust k (mass-spring, tf=2)": ("mass_spring", MS_S, MS_G, 2.0, ("k",), None),
    "IV nominal (tf=2)": ("flexible_joint", FJ_S, FJ_G, 2.0, (), None),
    "IV nominal, u≤2.5 (tf=2)": ("flexible_joint", FJ_S, FJ_G, 2.0, (), 2.5),
    "IV robust k (tf=3.75)": ("flexible_joint", FJ_S, FJ_G, 3.75, ("k",), None),
    "IV robust k, u≤2.5 (tf=3.75)": ("flexible_joint", FJ_S, FJ_G, 3.75, ("k",), 2.5),
}

COLD = """
import json, sys, time
sys.path.insert(0, {root!r})
t0 = time.perf_counter()
from robust_planner.models import get_model
from robust_planner.methods.planning import PlanRequest, plan
t1 = time.perf_counter()
r = plan(PlanRequest(get_model({model!r}), {s!r}, {g!r}, {tf!r}, {rob!r}, {lim!r}))
print(json.dumps({{"plan_s": time.perf_counter() - t1, "import_s": t1 - t0, "ok": r.success}}))
"""


def run(case):
    model, s, g, tf, rob, lim = case
    return plan(PlanRequest(get_model(model), s, g, tf, rob, lim))


def latency(repeats: int) -> list[str]:
    rows = ["| case | cold plan (s) | warm median (ms) | warm min (ms) | mesh | J |",
            "|---|---|---|---|---|---|"]
    for name, case in CASES.items():
        colds = []
        for _ in range(3):
            out = subprocess.run([sys.executable, "-c", COLD.format(root=str(ROOT), model=case[0], s=case[1],
                                  g=case[2], tf=case[3], rob=case[4], lim=case[5])],
                                 capture_output=True, text=True, check=True)
            colds.append(json.loads(out.stdout)["plan_s"])
        run(case)
        warm = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            r = run(case)
            warm.append(time.perf_counter() - t0)
            assert r.success, r.message
        rows.append(f"| {name} | {statistics.median(colds):.2f} | {statistics.median(warm) * 1e3:.1f} | "
                    f"{min(warm) * 1e3:.1f} | {r.mesh_size} | {r.cost:.9f} |")
    return rows


def accuracy() -> list[str]:
    case = CASES["IV robust k, u≤2.5 (tf=3.75)"]
    model, s, g, tf, rob, lim = case
    ref = plan(PlanRequest(get_model(model), s, g, tf, rob, lim, options=PlanOptions(tol=1e-7, max_nodes=200000)))
    rows = [f"Reference: tol = 1e-7, mesh {ref.mesh_size}, J = {ref.cost:.12f}, goal error {ref.goal_error:.1e}.",
            "", "| solve_bvp tol | J | rel. error of J | goal error | mesh |", "|---|---|---|---|---|"]
    for tol in (1e-3, 1e-4, 3e-5, DEFAULT_TOL, 1e-6):
        r = plan(PlanRequest(get_model(model), s, g, tf, rob, lim, options=PlanOptions(tol=tol)))
        mark = " (default)" if tol == DEFAULT_TOL else ""
        rel = f"{abs(r.cost - ref.cost) / ref.cost:.1e}" if r.success else "failed"
        rows.append(f"| {tol:g}{mark} | {r.cost:.10f} | {rel} | {r.goal_error:.1e} | {r.mesh_size} |")
    nus = []
    for nu in (1e-6, 1e-9, 1e-10):
        r = plan(PlanRequest(get_model(model), s, g, tf, rob, lim, options=PlanOptions(nu=nu, tol=1e-7, max_nodes=200000)))
        nus.append(f"nu = {nu:g}: J = {r.cost:.10f}")
    rows += ["", "Effect of the saturation smoothing at tol = 1e-7: " + "; ".join(nus) + "."]
    return rows


def tables(outdir: Path) -> list[str]:
    fj = get_model("flexible_joint")
    plans = {n: run(CASES[c]) for n, c in [
        ("nominal", "IV nominal (tf=2)"), ("nominal u≤2.5", "IV nominal, u≤2.5 (tf=2)"),
        ("robust", "IV robust k (tf=3.75)"), ("robust u≤2.5", "IV robust k, u≤2.5 (tf=3.75)")]}
    ks = np.round(np.linspace(0.7, 1.3, 7), 3)
    lines = []
    for mode in ("torque", "position"):
        lines += ["", f"Residual energy E = T + U (J), flexible joint, {mode} mode:", "",
                  "| plan | " + " | ".join(f"k={k:g}" for k in ks) + " |", "|---" * (len(ks) + 1) + "|"]
        curves = {}
        for name, r in plans.items():
            prof = r.profile()
            es = [residual(prof, {"k": float(k)}, mode).residual_energy for k in ks]
            curves[name] = es
            lines.append(f"| {name} | " + " | ".join(f"{e:.2e}" for e in es) + " |")
        fine = np.linspace(0.7, 1.3, 25)
        plot_sweep("k", fine, {n: [residual(r.profile(), {"k": float(k)}, mode).residual_energy for k in fine]
                               for n, r in plans.items()}, outdir / f"residual_energy_{mode}.png")
    lines += ["", "Peak-to-peak residual vibration at k = 1.3 (rad, settle window 10 s):", "",
              "| plan | mode | motor | link |", "|---|---|---|---|"]
    for name, r in plans.items():
        for mode in ("torque", "position"):
            e = residual(r.profile(), {"k": 1.3}, mode)
            lines.append(f"| {name} | {mode} | {e.peak_to_peak['motor']:.4f} | {e.peak_to_peak['link']:.4f} |")
    # section III
    ms = get_model("mass_spring")
    nom, rob = run(CASES["III nominal (mass-spring, tf=2)"]), run(CASES["III robust k (mass-spring, tf=2)"])
    ks3 = np.round(np.linspace(0.3, 1.7, 8), 2)
    lines += ["", "Paper III: peak residual |q| of the mass after tf (m):", "",
              "| plan | goal error | " + " | ".join(f"k={k:g}" for k in ks3) + " |", "|---" * (len(ks3) + 2) + "|"]
    for name, r in (("nominal", nom), ("robust k", rob)):
        lines.append(f"| {name} | {r.goal_error:.1e} | " + " | ".join(
            f"{residual(r.profile(), {'k': float(k)}).peak['mass']:.4f}" for k in ks3) + " |")
    both = plan(PlanRequest(ms, MS_S, MS_G, 2.0, ("k", "m")))
    lines += ["", f"Mass-spring robust to k and m: {both.summary()}", ""]
    for d in both.conditions.dropped:
        lines.append(f"- {d.kind}: {d.reason}")
    lines += ["", "Peak residual |q| (m) on a 3 x 3 grid, k-only plan / (k, m) plan:", "",
              "| | m=0.8 | m=1.0 | m=1.2 |", "|---|---|---|---|"]
    for k in (0.8, 1.0, 1.2):
        cells = []
        for m in (0.8, 1.0, 1.2):
            a = residual(rob.profile(), {"k": k, "m": m}).peak["mass"]
            b = residual(both.profile(), {"k": k, "m": m}).peak["mass"]
            cells.append(f"{a:.4f} / {b:.4f}")
        lines.append(f"| k={k:g} | " + " | ".join(cells) + " |")
    kj = plan(PlanRequest(fj, FJ_S, FJ_G, 3.75, ("k", "J2"), 2.5))
    lines += ["", f"Flexible joint asked to be robust to k and J2: {kj.summary()}", ""]
    for d in kj.conditions.dropped:
        lines.append(f"- {d.kind}: {d.reason}")
    return lines


def generated_by(script: str) -> str:
    """The first line of a section: which script, when, on what."""
    import platform

    return (f"Generated by `benchmarks/{script}` on {time.strftime('%Y-%m-%d')} "
            f"({platform.machine()}, Python {platform.python_version()}).")


def cli(args: list[str], env: dict[str, str] | None = None) -> tuple[float, int, str, dict]:
    """Run ``robust-planner ARGS --out TMP`` in a new interpreter: wall time (s), exit code, output, the JSON."""
    import os
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "p.json"
        t = time.perf_counter()
        proc = subprocess.run([sys.executable, "-m", "robust_planner.cli", *args, "--out", str(out)],
                              capture_output=True, text=True, cwd=ROOT, env={**os.environ, **(env or {})})
        wall = time.perf_counter() - t
        data = json.loads(out.read_text()) if out.exists() else {}
    return wall, proc.returncode, (proc.stdout + proc.stderr).strip(), data


def startup_wall(runs: int = 3) -> float:
    """(s) Median wall time of ``robust-planner --help`` in a new interpreter: the start and imports that every
    command line pays before it plans (measured, since it varies several-fold with the machine's load)."""
    import os

    walls = []
    for _ in range(runs):
        t = time.perf_counter()
        subprocess.run([sys.executable, "-m", "robust_planner.cli", "--help"], capture_output=True, cwd=ROOT,
                       env=dict(os.environ), check=True)
        walls.append(time.perf_counter() - t)
    return statistics.median(walls)


def private_ros_domain(lo: int, hi: int) -> int:
    """A ROS_DOMAIN_ID drawn from [lo, hi], set in ``os.environ`` with loopback discovery and a short lease
    (the benchmark keeps DDS on this machine); call it before rclpy is imported. Returns the domain."""
    import os
    import random

    from robust_planner.ros import confined_env

    domain = random.randint(lo, hi)
    os.environ.update(confined_env(os.environ, domain, short_lease=True))
    return domain


def write_section(name: str, body: list[str]) -> None:
    path = ROOT / "BENCHMARKS.md"
    text = path.read_text() if path.exists() else "# Benchmarks\n"
    start, end = f"<!-- {name}:start -->", f"<!-- {name}:end -->"
    block = "\n".join([start, *body, end])
    if start in text:
        text = text[: text.index(start)] + block + text[text.index(end) + len(end):]
    else:
        text = text.rstrip() + "\n\n" + block + "\n"
    path.write_text(text)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=15)
    args = ap.parse_args()
    outdir = ROOT / "benchmarks"
    import platform
    header = [f"Machine: {platform.processor() or platform.machine()}, Python {platform.python_version()}, "
              f"numpy {np.__version__}; generated by `benchmarks/bench_core.py` on "
              f"{time.strftime('%Y-%m-%d')}.", ""]
    body = header + ["## Plan latency", "", *latency(args.repeats), "", "## Accuracy of J (robust, u ≤ 2.5)", "",
                     *accuracy(), "", "## Paper tables", *tables(outdir), "",
                     "![residual energy, torque mode](benchmarks/residual_energy_torque.png)",
                     "![residual energy, position mode](benchmarks/residual_energy_position.png)"]
    write_section("core", body)
    print("\n".join(body))


if __name__ == "__main__":
    main()
