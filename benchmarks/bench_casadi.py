"""Warm solve against a generic direct solver (CasADi + IPOPT), in one process; ~1 min.

Run:  .venv/bin/python benchmarks/bench_casadi.py

The robust constrained flexible joint (0.1 rad to 0, tf 3.75 s, |u| <= 2.5, robust to k: the state
augmented with S = dx/dk, S(0) = 0 and the reachable conditions at tf, here x(tf) = goal,
S_q1(tf) = S_w1(tf) = 0, the others implied) is solved

* by the planner (``plan``: Pontryagin's boundary value problem, two-stage solve_bvp, validation by
  re-simulation included), and
* by CasADi + IPOPT: Radau collocation of degree 3 on N = 120 intervals (the input a variable at every
  collocation point, bounded there, the cost by the Radau quadrature), the same augmented dynamics
  from the same sympy model, exact Hessian, the sensitivity end conditions as above, started each time
  from the same rigid-motion guess (never from a previous solution); twice: with the NLP expanded to
  SX (``expand``, CasADi's advice for speed) and as Opti's MX graph. The ratio is taken to the faster.

Each timed run solves from scratch (no result cache); medians of 15 runs, the solvers in turn. The accuracy is J against
the reference 3.5227293 (the planner at tol 1e-7, BENCHMARKS.md "Accuracy of J").
Written to the ``casadi`` section of BENCHMARKS.md.
"""
from __future__ import annotations

import statistics
import sys
import time
from pathlib import Path

import numpy as np
import sympy as sp

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from bench_core import write_section  # noqa: E402
from robust_planner.models import get_model  # noqa: E402
from robust_planner.dynamics.sensitivity import augment  # noqa: E402
from robust_planner.methods.planning import DEFAULT_TOL, plan, PlanOptions, PlanRequest  # noqa: E402

J_REF = 3.5227293
EQUAL_TOL = 1e-4
"""The planner's solve_bvp tolerance at which its J error (2.5e-7) is about CasADi's at N = 120 (3.8e-7)."""
TF, GAMMA, N, DEGREE = 3.75, 2.5, 120, 3
START = [0.1, 0.1, 0.0, 0.0]


def casadi_solver(expand: bool = True):  # type: ignore[no-untyped-def]
    """A solve function of the CasADi + IPOPT problem; ``expand``: the NLP's functions expanded to SX (CasADi's
    advice for speed: 20-25 % faster here than the MX graph of ``Opti``)."""
    import casadi as ca

    model = get_model("flexible_joint")
    aug = augment(model, ("k",))
    nz = aug.N
    Z, U, P = ca.SX.sym("z", nz), ca.SX.sym("u"), ca.SX.sym("p", 3)
    fl = sp.lambdify((aug.z, model.inputs, model.params), list(aug.F))
    f = ca.Function("f", [Z, U, P], [ca.vertcat(*fl([Z[i] for i in range(nz)], [U], [P[i] for i in range(3)]))])
    tau = ca.collocation_points(DEGREE, "radau")
    C, D, B = ca.collocation_coeff(tau)
    h = TF / N
    opti = ca.Opti()
    Zs = opti.variable(nz, N + 1)
    Uc = [opti.variable(1, DEGREE) for _ in range(N)]  # the input at the collocation points
    Zc = [opti.variable(nz, DEGREE) for _ in range(N)]
    p = np.array([1.0, 1.0, 1.0])
    J = 0
    for k in range(N):
        Zk = Zs[:, k]
        Zp = ca.horzcat(Zk, Zc[k])
        for j in range(DEGREE):
            opti.subject_to(h * f(Zc[k][:, j], Uc[k][j], p) == ca.mtimes(Zp, C[:, j]))
            J += h * float(B[j]) * Uc[k][j] ** 2 / 2  # Radau quadrature of the cost
        opti.subject_to(Zs[:, k + 1] == ca.mtimes(Zp, D))
        opti.subject_to(opti.bounded(-GAMMA, Uc[k], GAMMA))
    opti.subject_to(Zs[:, 0] == np.concatenate([START, np.zeros(4)]))
    opti.subject_to(Zs[:4, N] == 0)
    opti.subject_to(Zs[4, N] == 0)  # d(q1)/dk
    opti.subject_to(Zs[6, N] == 0)  # d(w1)/dk (the link's are implied)
    opti.minimize(J)
    opti.solver("ipopt", {"print_time": 0, "expand": expand}, {"print_level": 0, "sb": "yes", "tol": 1e-10})
    guess = np.outer(np.ones(nz), np.zeros(N + 1))
    s = np.linspace(0, 1, N + 1)
    guess[0] = guess[1] = 0.1 * (1 - (3 * s**2 - 2 * s**3))

    def solve() -> float:
        opti.set_initial(Zs, guess)
        for zc, uc in zip(Zc, Uc):
            opti.set_initial(zc, np.zeros((nz, DEGREE)))
            opti.set_initial(uc, np.zeros((1, DEGREE)))
        sol = opti.solve()
        return float(sol.value(J))

    return solve


def timed(fns, repeats: int = 15) -> list[tuple[float, float, float]]:  # type: ignore[no-untyped-def]
    """Median and min time (s) and the last value of each function, run in turn (interleaved, so that a
    change of the machine's speed during the run affects both alike), after one untimed warm-up each."""
    values = [fn() for fn in fns]
    ts: list[list[float]] = [[] for _ in fns]
    for _ in range(repeats):
        for i, fn in enumerate(fns):
            t = time.perf_counter()
            values[i] = fn()
            ts[i].append(time.perf_counter() - t)
    return [(statistics.median(t), min(t), v) for t, v in zip(ts, values)]


def main() -> None:
    fj = get_model("flexible_joint")

    def ours(tol: float = DEFAULT_TOL) -> float:
        res = plan(PlanRequest(fj, START, [0, 0, 0, 0], TF, ("k",), GAMMA, options=PlanOptions(tol=tol)))
        assert res.success, res.message
        return res.cost

    results = timed([ours, lambda: ours(EQUAL_TOL), casadi_solver(expand=True), casadi_solver(expand=False)])
    (ours_med, _, _), (equal_med, _, _), peers = results[0], results[1], results[2:]
    labels = ["robust_planner `plan` (solve_bvp, validation included)",
              f"robust_planner `plan`, tol {EQUAL_TOL:g} (J about as accurate as CasADi's)",
              f"CasADi + IPOPT, Radau degree {DEGREE}, N = {N}, expanded to SX",
              f"CasADi + IPOPT, Radau degree {DEGREE}, N = {N}, MX (Opti's default)"]
    best = min(med for med, _, _ in peers)
    body = [f"Generated by `benchmarks/bench_casadi.py` on {time.strftime('%Y-%m-%d')}: the robust constrained "
            "flexible joint (tf 3.75 s, |u| ≤ 2.5, robust to k), each solve from scratch, 15 runs each in one "
            "process, the solvers in turn.", "",
            "| solver | median (ms) | min (ms) | J | rel. error of J |", "|---|---|---|---|---|"]
    body += [f"| {label} | {med * 1e3:.1f} | {mn * 1e3:.1f} | {j:.7f} | {abs(j - J_REF) / J_REF:.1e} |"
             for label, (med, mn, j) in zip(labels, results)]
    body += ["", f"Ratio fastest CasADi / robust_planner (medians): **{best / ours_med:.2f}** with the planner's "
             f"default tolerance, {best / equal_med:.2f} at equal accuracy (tol {EQUAL_TOL:g})."]
    write_section("casadi", body)
    print("\n".join(body))


if __name__ == "__main__":
    main()
