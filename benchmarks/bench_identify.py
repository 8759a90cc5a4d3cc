"""Identification (issue 23): the demo's bag, coverage over seeded plants, a user's crane, a refusal.

Run:  .venv/bin/python benchmarks/bench_identify.py [--plants 20]

1. The demo (`robust-planner demo --bag DIR`, plant k = 1.3, 2 000 counts per revolution, 1e-4 rad of
   position noise): its table, with the identified worst-case move, and `robust-planner identify DIR --model
   flexible_joint --param k` on its bag (wall time of the command).
2. Coverage: plants with k drawn from [0.6, 1.6] (seeded), each executing the demo's first two moves (nominal
   2 s, robust k 3.75 s, torque mode) in the plant simulator, measured at 100 Hz through the plant node's
   sensor model (2 000 counts, 1e-4 rad, 1e-3 rad/s of noise, a seed each): how many true k lie in the
   reported 99 % intervals.
3. The gantry crane of test/models (a user file): its rope length, from one position-mode move.
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from bench_core import write_section  # noqa: E402

from robust_planner.files.config import load_config  # noqa: E402
from robust_planner.analysis.identify import IdentifyError, MoveData, _held, identify  # noqa: E402
from robust_planner.analysis.plant import Move, PlantSimulator  # noqa: E402
from robust_planner.dynamics.profile import sample  # noqa: E402
from robust_planner.files.resources import config_file  # noqa: E402
from robust_planner.ros import confined_env  # noqa: E402
from robust_planner.analysis.sensing import Sensor  # noqa: E402

CLI = [sys.executable, "-m", "robust_planner.cli"]


def record(res, params, mode, seed, joints=("motor", "link"), gains=(400.0, 40.0), settle=4.0):
    """One move in the plant simulator, measured at 100 Hz through the sensor model (``gains``: kp, kd)."""
    kp, kd = gains
    m = res.model
    s = sample(res.profile(), 0.004, list(joints), exact_end=True)
    sim = PlantSimulator(m, params, mode=mode, kp=kp, kd=kd, settle=settle)
    sim.reset(res.start)
    pos = [m.state_index(j.position) for j in m.joints]
    vel = [m.state_index(j.velocity) for j in m.joints]
    sensor = Sensor([m.state_units[i] for i in pos], 2000, 1e-4, 1e-3, 0.0, seed)
    sim.start(Move(s.t, s.positions[:, 0], s.velocities[:, 0], s.effort if mode == "torque" else None, "m"))
    t, q, v = [], [], []
    for step in range(10**8):
        if step % 10 == 0:
            a, b = sensor.measure(sim.t, sim.x[pos], sim.x[vel])
            t.append(sim.t)
            q.append(a)
            v.append(b)
        if sim.step() is not None:
            break
    eff = s.effort if mode == "torque" else np.zeros(s.t.size)
    knots, qr, vr, ff = _held(s.t, s.positions[:, 0], s.velocities[:, 0], eff, float(t[-1]))
    return MoveData(f"{mode} move", mode, kp, kd, knots, qr, vr, ff, np.array(res.start, float), np.array(t),
                    np.array(q), np.array(v))


def coverage(plants: int) -> list[str]:
    cfg = load_config(config_file("flexible_joint.yaml"))
    base = cfg.with_(effort_limit=2.5, start_positions=[0.1], goal_positions=[0.0], publish_effort=True)
    moves = [base.with_(robust_parameters="", duration=2.0).plan(), base.with_(robust_parameters="k",
                                                                                 duration=3.75).plan()]
    rng = np.random.default_rng(2026)
    rows, inside, walls = [], 0, []
    for i in range(plants):
        k = float(rng.uniform(0.6, 1.6))
        data = [record(res, {"k": k}, "torque", 100 * i + j) for j, res in enumerate(moves)]
        t0 = time.perf_counter()
        e = identify(cfg.model, data, ["k"]).estimates[0]
        walls.append(time.perf_counter() - t0)
        ok = e.lo <= k <= e.hi
        inside += ok
        rows.append(f"| {i + 1} | {k:.5f} | {e.value:.5f} | {e.stderr:.2e} | [{e.lo:.5f}, {e.hi:.5f}] | "
                    f"{'yes' if ok else '**no**'} | {(e.value - k) / e.stderr:+.2f} |")
        print(rows[-1], flush=True)
    return [f"**{inside} of {plants}** true values inside their 99 % intervals (median fit {np.median(walls):.2f} s).",
            "", "| plant | true k | estimate | stderr | 99 % interval | inside | (est - true) / stderr |",
            "|---|---|---|---|---|---|---|", *rows]


def crane() -> list[str]:
    cfg = load_config(ROOT / "test" / "models" / "gantry_crane.yaml")
    res = cfg.with_(effort_limit=1.0, robust_parameters="L").plan()
    true_l = 1.137
    data = [record(res, {"L": true_l}, "position", 11, ("cart", "rope"), gains=(200.0, 40.0))]
    t0 = time.perf_counter()
    e = identify(cfg.model, data, ["L"]).estimates[0]
    wall = time.perf_counter() - t0
    return [f"Gantry crane (`test/models/gantry_crane.py`), one robust-L move of 4 s in position mode (kp 200, "
            f"kd 40), true L = {true_l} m: **L = {e.value:.5f} m, 99 % interval [{e.lo:.5f}, {e.hi:.5f}]** "
            f"(stderr {e.stderr:.2e}), fit {wall:.2f} s."]


def demo() -> list[str]:
    env = confined_env(os.environ, 97, keep_user_choice=False)
    with tempfile.TemporaryDirectory() as tmp:
        bag = Path(tmp) / "demo"
        t0 = time.perf_counter()
        res = subprocess.run(CLI + ["demo", "--bag", str(bag)], capture_output=True, text=True, env=env, timeout=900)
        demo_s = time.perf_counter() - t0
        assert res.returncode == 0, res.stdout + res.stderr
        t0 = time.perf_counter()
        ident = subprocess.run(CLI + ["identify", str(bag), "--model", "flexible_joint", "--param", "k"],
                               capture_output=True, text=True, env=env, timeout=900)
        ident_s = time.perf_counter() - t0
        refusal = subprocess.run(CLI + ["identify", str(bag), "--model", "flexible_joint", "--param", "J2,k"],
                                 capture_output=True, text=True, env=env, timeout=900)
        motor = subprocess.run(CLI + ["identify", str(bag), "--model", "flexible_joint", "--param", "J1,k",
                                      "--joint-names", "motor,absent"], capture_output=True, text=True, env=env,
                               timeout=900)
    table = [x for x in res.stdout.splitlines() if x.strip()[:1].isdigit() or x.startswith(("  identified", " move",
                                                                                          "move", "---"))]
    return ["`robust-planner demo --bag DIR` (plant k = 1.3, 2 000 counts per revolution, 1e-4 rad of position "
            f"noise; {demo_s:.0f} s in all):", "", "```text", *table, "```", "",
            f"`robust-planner identify DIR --model flexible_joint --param k` ({ident_s:.1f} s, the command's "
            "wall time):", "", "```text", *ident.stdout.strip().splitlines(), "```", "",
            "`--param J2,k` on the same bag (exit " + str(refusal.returncode) + "; in torque mode the link's "
            "motion separates J2 and k):", "", "```text", *(refusal.stdout + refusal.stderr).strip().splitlines(),
            "```", "",
            "`--param J1,k` with the link unmeasured (`--joint-names motor,absent`: a motor-only record; exit "
            f"{motor.returncode}): the motor alone separates them on this plant, so it is not refused:", "",
            "```text", *(motor.stdout + motor.stderr).strip().splitlines(), "```"]


def refusal() -> list[str]:
    """Parameters a record cannot tell apart: a position-mode move (the loop imposes the motor) with noise on."""
    cfg = load_config(config_file("flexible_joint.yaml"))
    res = cfg.with_(effort_limit=2.5, start_positions=[0.1], goal_positions=[0.0], robust_parameters="k",
                    duration=3.75).plan()
    data = [record(res, {"k": 1.1}, "position", 6)]
    out = []
    for names in (["J2", "k"], ["J1", "k"]):
        try:
            found = identify(cfg.model, data, names)
            out.append(f"- `{','.join(names)}`: identified, " + ", ".join(
                f"{e.name} = {e.value:.5g} [{e.lo:.5g}, {e.hi:.5g}]" for e in found.estimates) +
                f" (condition {found.condition:.3g})")
        except IdentifyError as exc:
            out.append(f"- `{','.join(names)}`: refused: `{exc}`")
    return ["A position-mode move of the flexible joint (k = 1.1; plant simulator and sensor model as above; "
            "the position loop imposes the motor's motion):", "", *out]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--plants", type=int, default=20)
    ap.add_argument("--refusal-only", action="store_true", help="only the identifiability section")
    args = ap.parse_args()
    write_section("identify refusal", ["### Parameters a record cannot tell apart", "", *refusal()])
    if args.refusal_only:
        return
    body = ["## Identification from recorded moves", "", "Generated by `benchmarks/bench_identify.py` on this "
            "2-core machine.", "", "### The demo's bag", "", *demo(), "", "### Coverage of the 99 % intervals", "",
            *coverage(args.plants), "", "### A user model", "", *crane()]
    write_section("identify", body)
    print("\n".join(body))


if __name__ == "__main__":
    try:
        main()
    except IdentifyError as exc:
        raise SystemExit(str(exc)) from None
