"""Comparison with input shapers: shapers, base commands, equal-peak stretching, findings, CLI."""
import json
import math

import numpy as np
import pytest
import sympy as sp

from conftest import FJ_GOAL, FJ_START
from robust_planner.analysis import compare as C
from robust_planner.analysis.compare import commands as CC, findings as CF
from robust_planner.cli import main
from robust_planner.errors import PlanInputError, PlannerError
from robust_planner.methods.evaluation import residual, simulate
from robust_planner.models import get_model
from robust_planner.models.base import A_REF, Joint, Model
from robust_planner.methods.planning import plan, PlanRequest

START, GOAL = np.array(FJ_START), np.array(FJ_GOAL)
P = {"J1": 1.0, "J2": 1.0, "k": 1.0}


def _linear_two_mass() -> Model:
    """Two unit inertias and a linear spring: one mode at sqrt(2) rad/s, closed-form shaper oracle."""
    q1, q2, w1, w2, u = sp.symbols("q1 q2 w1 w2 u", real=True)
    J1, J2, k = sp.symbols("J1 J2 k", positive=True)
    dq = q2 - q1
    return Model("linear_two_mass", (q1, q2, w1, w2), ("rad",) * 2 + ("rad/s",) * 2, (u,), ("N m",),
                 (J1, J2, k), (1.0, 1.0, 1.0), ("kg m^2", "kg m^2", "N m/rad"),
                 sp.Matrix([w1, w2, (u + k * dq) / J1, -k * dq / J2]),
                 (Joint("motor", "q1", "w1", actuated=True), Joint("link", "q2", "w2")), "u",
                 (J1 * w1**2 + J2 * w2**2) / 2 + k * dq**2 / 2, rigid_effort=(J1 + J2) * A_REF)


@pytest.mark.parametrize("kind, amplitudes, halves", [
    ("ZV", [0.5, 0.5], [0, 1]),
    ("ZVD", [0.25, 0.5, 0.25], [0, 1, 2]),
    ("EI", [1.05 / 4, 0.95 / 2, 1.05 / 4], [0, 1, 2]),
])
def test_shaper_tables(kind, amplitudes, halves):
    A, t = C.shaper(kind, 2.0)
    np.testing.assert_allclose(A, amplitudes, rtol=0, atol=1e-15)
    np.testing.assert_allclose(t, np.array(halves) * math.pi / 2.0, rtol=1e-15, atol=0)
    assert A.sum() == pytest.approx(1.0, abs=1e-15)


@pytest.mark.parametrize("kind, omega, match", [
    ("ZVDD", 1.0, "shaper must be one of ZV, ZVD, MZV, EI, 2-hump EI, 3-hump EI, SI"),
    ("ZV", 0.0, "frequency must be > 0"),
    ("ZV", float("nan"), "frequency must be > 0"),
])
def test_shaper_errors(kind, omega, match):
    with pytest.raises(PlanInputError, match=match):
        C.shaper(kind, omega)


@pytest.mark.parametrize("model, goal, mode, omega", [
    ("flexible_joint", FJ_GOAL, "torque", math.sqrt(2.0)),   # sqrt(k (1/J1 + 1/J2))
    ("flexible_joint", FJ_GOAL, "position", 1.0),            # motor imposed: sqrt(k / J2)
    ("mass_spring", [0.0, 0.0], "torque", 1.0),              # sqrt(k / m) at q = 0
])
def test_natural_frequency(model, goal, mode, omega):
    m = get_model(model)
    assert C.natural_frequency(m, goal, m.parameter_values(), mode) == pytest.approx(omega, rel=1e-12)


def test_no_mode_when_the_only_joint_is_imposed():
    m = get_model("mass_spring")
    with pytest.raises(PlanInputError, match="no oscillatory mode in position mode"):
        C.natural_frequency(m, [0.0, 0.0], m.parameter_values(), "position")


def test_rigid_profile_is_the_cubic_rest_to_rest_move(fj):
    prof = C.rigid_profile(fj, START, GOAL, P, 0.8)
    t = np.array([0.0, 0.2, 0.4, 0.8])
    s = t / 0.8
    q = 0.1 - 0.1 * (3 * s**2 - 2 * s**3)
    np.testing.assert_allclose(prof.x(t)[:, :2], np.c_[q, q], rtol=0, atol=1e-15)
    np.testing.assert_allclose(prof.u_many(t)[:, 0], 2.0 * (-0.1) * (6 - 12 * s) / 0.64, rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(prof.x(np.array([0.0, 0.8]))[:, 2:], 0.0, atol=1e-15)


@pytest.mark.parametrize("kind", C.SHAPERS)
def test_shapers_cancel_the_mode_of_a_linear_plant(kind):
    """Oracle: on a linear plant a ZV/ZVD shaper at the exact frequency leaves no vibration (EI: its 5 %)."""
    m = _linear_two_mass()
    p = m.parameter_values()
    base = C.rigid_profile(m, START, GOAL, p, 0.6)
    A, ts = C.shaper(kind, C.natural_frequency(m, GOAL, p, "torque"))
    unshaped = residual(base, None, "torque").residual_energy
    shaped = residual(C.shaped_profile(base, A, ts), None, "torque").residual_energy
    assert unshaped > 1e-3
    if kind in ("EI", "3-hump EI"):  # they leave V = 5 % of the unshaped vibration amplitude at the design frequency
        assert shaped == pytest.approx(0.05**2 * unshaped, rel=1e-6)
    elif kind == "SI":  # SI keeps V <= 5 % over its band (+- 20 % by default), the design frequency included
        assert shaped <= 0.05**2 * unshaped * (1 + 1e-6)
    else:
        assert shaped < 1e-12 * unshaped


def test_zvd_is_insensitive_to_second_order():
    m = _linear_two_mass()
    p = m.parameter_values()
    base = C.rigid_profile(m, START, GOAL, p, 0.6)
    om = C.natural_frequency(m, GOAL, p, "torque")
    e = {kind: residual(C.shaped_profile(base, *C.shaper(kind, om)), {"k": 1.1}, "torque").residual_energy
         for kind in ("ZV", "ZVD")}
    assert e["ZVD"] < 0.1 * e["ZV"]


def test_equal_peak_zvd_duration_matches_closed_form(fj):
    """Base pulses do not overlap, so the peak is A_1 (J1+J2) 6 d / T0^2: T0 = sqrt(0.5 * 1.2 / 2.5)."""
    A, ts = C.shaper("ZVD", math.sqrt(2.0))
    prof = CC._stretch(lambda T0: C.shaped_profile(C.rigid_profile(fj, START, GOAL, P, T0), A, ts),
                      "torque", 2.5, 0.01)
    expected = 2 * math.pi / math.sqrt(2.0) + math.sqrt(0.5 * 1.2 / 2.5)
    assert prof.duration == pytest.approx(expected, abs=1.5e-3)
    peak, _ = CC._peak(prof, "torque")
    assert 2.5 * (1 - 2 * 1e-3 / 0.49) < peak <= 2.5 * (1 + 1e-9)  # T0 to 1 ms


@pytest.mark.slow
def test_retarget_position_plan_to_torque_model(fj):
    pm = get_model("flexible_joint_position")
    res = plan(PlanRequest(pm, FJ_START, FJ_GOAL, 4.0, ("k",)))
    assert res.success, res.message
    prof = C.retarget(res.profile(), fj)
    assert prof.model is fj
    # u = J1 a1 - k (dq + dq^3): Newton's law of the motor, from the planned states
    t = np.linspace(0, 4.0, 9)
    x = prof.x(t)
    dq = x[:, 1] - x[:, 0]
    a1 = res.inputs(t)[:, 0]
    np.testing.assert_allclose(prof.u_many(t)[:, 0], a1 - (dq + dq**3), rtol=1e-10, atol=1e-12)
    for mode in ("torque", "position"):
        r = simulate(prof, None, mode, settle=1.0)
        assert r.end_error < 1e-6 and r.residual_energy < 1e-10


def test_retarget_rejects_other_states(fj, ms):
    prof = plan(PlanRequest(ms, [1.0, 0.0], [0.0, 0.0], 2.0)).profile()
    with pytest.raises(PlanInputError, match="cannot express a mass_spring plan as a flexible_joint plan"):
        C.retarget(prof, fj)


@pytest.mark.parametrize("level, expected", [
    ([9, 1, 1, 1, 9], (0.5, 3.5)),                          # crossings interpolated half way
    ([1, 1, 1, 1, 1], (0.0, 4.0)),                          # whole range
    ([9, 9, 9, 1, 1], None),                                # centre not below the threshold
])
def test_insensitivity_range(level, expected):
    got = CF._insensitive(np.arange(5.0), np.array(level, dtype=float), 5.0, 2.0)
    assert got == (pytest.approx(expected) if expected else None)


def _metric(name, ins, energy=1e-4, values=(0.8, 1.0, 1.2)):
    n = len(values)
    return C.CommandMetrics(name, "torque", 3.0, 2.5, 1.0, list(values), [energy] * n, [0.0] * n, [0.0] * n,
                            energy, values[-1], 0.01, ins)


@pytest.mark.parametrize("ins_torque, ins_position, verdict", [
    ((0.7, 1.3), (0.9, 1.1), "robust in torque mode but NOT in position mode"),
    ((0.9, 1.1), (0.75, 1.25), "robust in position mode but NOT in torque mode"),
    ((0.8, 1.2), (0.5, 1.5), "robust in both modes"),
    (None, (0.9, 1.1), "robust in neither mode"),
])
def test_findings_say_plainly_where_a_plan_is_robust(ins_torque, ins_position, verdict):
    comps = [C.Comparison("fj", "k", 1.0, mode, "equal peak", 2.5,
                          [_metric("nominal", None, 1e-2), _metric("robust k", ins), _metric("ZVD", ins, 5e-5)])
             for mode, ins in (("torque", ins_torque), ("position", ins_position))]
    found = C.statements(comps)
    assert any(f.startswith(f"equal peak: robust k (3.000 s) is {verdict} over k in [0.8, 1.2]:")
               for f in found), found
    assert any("robust k loses to ZVD by 2.00x in worst-case residual energy over k in [0.8, 1.2]" in f
               for f in found), found


@pytest.mark.parametrize("values, ins, verdict", [
    ((0.8, 1.0, 1.2), (0.75, 1.25), "is robust over k in [0.8, 1.2]"),
    ((0.5, 1.0, 1.5), (0.75, 1.25), "is NOT robust over k in [0.5, 1.5]"),   # the requested range decides
    ((0.9, 1.0, 1.1), None, "is NOT robust over k in [0.9, 1.1]"),
])
def test_one_mode_still_gives_every_command_a_verdict_over_the_requested_range(values, ins, verdict):
    comps = [C.Comparison("fj", "k", 1.0, "torque", "equal duration", 3.0,
                          [_metric(n, ins, values=values) for n in ("nominal", "robust k", "ZV", "ZVD", "EI")])]
    found = C.statements(comps)
    for name in ("nominal", "robust k", "ZV", "ZVD", "EI"):
        assert any(f.startswith(f"equal duration, torque mode: {name} (3.000 s) {verdict}") for f in found), found
    assert not any("30 %" in f for f in found)


@pytest.mark.parametrize("kwargs, match", [
    (dict(param="c"), "has no parameter 'c'"),
    (dict(values=np.array([0.0, 1.0])), "value of k must be finite and > 0"),
    (dict(values=np.array([1.0])), ">= 2 finite numbers"),
    (dict(modes=("velocity",)), "mode must be one of torque, position"),
    (dict(duration=None, effort_limit=None), "needs a duration .* or an effort limit"),
    (dict(robust=()), "at least one robust parameter"),
    (dict(robust=("q",)), "has no parameter 'q'"),
])
def test_run_comparison_rejects_bad_input(fj, kwargs, match):
    args = dict(param="k", values=np.array([0.7, 1.3]), modes=("torque",), robust=("k",), duration=5.0,
                effort_limit=None)
    args.update(kwargs)
    with pytest.raises(PlannerError, match=match):
        C.run_comparison(C.CompareRequest(fj, FJ_START, FJ_GOAL, P, **args))


@pytest.mark.slow
def test_equal_duration_comparison_flexible_joint(fj):
    """All commands last 5 s; the robust plan beats the nominal plan over +-30 %; ZVD/EI fit in torque mode."""
    comps = C.run_comparison(C.CompareRequest(fj, FJ_START, FJ_GOAL, P, "k", np.array([0.7, 1.0, 1.3]), ("torque",),
                                              ("k",), 5.0, None, settle=6.0))
    (c,) = comps
    names = [m.name for m in c.metrics]
    assert names == ["nominal", "robust k (torque plan)", "robust k (position plan)", *C.SHAPERS]
    # 1.5 and 2 periods of the 1.414 rad/s mode (6.7 s, 8.9 s) are longer than the move: reported, not built
    assert {m.name for m in c.metrics if m.note.startswith("does not fit")} == {"2-hump EI", "3-hump EI"}
    for m in c.metrics:
        if m.note.startswith("does not fit"):
            assert math.isnan(m.duration)
            continue
        assert m.duration == pytest.approx(5.0, abs=1e-9)
        # plans are vibration free on the nominal plant; ZV / ZVD / MZV / 2-hump EI leave the cubic spring
        # term's share; EI and 3-hump EI leave their tolerable 5 % by design
        bound = {"EI": 1e-4, "3-hump EI": 1e-4, "SI": 1e-4, "ZV": 1e-7, "ZVD": 1e-7, "MZV": 1e-7,
                 "2-hump EI": 1e-7}.get(m.name, 1e-11)
        assert m.residual_energy[1] < bound, m.name
    assert c.metric("robust k (torque plan)").worst_energy < 0.2 * c.metric("nominal").worst_energy


@pytest.mark.slow
def test_compare_cli_writes_tables_and_plots(tmp_path, capsys):
    out = tmp_path / "cmp"
    rc = main(["compare", "config/mass_spring.yaml", "--param", "k", "--range", "0.7:1.3:3", "--mode", "both",
               "--duration", "7", "--settle", "4", "--out", str(out)])
    assert rc == 0, capsys.readouterr().err
    data = json.loads((out / "compare.json").read_text())
    assert [(c["basis"], c["mode"]) for c in data["comparisons"]] == [("equal duration", "torque"),
                                                                       ("equal duration", "position")]
    torque = {m["name"]: m for m in data["comparisons"][0]["commands"]}
    assert set(torque) == {"nominal", "robust k", *C.SHAPERS}
    unfit = {n for n in torque if torque[n]["note"].startswith("does not fit")}
    assert unfit == {"2-hump EI", "3-hump EI"}  # 1.5 and 2 periods of the 1 rad/s mode: longer than 7 s
    assert all(torque[n]["duration"] == pytest.approx(7.0) for n in torque if n not in unfit)
    assert all(torque[n]["duration"] is None for n in unfit)  # NaN in the table, null in the JSON
    assert len(torque["ZVD"]["residual"]) == 3
    md = (out / "compare.md").read_text()
    assert "| ZVD | 7.000 |" in md and "## Findings" in md
    for f in ("residual_equal-duration_torque.png", "effort_equal-duration_position.png"):
        assert (out / f).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize("extra, match", [
    (["--range", "0.7:1.3"], "range must be LO:HI:N"),
    (["--range", "0:1.3:3"], "value of k must be finite and > 0"),
    (["--param", "c"], "has no parameter 'c'"),
    (["--duration", "-1"], "--duration must be > 0 or 'none'"),
    (["--duration", "none"], "needs a duration"),
    (["--settle", "0"], "--settle must be in \\(0, 10000\\] s"),
])
def test_compare_cli_errors_are_one_line(tmp_path, capsys, extra, match):
    args = ["compare", "config/mass_spring.yaml", "--param", "k", "--range", "0.7:1.3:3", "--out",
            str(tmp_path / "x")]
    rc = main(args + extra)
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and err.startswith("robust-planner: error:")
    assert __import__("re").search(match, err), err
    assert not (tmp_path / "x").exists()


@pytest.mark.slow
def test_several_robust_methods_compared(fj):
    """compare takes several robust methods (first order, second order, plant copies) side by side."""
    comps = C.run_comparison(C.CompareRequest(fj, FJ_START, FJ_GOAL, P, "k", np.array([0.7, 1.0, 1.3]), ("torque",),
                                              [("k",), ("k^2",), ("k@0.7", "k@1.3")], 6.0, None, settle=4.0))
    names = [m.name for m in comps[0].metrics]
    for label in ("k", "k^2", "k@0.7,k@1.3"):
        assert f"robust {label} (torque plan)" in names
    e = {m.name: m.residual_energy for m in comps[0].metrics}
    # the copies bring the k = 0.7 and k = 1.3 plants to rest exactly
    assert e["robust k@0.7,k@1.3 (torque plan)"][0] < 1e-10 and e["robust k@0.7,k@1.3 (torque plan)"][2] < 1e-10
    assert max(e["robust k^2 (torque plan)"]) < max(e["robust k (torque plan)"])


@pytest.mark.parametrize("ratio, vtol", [(1.2, 0.05), (1.6, 0.05), (1.3, 0.02)])
def test_si_shapers_meet_their_band_and_beat_ei_on_wide_bands(ratio, vtol):
    """V(w) computed directly (the impulse sum) on 1000 frequencies of the band; EI of the same V for reference."""
    w0 = 1.4142
    lo, hi = w0 / math.sqrt(ratio), w0 * math.sqrt(ratio)
    A, ts = C.si_shaper(lo, hi, vtol)
    assert A.min() >= 0 and A.sum() == pytest.approx(1.0) and ts[0] == 0.0
    w = np.linspace(lo, hi, 1000)
    V = np.abs((A[None, :] * np.exp(1j * np.outer(w, ts))).sum(axis=1))
    assert V.max() <= vtol * (1 + 1e-6)
    Ae, te = C.shaper("EI", w0, vtol)
    if C.residual_vibration(Ae, te, w).max() <= vtol * (1 + 1e-6):  # EI covers the band: SI is no longer
        assert ts[-1] <= te[-1] * (1 + 1e-3)


@pytest.mark.parametrize("args, match", [
    ((0.0, 1.0), "0 < w_lo <= w_hi"), ((2.0, 1.0), "0 < w_lo <= w_hi"), ((1.0, 2.0, 1.5), r"in \(0, 1\)"),
])
def test_si_shaper_rejects_bad_bands(args, match):
    with pytest.raises(PlanInputError, match=match):
        C.si_shaper(*args)


# --- damped shapers, MZV and the EI family: against an independent simulation of a damped mode -----------

def _simulated_vibration(A: np.ndarray, ts: np.ndarray, omega: float, zeta: float) -> float:
    """Oracle: ``x'' + 2 zeta omega x' + omega^2 x = omega^2 u`` driven by the shaped unit step (solve_ivp,
    one integration per interval between impulses, where ``u`` is constant), its vibration amplitude about 1
    right after the last impulse, over that of an unshaped step right after it is applied (the usual convention:
    the shaper's own delay does not count as damping)."""
    from scipy.integrate import solve_ivp

    wd = omega * math.sqrt(1 - zeta**2)

    def amplitude(amps, times):
        y = np.zeros(2)
        for i in range(len(times)):
            u = float(np.sum(amps[: i + 1]))
            end = times[i + 1] if i + 1 < len(times) else times[i]
            if end > times[i]:
                y = solve_ivp(lambda t, y: [y[1], omega**2 * (u - y[0]) - 2 * zeta * omega * y[1]],
                              (times[i], end), y, rtol=1e-12, atol=1e-14, method="DOP853").y[:, -1]
        e = y[0] - 1.0
        return math.hypot(e, (y[1] + zeta * omega * e) / wd)

    return amplitude(A, ts) / amplitude(np.array([1.0]), np.array([0.0]))


@pytest.mark.parametrize("kind", [k for k in C.SHAPERS if k != "SI"])
@pytest.mark.parametrize("zeta", [0.0, 0.05, 0.2])
@pytest.mark.parametrize("ratio", [0.8, 1.0, 1.25])
def test_residual_vibration_matches_a_simulated_damped_mode(kind, zeta, ratio):
    A, ts = C.shaper(kind, 3.0, zeta=zeta)
    assert A.min() > 0 and A.sum() == pytest.approx(1.0, abs=1e-14) and ts[0] == 0.0
    V = float(C.residual_vibration(A, ts, 3.0 * ratio, zeta)[0])
    assert V == pytest.approx(_simulated_vibration(A, ts, 3.0 * ratio, zeta), rel=1e-6, abs=1e-9)


@pytest.mark.parametrize("kind", ["ZV", "ZVD", "MZV"])
@pytest.mark.parametrize("zeta", [0.0, 0.1, 0.5])
def test_zero_vibration_shapers_cancel_a_damped_mode_exactly(kind, zeta):
    A, ts = C.shaper(kind, 7.0, zeta=zeta)
    assert _simulated_vibration(A, ts, 7.0, zeta) < 1e-8
    undamped = C.shaper(kind, 7.0)  # designed without the damping: not zero when there is damping
    if zeta > 0:
        assert _simulated_vibration(*undamped, 7.0, zeta) > 1e-3


@pytest.mark.parametrize("kind, length, at_design, zeros", [
    ("ZV", 0.5, 0.0, 1), ("ZVD", 1.0, 0.0, 1), ("MZV", 0.75, 0.0, 1),
    ("EI", 1.0, 0.05, 2), ("2-hump EI", 1.5, 0.0, 3), ("3-hump EI", 2.0, 0.05, 4),
])
def test_undamped_shapers_have_their_defining_curves(kind, length, at_design, zeros):
    """Length in periods; V at the design frequency; the EI family: between its zeros, humps of V_tol."""
    A, ts = C.shaper(kind, 2.0)
    assert ts[-1] == pytest.approx(length * math.pi, rel=1e-14)
    assert C.residual_vibration(A, ts, 2.0)[0] == pytest.approx(at_design, abs=1e-12)
    w = np.linspace(1.0, 3.0, 40001)
    V = C.residual_vibration(A, ts, w)
    minima = np.flatnonzero((V[1:-1] < V[:-2]) & (V[1:-1] < V[2:]) & (V[1:-1] < 1e-3)) + 1
    assert len(minima) == zeros
    if zeros > 1:
        assert V[minima[0]:minima[-1]].max() == pytest.approx(0.05, rel=1e-3)


def test_damped_shaper_times_stretch_with_the_damped_period():
    A0, t0 = C.shaper("ZVD", 5.0)
    A1, t1 = C.shaper("ZVD", 5.0, zeta=0.3)
    np.testing.assert_allclose(t1, t0 / math.sqrt(1 - 0.09), rtol=1e-14)
    K = math.exp(-0.3 * math.pi / math.sqrt(1 - 0.09))
    np.testing.assert_allclose(A1, np.array([1, 2 * K, K * K]) / (1 + K) ** 2, rtol=1e-14)


@pytest.mark.parametrize("zeta, match", [(1.0, r"damping ratio must be in \[0, 1\)"),
                                         (-0.1, "damping ratio"), (float("nan"), "damping ratio")])
def test_shaper_rejects_bad_damping(zeta, match):
    with pytest.raises(PlanInputError, match=match):
        C.shaper("ZV", 1.0, zeta=zeta)


@pytest.mark.parametrize("zeta", [0.0, 0.1])
def test_convolved_shapers_multiply_their_vibration(zeta):
    a, b = C.shaper("ZV", 2.0, zeta=zeta), C.shaper("ZVD", 9.0, zeta=zeta)
    A, ts = C.convolve([a, b])
    assert A.size == 6 and A.sum() == pytest.approx(1.0) and np.all(np.diff(ts) > 0)
    w = np.linspace(0.5, 15.0, 50)
    np.testing.assert_allclose(C.residual_vibration(A, ts, w, zeta),
                               C.residual_vibration(*a, w, zeta) * C.residual_vibration(*b, w, zeta), rtol=1e-9,
                               atol=1e-14)
    same = C.convolve([C.shaper("ZV", 2.0), C.shaper("ZV", 2.0)])  # coinciding impulses are merged
    np.testing.assert_allclose(same[0], [0.25, 0.5, 0.25], atol=1e-15)


def test_si_covers_damped_modes_over_a_damping_range():
    pts = [C.Mode(4.0, z) for z in np.linspace(0.0, 0.3, 30)]
    A, ts = C.si_shaper(4.0, 4.0, 0.05, points=pts)
    V = [C.residual_vibration(A, ts, 4.0, z)[0] for z in np.linspace(0.0, 0.3, 301)]
    assert max(V) <= 0.05 * (1 + 2e-2)


# --- models beyond the paper: a damped belt drive, a crane with two modes (not built in) ------------------

_ROOT = __import__("pathlib").Path(__file__).resolve().parents[3]


def _belt(c: float):
    from robust_planner.files.config import load_config
    cfg = load_config(_ROOT / "test" / "models" / "belt_drive.yaml")
    return cfg.model, {**cfg.model.parameter_values(), "c": c}


@pytest.mark.slow
@pytest.mark.parametrize("c", [0.2, 0.0])
def test_shapers_of_a_damped_belt_drive_cancel_its_mode(c):
    """The belt drive is linear: a zero-vibration shaper designed for the damped mode leaves no residual energy
    (independent simulation of the shaped command), and none of the rigid body's rounding is taken for a mode."""
    m, p = _belt(c)
    start, goal = np.zeros(4), np.array([0.2, 0.2, 0.0, 0.0])
    designs = CC.shaper_designs(m, goal, p, "torque", ("k", 32.0, 48.0))
    assert list(designs) == list(C.SHAPERS)
    base = C.rigid_profile(m, start, goal, p, 0.8)
    unshaped = residual(base, None, "torque").residual_energy
    for kind, (A, ts, note) in designs.items():
        assert ts[-1] < 2.01 * 2 * math.pi / 10.3246, (kind, ts[-1])  # at most 2 periods: no shaper of 1.2e8 s
        assert ("9.2376-11.3137 rad/s" if kind == "SI" else "at 10.3280 rad/s") in note
        e = residual(C.shaped_profile(base, A, ts), None, "torque").residual_energy
        bound = {"ZV": 1e-12, "ZVD": 1e-12, "MZV": 1e-12, "2-hump EI": 1e-12}.get(kind, 0.05**2 * (1 + 1e-3))
        assert e <= bound * unshaped, (kind, e / unshaped)
    if c > 0:
        A, ts = C.shaper("ZVD", C.natural_frequency(m, goal, p, "torque"))  # the undamped design leaves some
        assert residual(C.shaped_profile(base, A, ts), None, "torque").residual_energy > 1e-7 * unshaped


@pytest.mark.slow
def test_the_double_pendulum_crane_gets_one_shaper_per_mode():
    from robust_planner.files.config import load_config
    cfg = load_config(_ROOT / "examples" / "double_pendulum_crane.yaml")
    m, p = cfg.model, cfg.model.parameter_values()
    start, goal = np.zeros(6), np.array([1.0, 0, 0, 0, 0, 0])
    designs = CC.shaper_designs(m, goal, p, "torque", None)
    A, ts, note = designs["ZVD"]
    assert note.startswith("designed at 2 modes: ") and A.size == 9
    base = C.rigid_profile(m, start, goal, p, 2.0)
    both = residual(C.shaped_profile(base, A, ts), None, "torque").residual_energy
    first = residual(C.shaped_profile(base, *C.shaper("ZVD", C.natural_frequency(m, goal, p, "torque"))), None,
                     "torque").residual_energy
    assert both < 1e-3 * first  # the second mode, left alone, dominates the single-mode shaper's residual


def test_a_range_that_damps_the_mode_out_keeps_the_nominal_design():
    """c from 40 to 60 N s/m makes the belt overdamped (zeta > 5): SI falls back to the nominal mode."""
    m, p = _belt(0.2)
    designs = CC.shaper_designs(m, np.array([0.2, 0.2, 0.0, 0.0]), p, "torque", ("c", 40.0, 60.0))
    A, ts, note = designs["SI"]
    assert "10.3280-10.3280 rad/s, zeta 0.0258-0.0258" in note and A.sum() == pytest.approx(1.0)
