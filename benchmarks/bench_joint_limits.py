"""Joint limits (issue 19): the flexible joint with |u| <= 2.5, |w1| <= 0.5 rad/s and |q2 - q1| <= 0.12 rad.

Run:  .venv/bin/python benchmarks/bench_joint_limits.py

Every figure is checked against oracles that do not share the planner's code: the plan's input integrated by
scipy's solve_ivp (DOP853, rtol 1e-11) on the model's own f, on a 1 ms grid; joint_trajectory_controller's
quintic spline through the published points (test/jtc.py, 4 ms points), on a 1 ms grid; the worst residual
energy over k in [0.7, 1.3] (61 plants) by the same independent integration. Each command is the CLI's.
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
import sympy as sp
from scipy.integrate import solve_ivp

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))
sys.path.insert(0, str(ROOT / "test"))

from bench_core import write_section  # noqa: E402

import jtc  # noqa: E402
from robust_planner.methods.planning import diagnose  # noqa: E402
from robust_planner.methods.limits import parse_joint_limits  # noqa: E402
from robust_planner.models import get_model  # noqa: E402
from robust_planner.dynamics.profile import sample  # noqa: E402
from robust_planner.ros.messages import samples_to_trajectory  # noqa: E402
from robust_planner.methods.planning import AUTO, plan, PlanRequest  # noqa: E402

M = get_model("flexible_joint")
X0, XF = M.rest_state([0.1]), M.rest_state([0.0])
VEL = {"motor": {"has_velocity_limits": True, "max_velocity": 0.5}}
DEFL = {"deflection": {"has_position_limits": True, "min_position": -0.12, "max_position": 0.12}}
CMD = ("robust-planner plan config/flexible_joint.yaml --start 0.1 --goal 0 --robust k --effort-limit 2.5 "
       "--duration {d}{lim} --out plan.json")
F = sp.lambdify((M.states, M.inputs, M.params), list(M.f))
ENERGY = sp.lambdify((M.states, M.params), M.energy.subs(M.inputs[0], 0))


def _simulate(res, k: float, t: np.ndarray) -> np.ndarray:
    p = [res.parameters["J1"], res.parameters["J2"], k]
    if res.trajectory is not None:  # piecewise linear between knots (a knot given twice is a jump)
        kn, uk = res.trajectory.knots, res.trajectory.u[:, 0]
        u = lambda tt: float(np.interp(tt, kn, uk))  # noqa: E731
    else:
        u = lambda tt: float(res.inputs(np.array([tt]))[0, 0])  # noqa: E731
    sol = solve_ivp(lambda tt, x: F(x, [u(tt)], p), (0, res.duration), res.start,
                    method="DOP853", rtol=1e-11, atol=1e-12, t_eval=t, max_step=0.01)
    return sol.y.T


def _figures(res) -> dict[str, float]:
    t = np.linspace(0.0, res.duration, int(round(res.duration / 1e-3)) + 1)
    x = _simulate(res, 1.0, t)
    msg = samples_to_trajectory(sample(res.profile(), 0.004, ["motor", "link"], exact_end=True), [0, 1], False)
    spline = np.array([np.concatenate(jtc.sample(msg, tt)[:2]) for tt in t[:-1]])
    worst = 0.0
    for k in np.linspace(0.7, 1.3, 61):
        end = _simulate(res, float(k), t[-1:])[-1]
        worst = max(worst, float(ENERGY(end, [1.0, 1.0, k]) - ENERGY(XF, [1.0, 1.0, k])))
    return {"w1": np.abs(x[:, 2]).max() / 0.5, "defl": np.abs(x[:, 1] - x[:, 0]).max() / 0.12,
            "u": float(np.abs(res.inputs(t)).max()) / 2.5, "w1_jtc": np.abs(spline[:, 2]).max() / 0.5,
            "defl_jtc": np.abs(spline[:, 1] - spline[:, 0]).max() / 0.12, "worst": worst}


def _row(label: str, cmd: str, res, seconds: float) -> str:
    f = _figures(res)
    return (f"| {label} | `{cmd}` | {res.duration:.4f} | {seconds:.2f} | {f['u']:.4f} | {f['w1']:.4f} | "
            f"{f['w1_jtc']:.4f} | {f['defl']:.4f} | {f['defl_jtc']:.4f} | {f['worst']:.3e} |")


def _timed(fn):
    t0 = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - t0


def main() -> None:
    both = parse_joint_limits(M, ["motor", "link"], {**VEL, **DEFL})
    vel = parse_joint_limits(M, ["motor", "link"], VEL)
    v_opt, d_opt = " --max-velocity motor=0.5", " --position-limits deflection=-0.12:0.12"
    rows = []
    cases = [("no state limits, 3.75 s", CMD.format(d="3.75", lim=""), lambda: plan(PlanRequest(M, X0, XF, 3.75, ("k",), 2.5))),
             ("no state limits, auto", CMD.format(d="auto", lim=""),
              lambda: plan(PlanRequest(M, X0, XF, AUTO, ("k",), 2.5))),
             ("velocity, 3.75 s", CMD.format(d="3.75", lim=v_opt), lambda: plan(PlanRequest(M, X0, XF, 3.75, ("k",), 2.5, limits=vel))),
             ("velocity, auto", CMD.format(d="auto", lim=v_opt),
              lambda: plan(PlanRequest(M, X0, XF, AUTO, ("k",), 2.5, limits=vel))),
             ("velocity + deflection, auto", CMD.format(d="auto", lim=v_opt + d_opt),
              lambda: plan(PlanRequest(M, X0, XF, AUTO, ("k",), 2.5, limits=both)))]
    for label, cmd, fn in cases:
        res, seconds = _timed(fn)
        assert res.success, res.message
        rows.append(_row(label, cmd, res, seconds))
        print(rows[-1], flush=True)
    failed, seconds = _timed(lambda: plan(PlanRequest(M, X0, XF, 3.75, ("k",), 2.5, limits=both)))
    line, s2 = _timed(lambda: diagnose(failed))
    body = ["## Joint limits (flexible joint, robust k, 0.1 rad to 0)", "",
            "Generated by `benchmarks/bench_joint_limits.py`. Use = peak / limit: `|u|` of 2.5 N m, motor speed "
            "`|w1|` of 0.5 rad/s, deflection `|q2 - q1|` of 0.12 rad, on a 1 ms grid of an independent DOP853 "
            "simulation of the plan's input (plan) and of joint_trajectory_controller's quintic spline through "
            "the 4 ms points (JTC). Worst E: the largest residual energy over k in [0.7, 1.3] (61 plants, "
            "the same independent simulation). Wall times on this 2-core machine, derivations cached.", "",
            "| plan | command | tf (s) | wall (s) | use u | use w1 plan | use w1 JTC | use defl plan | "
            "use defl JTC | worst E, k in [0.7, 1.3] |", "|---|---|---|---|---|---|---|---|---|---|", *rows, "",
            f"`{CMD.format(d='3.75', lim=v_opt + d_opt)}` exits 1 in {seconds + s2:.1f} s (the infeasible solve "
            f"{seconds:.2f} s, the diagnosis {s2:.1f} s) with the one line:", "", f"    robust-planner: plan failed: {line}"]
    write_section("joint limits", body)
    print("\n".join(body))


if __name__ == "__main__":
    main()
