"""Input shapers (ZV, ZVD, MZV, EI family, SI): closed-form tables, the modes they cancel on linear and damped
plants (an independent simulation as oracle), retargeting, and their refusals."""

import math
import numpy as np
import pytest
import sympy as sp
from conftest import FJ_GOAL, FJ_START
from robust_planner.analysis import compare as C
from robust_planner.analysis.compare import commands as CC
from robust_planner.errors import PlanInputError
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


@pytest.mark.slow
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
