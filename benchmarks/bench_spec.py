"""Spec-mode benchmark: duration needed to meet a residual-energy spec, per method, and the spec search.

Run:  .venv/bin/python benchmarks/bench_spec.py

The paper's flexible joint, 0.1 rad to 0, |u| <= 2.5 N m, k anywhere in
[0.7, 1.3] (31 plants, nonlinear, torque mode). For each method (multi-model,
second order, first order, nominal) and for the ZVD and EI shapers, the
shortest duration whose worst-case residual energy meets each of the specs
1e-4, 3e-5, 1e-5, 3e-6 (5 ms resolution); then the full spec search of
``robust-planner plan --spec-...`` for 1e-5 with its solve time; then both new
methods on their own at 5.5 s. Written to the ``spec`` section of BENCHMARKS.md.
"""
from __future__ import annotations

import math
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from bench_core import write_section  # noqa: E402
from robust_planner.analysis.compare.commands import _peak  # noqa: E402
from robust_planner.analysis.compare import band, natural_frequency, rigid_profile, shaped_profile, shaper  # noqa: E402
from robust_planner.methods.evaluation import end_energies  # noqa: E402
from robust_planner.models import get_model  # noqa: E402
from robust_planner.methods.planning import AUTO, PlanRequest, plan  # noqa: E402
from robust_planner.methods.spec import (SEARCH_OPTIONS, WORST_CASE, MethodResult, Spec, SpecTask,  # noqa: E402
                                         _worst_case_method,
                                         lengthen, methods, search, worst_case)

START, GOAL = [0.1, 0.1, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0]
SPECS = (1e-4, 3e-5, 1e-5, 3e-6)
T_MAX = 10.0


def spec_of(level: float) -> Spec:
    return Spec("k", 0.7, 1.3, level, 2.5, t_max=T_MAX)


def method_row(args: tuple[str, tuple[str, ...]]) -> tuple[str, list[float], list[float]]:
    name, terms = args
    m = get_model("flexible_joint")
    p = m.parameter_values()
    first = plan(PlanRequest(m, START, GOAL, AUTO, terms, 2.5, p, options=replace(SEARCH_OPTIONS, resolution=5e-3, t_max=T_MAX)))
    durations, worsts = [], []
    for level in SPECS:  # loosest first: each search starts from the previous level's plan
        r = lengthen(SpecTask(m, START, GOAL, p, spec_of(level)), MethodResult(name, terms), first, T_MAX)
        durations.append(r.duration)
        worsts.append(r.worst_energy)
        if not r.met:  # a tighter spec cannot be met either
            durations += [math.nan] * (len(SPECS) - len(durations))
            worsts += [r.worst_energy] * (len(SPECS) - len(worsts))
            break
        first = r.plan
    return name, durations, worsts


def shaper_row(kind: str) -> tuple[str, list[float], list[float]]:
    """Shortest base command (to 5 ms) of the shaped command meeting each spec within the effort limit.

    ``SI@V``: the SI shaper of tolerable vibration V designed for the band the range k in [0.7, 1.3] implies.
    """
    m = get_model("flexible_joint")
    p = m.parameter_values()
    w0 = natural_frequency(m, GOAL, p, "torque")
    if kind.startswith("SI@"):
        A, ts = shaper("SI", w0, float(kind[3:]), band=band(m, GOAL, p, "torque", "k", 0.7, 1.3))
    else:
        A, ts = shaper(kind, w0)
    ks = spec_of(1e-5).values

    def make(T0: float):  # type: ignore[no-untyped-def]
        return shaped_profile(rigid_profile(m, np.array(START), np.array(GOAL), p, T0), A, ts)

    def worst(T0: float) -> float:  # torque mode: the residual energy at tf, all plants at once
        return float(end_energies(make(T0), "k", ks).max())

    a, b = 0.01, 10.0  # shortest base within the limit (the peak falls as the base lengthens), to 5 ms
    while b - a > 5e-3:
        mid = round((a + b) / 2, 6)
        a, b = (mid, b) if _peak(make(mid), "torque")[0] > 2.5 else (a, mid)
    lo = b
    durations, worsts = [], []
    for level in SPECS:  # loosest first: each search starts from the previous level's base
        T0 = lo
        w = worst(T0)
        while w > level and T0 + ts[-1] < T_MAX:
            lo, T0 = T0, round(T0 * 1.1 + 0.01, 6)
            w = worst(T0)
        if w > level:
            durations += [math.nan] * (len(SPECS) - len(durations))
            worsts += [w] * (len(SPECS) - len(worsts))
            break
        a, b = (lo, T0) if T0 != lo else (T0, T0)
        while b - a > 5e-3:
            mid = round((a + b) / 2, 6)
            if worst(mid) <= level:
                b = mid
            else:
                a = mid
        durations.append(b + float(ts[-1]))
        worsts.append(worst(b))
        lo = a
    return kind, durations, worsts


SI_VTOLS = (0.1, 0.05, 0.02, 0.01)


def worst_case_row() -> tuple[str, list[float], list[float]]:
    """Spec mode's worst-case (minimax) method: its shortest duration meeting each spec."""
    m = get_model("flexible_joint")
    p = m.parameter_values()
    durations, worsts = [], []
    for level in SPECS:
        spec = spec_of(level)
        r = _worst_case_method(SpecTask(m, START, GOAL, p, spec), WORST_CASE, (f"k={spec.lo:g}:{spec.hi:g}",),
                               spec.t_max)
        durations.append(r.duration)
        worsts.append(r.worst_energy)
    return "worst case (minimax, spec mode's choice)", durations, worsts


def best_si(rows: list[tuple[str, list[float], list[float]]]) -> tuple[str, list[float], list[float]]:
    """Per spec, the shortest of the SI shapers of the tolerable vibrations tried (V in brackets)."""
    durations, worsts, labels = [], [], []
    for i in range(len(SPECS)):
        best = min(rows, key=lambda r: r[1][i] if math.isfinite(r[1][i]) else math.inf)
        durations.append(best[1][i])
        worsts.append(best[2][i])
        labels.append(best[0][3:])
    return f"SI (best of V = {', '.join(f'{v:g}' for v in SI_VTOLS)}: " + ", ".join(labels) + ")", durations, worsts


def main() -> None:
    t0 = time.perf_counter()
    ms = [(n, t) for n, t in methods(spec_of(1e-5)) if n != WORST_CASE]
    with ProcessPoolExecutor(2) as pool:
        si = list(pool.map(shaper_row, [f"SI@{v:g}" for v in SI_VTOLS]))
        rows = [worst_case_row()] + list(pool.map(method_row, ms)) + list(pool.map(shaper_row, ["ZVD", "EI"]))
    rows.append(best_si(si))
    table_s = time.perf_counter() - t0
    head = "| method | " + " | ".join(f"E ≤ {s:g}" for s in SPECS) + " |"
    lines = [f"Generated by `benchmarks/bench_spec.py` on {time.strftime('%Y-%m-%d')}. Flexible joint, 0.1 rad to 0, "
             f"|u| ≤ 2.5 N m, k anywhere in [0.7, 1.3] (worst case over 31 plants of the nonlinear model, torque "
             f"mode). Shortest duration (s, 5 ms resolution) meeting each residual-energy spec; — = not met within "
             f"{T_MAX:g} s (worst case reached in brackets).", "", head, "|---" * (len(SPECS) + 1) + "|"]
    for name, durations, worsts in rows:
        cells = [f"{d:.3f}" if math.isfinite(d) else f"— ({w:.2g})" for d, w in zip(durations, worsts)]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    lines += ["", f"Table computed in {table_s:.0f} s (2 processes).", ""]
    print("\n".join(lines), flush=True)

    m = get_model("flexible_joint")
    t1 = time.perf_counter()
    res = search(SpecTask(m, START, GOAL, m.parameter_values(), Spec("k", 0.7, 1.3, 1e-5, 2.5)))
    lines += ["### Spec search: `robust-planner plan config/flexible_joint.yaml --spec-param k --spec-range 0.7:1.3 "
              "--spec-max-energy 1e-5 --effort-limit 2.5 --duration auto`", "",
              f"Result: **{res.message}** (peak effort {res.plan.peak_effort:.4f}), searched in "
              f"{res.solve_time_s:.0f} s on 2 processes." if res.success else f"Result: {res.message}", "",
              "| method | duration [s] | worst residual energy | at k | probes | note |", "|---|---|---|---|---|---|"]
    for r in ([res.method] if res.method else []) + res.runners_up:
        d = f"{r.duration:.3f}" if r.met else "—"
        w = f"{r.worst_energy:.3e}" if math.isfinite(r.worst_energy) else "—"
        at = f"{r.worst_at:g}" if math.isfinite(r.worst_at) else "—"
        lines.append(f"| {r.name} | {d} | {w} | {at} | {r.probes} | {r.message} |")
    lines += ["", "### The new methods on their own at 5.5 s", "",
              "| method | terms | worst residual energy over k in [0.7, 1.3] | at k | peak effort | solve [s] |",
              "|---|---|---|---|---|---|"]
    for name, terms in ms[:3]:  # the multi-model and second-order methods
        t = time.perf_counter()
        r = plan(PlanRequest(m, START, GOAL, 5.5, terms, 2.5))
        dt = time.perf_counter() - t
        w, at = worst_case(r, spec_of(1e-5)) if r.success else (math.nan, math.nan)
        lines.append(f"| {name} | `{','.join(terms)}` | {w:.3e} | {at:g} | {r.peak_effort:.4f} | {dt:.2f} |")
    lines += ["", f"Whole benchmark: {time.perf_counter() - t0:.0f} s (spec search alone: "
                  f"{time.perf_counter() - t1:.0f} s with the 5.5 s table)."]
    write_section("spec", lines)
    print("\n".join(lines))


if __name__ == "__main__":
    main()
