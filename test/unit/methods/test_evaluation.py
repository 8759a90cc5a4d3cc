"""Evaluation: execution modes, metrics, sweeps."""
import numpy as np
import pytest

from conftest import FJ_GOAL, FJ_START
from robust_planner.errors import PlanInputError
from scipy.integrate import solve_ivp

from robust_planner.methods.evaluation import parse_range, residual, residuals, simulate, sweep
from robust_planner.models import get_model
from robust_planner.methods.planning import plan, PlanRequest


@pytest.mark.parametrize("mode", ["torque", "position"])
def test_nominal_plant_has_no_residual(paper_iv, mode):
    r = residual(paper_iv["robust_constrained"].profile(), None, mode)
    assert r.residual_energy < 1e-12 and max(r.peak_to_peak.values()) < 1e-6


def test_residual_energy_is_conserved_after_tf(paper_iv):
    """E = T + U with U = k (dq^2/2 + dq^4/4): constant over the settle window."""
    fj = get_model("flexible_joint")
    r = simulate(paper_iv["nominal"].profile(), {"k": 1.3}, "torque", settle=8.0)
    q1, q2, w1, w2 = r.states[r.t >= 2.0].T
    dq = q2 - q1
    E = 0.5 * (w1**2 + w2**2) + 1.3 * (dq**2 / 2 + dq**4 / 4)
    np.testing.assert_allclose(E, r.residual_energy, rtol=1e-7)
    assert fj.name == "flexible_joint"


def test_position_mode_motor_follows_the_plan_exactly(paper_iv):
    r = simulate(paper_iv["robust"].profile(), {"k": 1.3}, "position")
    assert r.peak_to_peak["motor"] < 1e-9  # the drive holds the motor after tf
    assert r.peak_to_peak["link"] > 1e-4


def test_position_model_torque_and_position_modes_agree():
    m = get_model("flexible_joint_position")
    res = plan(PlanRequest(m, FJ_START, FJ_GOAL, 3.0, ("k",)))
    assert res.success, res.message
    prof = res.profile()
    a, b = residual(prof, {"k": 1.2}, "torque"), residual(prof, {"k": 1.2}, "position")
    # position mode snaps the motor to its final setpoint at tf (a ~1e-8 correction)
    assert a.residual_energy == pytest.approx(b.residual_energy, rel=1e-5)


def _hand_energy(prof, k):
    """Oracle: the flexible joint written out by hand (q1, q2, w1, w2; unit inertias, U = k (dq^2/2 + dq^4/4)),
    integrated alone by Radau, and its energy at tf."""
    def rhs(t, x):
        q1, q2, w1, w2 = x
        f = k * ((q2 - q1) + (q2 - q1) ** 3)
        return [w1, w2, float(prof.u(min(t, prof.duration))[0]) + f, -f]
    ts = sorted({0.0, prof.duration, *[b for b in prof.breakpoints if 0 < b < prof.duration]})
    x = np.asarray(prof.start, dtype=float)
    for a, b in zip(ts[:-1], ts[1:]):
        x = solve_ivp(rhs, (a, b), x, method="Radau", rtol=1e-11, atol=1e-13).y[:, -1]
    q1, q2, w1, w2 = x - np.asarray(prof.goal, dtype=float) * [1, 1, 0, 0]
    return 0.5 * (w1**2 + w2**2) + k * ((q2 - q1) ** 2 / 2 + (q2 - q1) ** 4 / 4)


@pytest.mark.parametrize("plan_name", ["nominal", "robust"])
def test_plants_integrated_together_match_each_alone(paper_iv, plan_name):
    """The stacked integration of residuals(): each plant's energy as a hand-written model integrated alone."""
    prof = paper_iv[plan_name].profile()
    ks = [0.7, 1.0, 1.3]
    together = residuals(prof, [{"k": k} for k in ks], "torque", settle=1.0)
    assert [r.parameters["k"] for r in together] == ks
    # DOP853 at rtol 1e-11 over a collocation input with kinks at its mesh nodes: ~1e-6 relative in the energy
    # (one plant alone, 3e-7; the stack steps for all three); tighter tolerances converge to the oracle
    np.testing.assert_allclose([r.residual_energy for r in together], [_hand_energy(prof, k) for k in ks],
                               rtol=5e-6, atol=1e-13)


@pytest.mark.parametrize("mode", ["torque", "position"])
def test_residuals_of_several_plants_are_each_plants_residual(paper_iv, mode):
    prof = paper_iv["robust"].profile()
    plants = [{"k": 0.8}, {"k": 1.25}, {"k": 1.0, "J2": 1.1}]
    together = residuals(prof, plants, mode, settle=2.0)
    # the stack takes other steps than each plant alone over the input's kinks: ~1e-5 relative at most
    # (plants 25 % apart, a mixed-up column, would differ by tens of per cent)
    for r, pl in zip(together, plants):
        alone = residual(prof, pl, mode, settle=2.0)
        assert r.parameters == alone.parameters
        assert r.residual_energy == pytest.approx(alone.residual_energy, rel=2e-5, abs=1e-14)
        for j in alone.peak:
            assert r.peak[j] == pytest.approx(alone.peak[j], rel=2e-5, abs=1e-10)
            assert r.peak_to_peak[j] == pytest.approx(alone.peak_to_peak[j], rel=2e-5, abs=1e-10)
    assert residuals(prof, [], mode) == []


def test_sweep_over_a_grid(paper_iii):
    out = sweep(paper_iii["robust"].profile(), {"k": [0.8, 1.0, 1.2], "m": [0.9, 1.1]})
    assert len(out) == 6
    assert out[0].parameters["k"] == 0.8 and out[0].parameters["m"] == 0.9


@pytest.mark.parametrize(
    "text, expected, match",
    [
        ("0.7:1.3:3", [0.7, 1.0, 1.3], None),
        ("1:2", None, "range must be LO:HI:N"),
        ("a:b:3", None, "range must be LO:HI:N"),
        ("0:1:0", None, "N >= 1"),
        ("0:inf:3", None, "finite bounds"),
    ],
)
def test_parse_range(text, expected, match):
    if match:
        with pytest.raises(PlanInputError, match=match):
            parse_range(text)
    else:
        np.testing.assert_allclose(parse_range(text), expected)


@pytest.mark.parametrize("kwargs, match", [(dict(mode="velocity"), "mode must be one of"),
                                           (dict(settle=-1.0), "settle window must be > 0")])
def test_bad_evaluation_arguments(paper_iii, kwargs, match):
    with pytest.raises(PlanInputError, match=match):
        simulate(paper_iii["nominal"].profile(), None, **kwargs)
