"""How a consumer should interpolate PLAN.json and the CSV table: the error of each choice, measured.

Run:  .venv/bin/python benchmarks/bench_interpolation.py

The paper's robust torque-limited plan (flexible joint, robust k, |u| <= 2.5, tf 3.75 s). Its input is
integrated by an independent integrator (scipy's solve_ivp, DOP853, rtol 1e-11, on the model's own f) as a
consumer would take it: PLAN.json's 1 ms samples with PCHIP or linear interpolation, and the 4 ms CSV table
with linear interpolation (what a PLC does) of the effort (torque drive) and of the motor position (a
position drive following q1(t) exactly: the link then obeys the position model). Each is compared with
the plan's own evaluation (``evaluate``) at k = 1 and k = 1.3.
"""
from __future__ import annotations

import csv
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp
from scipy.interpolate import PchipInterpolator

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from bench_core import write_section  # noqa: E402


def _energy(x, k):
    q1, q2, w1, w2 = x
    dq = q2 - q1
    return 0.5 * (w1**2 + w2**2) + k * (dq**2 / 2 + dq**4 / 4)


def _torque_run(u, tf, k):
    def f(t, x):
        q1, q2, w1, w2 = x
        s = k * ((q2 - q1) + (q2 - q1) ** 3)
        return [w1, w2, s + u(min(t, tf)), -s]

    sol = solve_ivp(f, (0, tf), [0.1, 0.1, 0, 0], method="DOP853", rtol=1e-11, atol=1e-13, max_step=1e-3)
    return sol.y[:, -1]


def _position_run(q1, tf, k):
    """The link driven by a motor angle imposed exactly: J2 q2'' = -k (dq + dq^3), dq = q2 - q1(t)."""
    def f(t, x):
        q2, w2 = x
        dq = q2 - q1(min(t, tf))
        return [w2, -k * (dq + dq**3)]

    sol = solve_ivp(f, (0, tf), [0.1, 0.0], method="DOP853", rtol=1e-11, atol=1e-13, max_step=1e-3)
    return sol.y[:, -1]


def _table(path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rows = list(csv.DictReader(path.open()))
    return tuple(np.array([float(r[c]) for r in rows]) for c in ("t", "motor_effort", "motor_position"))


def main() -> None:
    tmp = Path(tempfile.mkdtemp())
    plan, table = tmp / "plan.json", tmp / "plan.csv"
    subprocess.run([str(ROOT / ".venv/bin/robust-planner"), "plan", str(ROOT / "config/flexible_joint.yaml"),
                    "--robust", "k", "--effort-limit", "2.5", "--duration", "3.75", "--out", str(plan),
                    "--csv", str(table), "--sample-period", "0.004"], check=True, capture_output=True)
    data = json.loads(plan.read_text())
    t, u_s, x_s = np.array(data["t"]), np.array(data["inputs"])[:, 0], np.array(data["states"])
    tf = float(data["duration"])
    tc, uc, qc = _table(table)
    fine = tmp / "fine.csv"
    subprocess.run([str(ROOT / ".venv/bin/robust-planner"), "plan", str(ROOT / "config/flexible_joint.yaml"),
                    "--robust", "k", "--effort-limit", "2.5", "--duration", "3.75", "--out", str(tmp / "fine.json"),
                    "--csv", str(fine), "--sample-period", "0.001"], check=True, capture_output=True)
    tf1, uf1, _ = _table(fine)
    ways = {
        "PLAN.json 1 ms samples, PCHIP (what evaluate does)": PchipInterpolator(t, u_s),
        "PLAN.json 1 ms samples, linear": lambda s: np.interp(s, t, u_s),
        "CSV 4 ms table, linear (a PLC)": lambda s: np.interp(s, tc, uc),
        "CSV 1 ms table (--sample-period 0.001), linear": lambda s: np.interp(s, tf1, uf1),
    }
    lines = ["| torque drive: effort from | end error, k = 1 | E(tf), k = 1 (J) | E(tf), k = 1.3 (J) | "
             "vs PCHIP at 1.3 |", "|---|---|---|---|---|"]
    ref13 = None
    for name, u in ways.items():
        x1, x13 = _torque_run(u, tf, 1.0), _torque_run(u, tf, 1.3)
        err = float(np.max(np.abs(x1 - np.array([0, 0, 0, 0]))))
        e1, e13 = _energy(x1, 1.0), _energy(x13, 1.3)
        ref13 = e13 if ref13 is None else ref13
        lines.append(f"| {name} | {err:.2e} | {e1:.2e} | {e13:.4e} | {100 * (e13 / ref13 - 1):+.2f} % |")
    pos = {"PLAN.json 1 ms samples, PCHIP": PchipInterpolator(t, x_s[:, 0]),
           "CSV 4 ms table, linear (a PLC)": lambda s: np.interp(s, tc, qc)}
    lines += ["", "| position drive: q1(t) from | link end error, k = 1 | link E(tf), k = 1.3 (J) | vs PCHIP |",
              "|---|---|---|---|"]
    ref = None
    for name, q in pos.items():
        y1, y13 = _position_run(q, tf, 1.0), _position_run(q, tf, 1.3)
        dq13 = y13[0] - 0.0
        e13 = 0.5 * y13[1] ** 2 + 1.3 * (dq13**2 / 2 + dq13**4 / 4)
        ref = e13 if ref is None else ref
        lines.append(f"| {name} | {max(abs(y1[0]), abs(y1[1])):.2e} | {e13:.4e} | {100 * (e13 / ref - 1):+.2f} % |")
    write_section("Interpolating PLAN.json and the CSV table", [
        "`.venv/bin/python benchmarks/bench_interpolation.py`: the paper's robust torque-limited plan (robust "
        "k, |u| <= 2.5, 3.75 s), its input integrated by scipy's DOP853 (rtol 1e-11) on the flexible joint's "
        "equations, as a consumer takes it.", "", *lines])
    print("\n".join(lines))


if __name__ == "__main__":
    main()
