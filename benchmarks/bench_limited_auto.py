"""Drive limits at full speed (issue 34): `--duration auto` under a speed limit as one free-time solve, beside a
CasADi free-final-time NLP of the same problem; ~4 min.

Run:  .venv/bin/python benchmarks/bench_limited_auto.py [--skip-crane]

The flexible joint (0.1 rad to 0), robust to k (the state augmented with S = dx/dk, S(0) = 0, x(tf) = goal,
S_q1(tf) = S_w1(tf) = 0, the others implied), |u| <= 2.5 and the motor speed |w1| <= 0.5 rad/s, in the shortest
time:

* by the planner (``plan`` with ``duration auto``): the limited direct method's NLP with its interval free
  (methods/constrained.solve_free_time), validated by re-simulation on a 1 ms grid; first in this process (the
  NLP built: CasADi's symbolic derivatives of the SX graph) and again (the NLP built), medians of 3;
* by CasADi + IPOPT as its users write a free-final-time problem: Opti, the duration T a variable, Radau
  collocation of degree 3 on N = 100 intervals, the input a variable at every collocation point, the limits
  bounded at every collocation point, the objective T, a linear guess (the states from start to goal, T = 4 s,
  zero input), IPOPT's default options, expanded to SX; built and solved (median of 3), and solved again on the
  built NLP (median of 3).

Also the fixed-duration plan at 3.75 s with and without the speed limit (warm), and the XY crane's
`--duration auto` with its config's limits through the CLI (a fresh process; the derived code cached).
Written to the ``limited_auto`` section of BENCHMARKS.md.
"""
from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from bench_casadi import augmented_function  # noqa: E402
from bench_core import write_section  # noqa: E402
from robust_planner.methods.limits import parse_joint_limits  # noqa: E402
from robust_planner.methods.planning import AUTO, PlanRequest, plan  # noqa: E402
from robust_planner.models import get_model  # noqa: E402

GAMMA, W1_MAX, N, DEGREE = 2.5, 0.5, 100, 3
START = [0.1, 0.1, 0.0, 0.0]
M = get_model("flexible_joint")
VEL = parse_joint_limits(M, ["motor", "link"], {"motor": {"has_velocity_limits": True, "max_velocity": W1_MAX}})


def casadi_problem():  # type: ignore[no-untyped-def]
    """(build, solve): ``build()`` makes the free-final-time Opti problem; ``solve(opti)`` solves it from the
    linear guess and returns T (s)."""
    import casadi as ca

    f, nz = augmented_function()
    tau = ca.collocation_points(DEGREE, "radau")
    C, D, _ = ca.collocation_coeff(tau)
    p = np.array([1.0, 1.0, 1.0])

    def build():  # type: ignore[no-untyped-def]
        opti = ca.Opti()
        T = opti.variable()
        Zs = opti.variable(nz, N + 1)
        Uc = [opti.variable(1, DEGREE) for _ in range(N)]
        Zc = [opti.variable(nz, DEGREE) for _ in range(N)]
        h = T / N
        for k in range(N):
            Zp = ca.horzcat(Zs[:, k], Zc[k])
            for j in range(DEGREE):
                opti.subject_to(h * f(Zc[k][:, j], Uc[k][j], p) == ca.mtimes(Zp, C[:, j]))
                opti.subject_to(opti.bounded(-W1_MAX, Zc[k][2, j], W1_MAX))  # the motor speed w1
            opti.subject_to(Zs[:, k + 1] == ca.mtimes(Zp, D))
            opti.subject_to(opti.bounded(-GAMMA, Uc[k], GAMMA))
        opti.subject_to(opti.bounded(-W1_MAX, Zs[2, :], W1_MAX))
        opti.subject_to(Zs[:, 0] == np.concatenate([START, np.zeros(4)]))
        opti.subject_to(Zs[:4, N] == 0)
        opti.subject_to(Zs[4, N] == 0)  # d(q1)/dk
        opti.subject_to(Zs[6, N] == 0)  # d(w1)/dk (the link's are implied)
        opti.subject_to(opti.bounded(0.1, T, 20.0))
        opti.minimize(T)
        opti.solver("ipopt", {"print_time": 0, "expand": True}, {"print_level": 0, "sb": "yes"})
        s = np.linspace(0, 1, N + 1)
        guess = np.zeros((nz, N + 1))
        guess[0] = guess[1] = 0.1 * (1 - s)
        opti.set_initial(Zs, guess)
        opti.set_initial(T, 4.0)
        for zc, uc in zip(Zc, Uc):
            opti.set_initial(zc, np.zeros((nz, DEGREE)))
            opti.set_initial(uc, np.zeros((1, DEGREE)))
        return opti, T

    def solve(built) -> float:  # type: ignore[no-untyped-def]
        opti, T = built
        return float(opti.solve().value(T))

    return build, solve


def timed(fn, repeats: int = 3) -> tuple[float, object]:  # type: ignore[no-untyped-def]
    walls, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        walls.append(time.perf_counter() - t0)
    return statistics.median(walls), out


def ours_auto():  # type: ignore[no-untyped-def]
    res = plan(PlanRequest(M, M.rest_state([0.1]), M.rest_state([0.0]), AUTO, ("k",), GAMMA, None, VEL))
    assert res.success, res.message
    return res


def crane_auto() -> tuple[float, str]:
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        run = subprocess.run([str(Path(sys.executable).with_name("robust-planner")), "plan", "examples/xy_crane.yaml",
                              "--duration", "auto", "--out", str(Path(tmp) / "auto.json")], cwd=ROOT,
                             capture_output=True, text=True)
        wall = time.perf_counter() - t0
    assert run.returncode == 0, run.stderr
    return wall, run.stdout.splitlines()[0]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--skip-crane", action="store_true")
    args = ap.parse_args()
    x0, xf = M.rest_state([0.1]), M.rest_state([0.0])
    plan(PlanRequest(M, x0, xf, 3.75, ("k",), GAMMA))  # the collocation system derived and compiled
    t0 = time.perf_counter()
    first = ours_auto()
    first_wall = time.perf_counter() - t0
    again, res = timed(ours_auto)
    build, solve = casadi_problem()
    scratch, t_casadi = timed(lambda: solve(build()))
    built = build()
    resolve, _ = timed(lambda: solve(built))
    fixed_free, _ = timed(lambda: plan(PlanRequest(M, x0, xf, 3.75, ("k",), GAMMA)))
    fixed_lim, _ = timed(lambda: plan(PlanRequest(M, x0, xf, 3.75, ("k",), GAMMA, None, VEL)))
    use = max(u.use for u in res.limit_use)
    rows = [
        f"| robust_planner `plan`, duration auto, first in the process (the NLP built) | {first_wall:.2f} | "
        f"{first.duration:.4f} |",
        f"| robust_planner `plan`, duration auto, again (median of 3) | {again:.2f} | {res.duration:.4f} |",
        f"| CasADi Opti, free T, Radau {DEGREE} on N = {N}, built and solved (median of 3) | {scratch:.2f} | "
        f"{t_casadi:.4f} |",
        f"| CasADi Opti, the same NLP solved again (median of 3) | {resolve:.2f} | {t_casadi:.4f} |"]
    body = [f"Generated by `benchmarks/bench_limited_auto.py` on {time.strftime('%Y-%m-%d')} (this 2-core machine): "
            "the flexible joint robust to k, |u| <= 2.5, |w1| <= 0.5 rad/s, in the shortest time. The planner's "
            f"plan is validated on a 1 ms grid (largest limit use {use:.4f}, allowed 1.001).", "",
            "| solver | wall (s) | tf (s) |", "|---|---|---|", *rows, "",
            f"Ratios (CasADi / ours): **{scratch / again:.1f}** built-and-solved against ours again, "
            f"{resolve / again:.1f} solve against solve, {scratch / first_wall:.2f} with our NLP built in the "
            f"process as well. The fixed duration 3.75 s, warm (median of 3): {fixed_lim:.3f} s with the speed "
            f"limit, {fixed_free:.3f} s without it ({fixed_lim / fixed_free:.1f} times)."]
    if not args.skip_crane:
        wall, line = crane_auto()
        body += ["", f"`robust-planner plan examples/xy_crane.yaml --duration auto --out auto.json` (robust to L, "
                 f"|Fx|, |Fy| <= 3 N, the carts at most 0.5 and 0.3 m/s; a fresh process): **{wall:.1f} s** "
                 f"(45 min by the fixed-duration search before), `{line}`"]
    write_section("limited_auto", ["## Duration auto under drive limits: one free-time solve", "", *body])
    print("\n".join(body))


if __name__ == "__main__":
    main()
