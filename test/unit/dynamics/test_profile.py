"""Sampling a plan for controllers: the grid, the values, and the last point as the rest state to hold."""
from pathlib import Path

import numpy as np
import pytest

from conftest import FJ_GOAL, FJ_START
from robust_planner.models import get_model
from robust_planner.dynamics.profile import sample
from robust_planner.methods.planning import plan, PlanRequest

OSC = str(Path(__file__).resolve().parents[2] / "models" / "linear_oscillator_model.py")


@pytest.mark.parametrize("tf, limit", [
    (2.0, None),      # tf a whole number of periods: the last sample is at tf itself
    (2.0, 2.5),       # ... with the effort saturated at the end (the case that kept pushing 2.5 N m)
    (2.0013, None),   # not a whole number: the last sample is past tf
    (3.75, 2.5),
])
def test_last_point_is_the_rest_state_whatever_tf_is(fj, tf, limit):
    res = plan(PlanRequest(fj, FJ_START, FJ_GOAL, tf, effort_limit=limit))
    assert res.success, res.message
    s = sample(res.profile(), 0.004)
    assert s.t[-1] >= tf - 1e-12 and s.t[-1] - tf < 0.004
    np.testing.assert_array_equal(s.positions[-1], [0.0, 0.0])
    np.testing.assert_array_equal(s.velocities[-1], [0.0, 0.0])
    np.testing.assert_array_equal(s.accelerations[-1], [0.0, 0.0])
    assert s.effort[-1] == 0.0
    if limit is not None and tf == 2.0:
        assert abs(s.effort[-2]) == pytest.approx(2.5, abs=1e-3)  # the move itself still ends saturated


def test_last_point_holds_the_goal_of_a_model_that_needs_holding_effort():
    osc = get_model(OSC)  # m q'' = -k q + u: holding q = 0.5 needs u = k q = 0.5
    res = plan(PlanRequest(osc, [0.0, 0.0], [0.5, 0.0], 2.0))
    assert res.success
    s = sample(res.profile(), 0.01)
    assert s.positions[-1, 0] == 0.5 and s.velocities[-1, 0] == 0.0 and s.accelerations[-1, 0] == 0.0
    assert s.effort[-1] == pytest.approx(0.5, rel=1e-12)


def test_samples_follow_the_plan(fj):
    res = plan(PlanRequest(fj, FJ_START, FJ_GOAL, 2.0))
    s = sample(res.profile(), 0.004)
    np.testing.assert_allclose(s.t, np.arange(501) * 0.004, rtol=0, atol=1e-12)
    x = res.states(s.t[:-1])
    np.testing.assert_allclose(s.positions[:-1], x[:, [0, 1]], rtol=0, atol=1e-12)
    np.testing.assert_allclose(s.velocities[:-1], x[:, [2, 3]], rtol=0, atol=1e-12)
    # accelerations: the model's right-hand side, checked against central differences of the velocities
    h = 1e-6
    fd = (res.states(s.t[1:-1] + h)[:, 2:] - res.states(s.t[1:-1] - h)[:, 2:]) / (2 * h)
    np.testing.assert_allclose(s.accelerations[1:-1], fd, rtol=0, atol=1e-4)


@pytest.mark.parametrize("period, match", [(0.0, "must be > 0"), (float("nan"), "must be > 0"), (-1.0, "must be > 0")])
def test_bad_period(fj, period, match):
    res = plan(PlanRequest(fj, FJ_START, FJ_GOAL, 2.0))
    with pytest.raises(ValueError, match=match):
        sample(res.profile(), period)


@pytest.mark.parametrize("tf", [2.0, 2.0013, 3.75])
def test_exact_end_keeps_the_final_impulse_and_ends_at_rest(fj, tf):
    res = plan(PlanRequest(fj, FJ_START, FJ_GOAL, tf, effort_limit=2.5))
    prof = res.profile()
    s = sample(prof, 0.004, exact_end=True)
    assert np.all(np.diff(s.t) > 0)                                      # JTC: strictly increasing
    assert s.t[-2] == tf and s.t[-1] == pytest.approx(tf + 1e-6, abs=1e-12)
    assert s.effort[-2] == pytest.approx(prof.u(tf)[0], abs=1e-12)       # u(tf-), not the rest effort
    assert s.effort[-1] == 0.0 and s.velocities[-1].tolist() == [0.0, 0.0] and s.accelerations[-1].tolist() == [0, 0]
    # linear interpolation of the sampled effort keeps the plan's impulse (oracle: fine quadrature of the plan)
    tt = np.linspace(0.0, tf, 200001)
    exact = np.trapezoid(prof.u_many(tt)[:, 0], tt)
    # within 1e-4 N m s (linear interpolation at the saturation corners); a ramp over the last period lost 5e-3
    assert np.trapezoid(s.effort, s.t) == pytest.approx(exact, abs=1e-4)
