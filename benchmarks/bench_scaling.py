"""How the cost of a plan grows: robustness terms, states, duration; ~5 min on 2 cores.

Run:  .venv/bin/python benchmarks/bench_scaling.py

Three sweeps, each plan solved twice in this process: the first solve includes the symbolic
derivation (with an empty derived-code cache), the second is the warm solve (derived system cached):

* plant copies: the flexible joint with 1 to 6 copies ``k@v`` spread over [0.7, 1.3], tf = 6 s, no limit;
  and the worst-case (minimax) plan with the same number of plant copies fixed (no exchange);
* states: chains of 1, 2 and 4 masses (2, 4, 8 states; linear springs, the first mass driven, the
  1-mass chain tied to the ground), robust to the spring stiffness k, tf of about 1.5 periods of the
  slowest mode, no limit;
* duration: the flexible joint robust to k with |u| <= 2.5 at tf from 3.6 s to 10 s.

Written to the ``scaling`` section of BENCHMARKS.md.
"""
from __future__ import annotations

import math
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import sympy as sp

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))
os.environ["ROBUST_PLANNER_CACHE_DIR"] = tempfile.mkdtemp(prefix="bench-scaling-")  # cold derivations

from bench_core import write_section  # noqa: E402
from robust_planner.methods import minimax  # noqa: E402
from robust_planner.methods import warm as warm_starts  # noqa: E402
from robust_planner.models import get_model  # noqa: E402
from robust_planner.models.base import A_REF, Joint, Model  # noqa: E402
from robust_planner.methods.planning import plan, PlanRequest  # noqa: E402


def chain(masses: int) -> Model:
    """``masses`` unit masses in a row, springs ``k`` between neighbours; force ``F`` on the first.

    One mass is tied to the ground by its spring (a mass-spring); longer chains are free.
    """
    q = sp.symbols(f"q1:{masses + 1}", real=True)
    v = sp.symbols(f"v1:{masses + 1}", real=True)
    F = sp.Symbol("F", real=True)
    k = sp.Symbol("k", positive=True)
    springs = [(q[i + 1] - q[i]) for i in range(masses - 1)] or [-q[0]]
    acc = []
    for i in range(masses):
        force = F if i == 0 else 0
        if masses == 1:
            force += k * springs[0]
        else:
            if i > 0:
                force -= k * springs[i - 1]
            if i < masses - 1:
                force += k * springs[i]
        acc.append(force)
    energy = sum(vi**2 for vi in v) / 2 + k * sum(s**2 for s in springs) / 2
    if masses == 1:
        energy = energy - F * q[0]
    return Model(name=f"chain{masses}", states=tuple(q) + tuple(v), state_units=("m",) * masses + ("m/s",) * masses,
                 inputs=(F,), input_units=("N",), params=(k,), nominal=(1.0,), param_units=("N/m",),
                 f=sp.Matrix(list(v) + acc), joints=tuple(Joint(f"m{i + 1}", f"q{i + 1}", f"v{i + 1}",
                                                                actuated=i == 0) for i in range(masses)),
                 effort_input="F", energy=energy, rigid_effort=masses * A_REF,
                 description=f"chain of {masses} masses")


def timed(model: Model, x0, xf, tf, terms, limit):
    warm_starts.STORE.clear()  # the first plan of a row is cold: no plan of an earlier row as its guess
    t = time.perf_counter()
    cold = plan(PlanRequest(model, x0, xf, tf, terms, limit))
    t_cold = time.perf_counter() - t
    warm, t_warm = warm_median(lambda: plan(PlanRequest(model, x0, xf, tf, terms, limit)))
    NEXT[id(warm)] = next_median(lambda start: plan(PlanRequest(model, start, xf, tf, terms, limit)), x0, xf)
    return cold, t_cold, warm, t_warm


NEXT: dict[int, str] = {}
"""The next-request cell of a row, by the id of its warm result."""


def next_median(run, x0, xf) -> str:
    """Median wall time of WARM_RUNS new requests of the class: the k-th starts k % further from the goal
    (``x0 - 0.01 k (xf - x0)``), each warm-started from the cold plan of the class (methods/warm.py); how many
    failed."""
    x0, xf = np.asarray(x0, dtype=float), np.asarray(xf, dtype=float)
    times, failed = [], 0
    for k in range(1, WARM_RUNS + 1):
        t = time.perf_counter()
        res = run(list(x0 - 0.01 * k * (xf - x0)))
        times.append(time.perf_counter() - t)
        failed += not res.success
    return f"{np.median(times):.3f}" + (f" ({failed} of {WARM_RUNS} failed)" if failed else "")


WARM_RUNS = 5
"""Warm plans per row: the table shows their median."""


def warm_median(run):
    """``(result, median wall time of WARM_RUNS calls of run)``."""
    times = []
    for _ in range(WARM_RUNS):
        t = time.perf_counter()
        warm = run()
        times.append(time.perf_counter() - t)
    return warm, float(np.median(times))


WARM: dict[str, tuple[float, float]] = {}
"""Each row's warm time (s) and J, by label, for the comparison with the pure-Python fallback."""


def row(label: str, res, t_cold: float, t_warm: float, n_aug: str, cold=None) -> str:
    """One table row; ``cold``, the first plan, for its derivation and compilation times."""
    WARM[label] = (t_warm, float(res.cost))
    ok = "yes" if res.success else f"no: {res.message[:60]}"
    split = (cold or res).timings if cold is not None else {}
    spent = f"{split.get('derivation', 0.0):.2f} / {split.get('compilation', 0.0):.2f}" if split else "–"
    nxt = NEXT.get(id(res))
    return (f"| {label} | {n_aug} | {t_cold:.2f} | {spent} | {t_warm:.3f} | "
            f"{nxt or '–'} | {res.mesh_size} | {ok} |")


HEAD = ["| case | augmented states | first plan (s, with derivation) | of which derivation / compilation (s) "
        "| warm plan (s, median of 5) | next request (s, median of 5) | mesh | success |",
        "|---|---|---|---|---|---|---|---|"]


def copies_rows() -> list[str]:
    fj = get_model("flexible_joint")
    rows = list(HEAD)
    for c in range(1, 7):
        terms = tuple(f"k@{v:.4g}" for v in (np.linspace(0.7, 1.3, c) if c > 1 else [1.3]))
        res, tc, warm, tw = timed(fj, [0.1, 0.1, 0, 0], [0, 0, 0, 0], 6.0, terms, None)
        rows.append(row(f"{c} cop{'y' if c == 1 else 'ies'} `{','.join(terms)}`", warm, tc, tw, str(4 * (1 + c)),
                        res))
    return rows


def minimax_rows() -> list[str]:
    fj = get_model("flexible_joint")
    p = fj.parameter_values()
    rows = ["| plant copies | convex steps | wall (s) | worst E (re-simulated) |", "|---|---|---|---|"]
    saved = minimax.GRID_PER_AXIS, minimax.MAX_EXCHANGES
    try:
        minimax.MAX_EXCHANGES = 0
        for per in (3, 5, 7, 9, 13):
            minimax.GRID_PER_AXIS = per
            wc = minimax.WorstCase((minimax.Range("k", 0.7, 1.3),))
            problem = minimax.MinimaxProblem(fj, [0.1, 0.1, 0, 0], [0, 0, 0, 0], 3.75, 2.5, p, wc)
            minimax.solve(problem)  # builds the subproblem
            t = time.perf_counter()
            out = minimax.solve(problem)
            rows.append(f"| {len(out.copies)} | {out.iterations} | {time.perf_counter() - t:.2f} | "
                        f"{out.validation.worst_energy:.4g} |")
    finally:
        minimax.GRID_PER_AXIS, minimax.MAX_EXCHANGES = saved
    return rows


def states_rows() -> list[str]:
    rows = list(HEAD)
    for masses in (1, 2, 4):
        m = chain(masses)
        n = 2 * masses
        # slowest mode: 1 mass omega = 1; a free chain's lowest flexible mode 2 sin(pi / (2 masses))
        omega = 1.0 if masses == 1 else 2 * math.sin(math.pi / (2 * masses))
        tf = round(1.5 * 2 * math.pi / omega, 3)
        x0 = [0.0] * n
        xf = [0.0] * n if masses == 1 else [1.0] * masses + [0.0] * masses
        if masses == 1:
            x0 = [1.0, 0.0]
        res, tc, warm, tw = timed(m, x0, xf, tf, ("k",), None)
        rows.append(row(f"{n} states ({masses} mass{'es' if masses > 1 else ''}), tf {tf:g} s", warm, tc, tw, cold=res,
                        n_aug=
                        str(2 * n)))
    return rows


def duration_rows() -> list[str]:
    fj = get_model("flexible_joint")
    rows = list(HEAD)
    for tf in (3.6, 3.75, 4.5, 6.0, 10.0):
        res, tc, warm, tw = timed(fj, [0.1, 0.1, 0, 0], [0, 0, 0, 0], tf, ("k",), 2.5)
        rows.append(row(f"robust k, \\|u\\| ≤ 2.5, tf {tf:g} s", warm, tc, tw, "8", res))
    return rows


def crane_rows() -> list[str]:
    """The two cranes of examples/, as a user plans them from their model files (config values)."""
    from robust_planner.files.config import load_config

    rows = list(HEAD)
    for path, label, aug, limit in (("xy_crane.yaml", "XY crane, 2 inputs, robust to L, \\|F\\| ≤ 3 N, 4 s", "16", 3.0),
                                    ("double_pendulum_crane.yaml", "double-pendulum crane, robust to L2, 5 s", "12", None),
                                    ("double_pendulum_crane.yaml", "the same, \\|F\\| ≤ 0.5 N (after the unlimited)",
                                     "12", 0.5)):
        cfg = load_config(ROOT / "examples" / path).with_(effort_limit=limit or 0.0)  # 0: none
        warm_starts.STORE.clear()
        t = time.perf_counter()
        cold = cfg.plan()
        tc = time.perf_counter() - t
        warm, tw = warm_median(cfg.plan)
        NEXT[id(warm)] = next_median(cfg.plan, cfg.start_state, cfg.goal_state)
        rows.append(row(label, warm, tc, tw, aug, cold))
    return rows


def fallback_rows() -> list[str]:
    """The same plans in a child process with ``ROBUST_PLANNER_KERNELS=python`` (numpy functions, the Python
    integrator), warm times and J against the compiled plans'."""
    import json
    import subprocess

    env = {**os.environ, "ROBUST_PLANNER_KERNELS": "python"}
    out = subprocess.run([sys.executable, __file__, "--fallback"], env=env, capture_output=True, text=True, check=True)
    slow = json.loads(out.stdout.strip().splitlines()[-1])
    rows = ["| case | warm, compiled (s) | warm, pure-Python fallback (s) | J, relative difference |", "|---|---|---|---|"]
    for label, (t_fast, j_fast) in WARM.items():
        if label in slow:
            t_slow, j_slow = slow[label]
            rows.append(f"| {label} | {t_fast:.3f} | {t_slow:.3f} | {abs(j_slow - j_fast) / abs(j_fast):.1e} |")
    return rows


def main() -> None:
    import json

    if sys.argv[1:] == ["--fallback"]:
        copies_rows(), states_rows(), crane_rows()
        print(json.dumps(WARM))
        return
    t0 = time.perf_counter()
    body = [f"Generated by `benchmarks/bench_scaling.py` on {time.strftime('%Y-%m-%d')}. First plan: with the "
            "symbolic derivation (empty derived-code cache); warm plan: the same request again (system cached, "
            "no result cache; the median of 5), which starts from its own last plan (methods/warm.py) and so needs "
            "no Newton step; next request: 5 new requests of the class, the k-th starting k % further from the "
            "goal, each warm-started from the row's cold plan (the median; failures counted). Mesh: nodes of the final "
            "collocation mesh.", "",
            "### Plant copies (flexible joint, tf 6 s, no limit)", "", *copies_rows(), "",
            "### Worst-case plans against their plant copies (flexible joint, tf 3.75 s, \\|u\\| ≤ 2.5, no exchange)",
            "", *minimax_rows(), "",
            "### States (chains robust to k, no limit)", "", *states_rows(), "",
            "### Duration (flexible joint robust to k, \\|u\\| ≤ 2.5)", "", *duration_rows(), "",
            "### Cranes (model files of examples/, robust to a rope length)", "", *crane_rows(), "",
            "### The pure-Python fallback (`ROBUST_PLANNER_KERNELS=python`, a second process, the same requests)", "",
            *fallback_rows(), "",
            f"(whole benchmark {time.perf_counter() - t0:.0f} s)"]
    write_section("scaling", body)
    print("\n".join(body))


if __name__ == "__main__":
    main()
