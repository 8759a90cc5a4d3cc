"""Warm solve against a generic direct solver (CasADi + IPOPT), in one process; ~2 min.

Run:  .venv/bin/python benchmarks/bench_casadi.py

The robust constrained flexible joint (0.1 rad to 0, tf 3.75 s, |u| <= 2.5, robust to k: the state
augmented with S = dx/dk, S(0) = 0 and the reachable conditions at tf, here x(tf) = goal,
S_q1(tf) = S_w1(tf) = 0, the others implied) is solved

* by the planner (``plan``: Pontryagin's boundary value problem, two-stage collocation, validation by
  re-simulation included), with its compiled kernels and, in a second process with
  ``ROBUST_PLANNER_KERNELS=python``, with the pure-Python fallback;
* by CasADi + IPOPT as a CasADi user sets it up for speed: an ``nlpsol`` on an SX graph built directly,
  the w/g vectors assembled by hand, Radau collocation of degree 3 on N = 120 intervals, the input a
  variable at every collocation point (bounded there), the cost by the Radau quadrature, the rigid-motion
  guess (a smoothstep from the start to the goal, its velocity, zero sensitivities and input) at every
  node and every collocation point, IPOPT's default options (``print_level 0``);
* and, for reference, by the same transcription through Opti's MX graph (the setup of earlier runs: tol
  1e-10, a zero guess at the collocation points).

The ratio is taken to the fastest CasADi variant. Each timed run solves from scratch (no result cache);
medians of 15 runs, the solvers in turn (interleaved). The accuracy is J against the reference
3.5227293 (the planner at tol 1e-7, BENCHMARKS.md "Accuracy of J").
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


def augmented_function():  # type: ignore[no-untyped-def]
    """``(f, nz)``: the flexible joint augmented for k as a CasADi SX ``f(z, u, p)``, and its state size."""
    import casadi as ca

    model = get_model("flexible_joint")
    aug = augment(model, ("k",))
    nz = aug.N
    Z, U, P = ca.SX.sym("z", nz), ca.SX.sym("u"), ca.SX.sym("p", 3)
    fl = sp.lambdify((aug.z, model.inputs, model.params), list(aug.F))
    return ca.Function("f", [Z, U, P], [ca.vertcat(*fl([Z[i] for i in range(nz)], [U], [P[i] for i in range(3)]))]), nz


def casadi_solver(expand: bool = True):  # type: ignore[no-untyped-def]
    """A solve function of the CasADi + IPOPT problem; ``expand``: the NLP's functions expanded to SX (CasADi's
    advice for speed: 20-25 % faster here than the MX graph of ``Opti``)."""
    import casadi as ca

    f, nz = augmented_function()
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


def nlpsol_solver():  # type: ignore[no-untyped-def]
    """The peer as its experts set it up (see the module's docstring); returns its solve function."""
    import casadi as ca

    model = get_model("flexible_joint")
    aug = augment(model, ("k",))
    nz = aug.N
    Z, U = ca.SX.sym("z", nz), ca.SX.sym("u")
    fl = sp.lambdify((aug.z, model.inputs, model.params), list(aug.F))
    f = ca.Function("f", [Z, U], [ca.vertcat(*fl([Z[i] for i in range(nz)], [U], [1.0, 1.0, 1.0]))])
    tau = ca.collocation_points(DEGREE, "radau")
    C, D, B = ca.collocation_coeff(tau)
    h = TF / N
    zk = ca.SX.sym("Z0", nz)
    w, lbw, ubw, w0, g = [zk], START + [0.0] * 4, START + [0.0] * 4, _rigid(0.0, nz), []
    J = 0
    for k in range(N):
        zc, uc = ca.SX.sym(f"Zc{k}", nz, DEGREE), ca.SX.sym(f"U{k}", 1, DEGREE)
        w += [ca.vec(zc), ca.vec(uc)]
        w0 += sum((_rigid((k + float(tau[j])) / N, nz) for j in range(DEGREE)), []) + [0.0] * DEGREE
        lbw += [-ca.inf] * (nz * DEGREE) + [-GAMMA] * DEGREE
        ubw += [ca.inf] * (nz * DEGREE) + [GAMMA] * DEGREE
        zp = ca.horzcat(zk, zc)
        for j in range(DEGREE):
            g.append(h * f(zc[:, j], uc[j]) - ca.mtimes(zp, C[:, j]))
            J += h * float(B[j]) * uc[j] ** 2 / 2
        zk = ca.SX.sym(f"Z{k + 1}", nz)
        w.append(zk)
        w0 += _rigid((k + 1) / N, nz)
        free = [-ca.inf] * nz
        end = [0.0] * 5 + [-ca.inf, 0.0, -ca.inf]  # x(tf) = 0, d(q1)/dk = d(w1)/dk = 0 (the link's implied)
        lbw += end if k + 1 == N else free
        ubw += [-v for v in end] if k + 1 == N else [ca.inf] * nz
        g.append(ca.mtimes(zp, D) - zk)
    nlp = {"x": ca.vertcat(*w), "f": J, "g": ca.vertcat(*g)}
    solver = ca.nlpsol("peer", "ipopt", nlp, {"print_time": 0, "ipopt": {"print_level": 0, "sb": "yes"}})
    ng = int(nlp["g"].shape[0])

    def solve() -> float:
        r = solver(x0=w0, lbx=lbw, ubx=ubw, lbg=np.zeros(ng), ubg=np.zeros(ng))
        assert solver.stats()["success"], solver.stats()["return_status"]
        return float(r["f"])

    return solve


def _rigid(s: float, nz: int) -> list[float]:
    """The rigid-motion guess at normalised time ``s``: both angles on a smoothstep from the start to the goal,
    their velocity, zero sensitivities."""
    z = [0.0] * nz
    z[0] = z[1] = START[0] * (1 - (3 * s ** 2 - 2 * s ** 3))
    z[2] = z[3] = START[0] * (-6 * s + 6 * s ** 2) / TF
    return z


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


def ours(tol: float = DEFAULT_TOL) -> float:
    """One plan of the problem from scratch (from the linearised problem's solution, as the peers start from
    theirs: no warm start from the previous plan, methods/warm.py); its J."""
    res = plan(PlanRequest(get_model("flexible_joint"), START, [0, 0, 0, 0], TF, ("k",), GAMMA,
                           options=PlanOptions(tol=tol, warm_start=False)))
    assert res.success, res.message
    return res.cost


def fallback() -> dict[str, float]:
    """The pure-Python fallback, measured in a child process interleaved with the CasADi peer."""
    import json
    import os
    import subprocess

    env = {**os.environ, "ROBUST_PLANNER_KERNELS": "python"}
    out = subprocess.run([sys.executable, __file__, "--fallback"], env=env, capture_output=True, text=True,
                         check=True)
    return dict(json.loads(out.stdout.strip().splitlines()[-1]))


def main() -> None:
    import json

    if sys.argv[1:] == ["--fallback"]:
        (med, mn, j), (peer, _, _) = timed([ours, nlpsol_solver()])
        print(json.dumps({"median": med, "min": mn, "J": j, "peer": peer}))
        return
    results = timed([ours, lambda: ours(EQUAL_TOL), nlpsol_solver(), casadi_solver(expand=True)])
    slow = fallback()
    labels = ["robust_planner `plan` (compiled kernels; validation included)",
              f"robust_planner `plan`, tol {EQUAL_TOL:g} (J about as accurate as CasADi's)",
              f"CasADi + IPOPT: nlpsol on SX, Radau degree {DEGREE}, N = {N}, rigid guess, default options",
              "CasADi + IPOPT: Opti, expanded to SX, tol 1e-10, zero guess at the collocation points"]
    (ours_med, _, j_ours), (equal_med, _, _) = results[0][:3], results[1][:3]
    best = min(med for med, _, _ in results[2:])
    body = [f"Generated by `benchmarks/bench_casadi.py` on {time.strftime('%Y-%m-%d')}: the robust constrained "
            "flexible joint (tf 3.75 s, |u| ≤ 2.5, robust to k), each solve from scratch, medians of 15 runs in "
            "one process, the solvers in turn; the pure-Python fallback (`ROBUST_PLANNER_KERNELS=python`) in a "
            "second process, interleaved with the nlpsol peer there.", "",
            "| solver | median (ms) | min (ms) | J | rel. error of J |", "|---|---|---|---|---|"]
    body += [f"| {label} | {med * 1e3:.1f} | {mn * 1e3:.1f} | {j:.7f} | {abs(j - J_REF) / J_REF:.1e} |"
             for label, (med, mn, j) in zip(labels, results)]
    body.append(f"| robust_planner `plan`, pure-Python fallback | {slow['median'] * 1e3:.1f} | {slow['min'] * 1e3:.1f}"
                f" | {slow['J']:.7f} | {abs(slow['J'] - J_REF) / J_REF:.1e} |")
    body += ["", f"Ratio fastest CasADi / robust_planner (medians): **{best / ours_med:.2f}** with the planner's "
             f"default tolerance, {best / equal_med:.2f} at equal accuracy (tol {EQUAL_TOL:g}); the fallback: "
             f"{slow['peer'] / slow['median']:.2f} against the nlpsol peer of its own run. J of the fallback against "
             f"the compiled plan: {abs(slow['J'] - j_ours) / j_ours:.1e} relative."]
    write_section("casadi", body)
    print("\n".join(body))


if __name__ == "__main__":
    main()
