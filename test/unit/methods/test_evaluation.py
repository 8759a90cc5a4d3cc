"""Evaluation: execution modes, metrics, sweeps."""
import numpy as np
import pytest

from conftest import FJ_GOAL, FJ_START
from robust_planner.errors import PlanInputError
from robust_planner.methods.evaluation import parse_range, residual, simulate, sweep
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
