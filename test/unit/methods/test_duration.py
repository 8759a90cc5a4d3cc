"""duration: auto: the linear bracket of the minimum time and the searches, against the bang-bang closed form."""
import numpy as np
import pytest
import sympy as sp

from conftest import FJ_GOAL, FJ_START, two_masses
from robust_planner.errors import PlanInputError
from robust_planner.methods.duration import least_peak_input, linear_minimum_time
from robust_planner.methods.planning import AUTO, PlanOptions, PlanRequest, plan
from robust_planner.methods.request import check
from robust_planner.models.base import Joint, Model


def _mass():
    """A unit mass on a rail (x'' = u)."""
    x, v, u = sp.symbols("x v u", real=True)
    return Model(name="mass", states=(x, v), state_units=("m", "m/s"), inputs=(u,), input_units=("N",), params=(),
                 nominal=(), param_units=(), f=sp.Matrix([v, u]), joints=(Joint("a", "x", "v", True),),
                 effort_input="u", energy=v**2 / 2)


@pytest.mark.parametrize("d, T", [(1.0, 2.0), (0.25, 3.0)])
def test_the_least_peak_of_a_rest_to_rest_move_is_the_bang_bang_one(d, T):
    # x'' = u from rest to d at rest in T: the least max |u| is 4 d / T^2 (bang-bang, one switch at T/2); the
    # piecewise-linear input of the linear program needs a little more (its switch takes one interval)
    req = check(PlanRequest(_mass(), [0.0, 0.0], [d, 0.0], AUTO, effort_limit=1.0))
    lp = least_peak_input(req, T)
    assert lp.need == pytest.approx(4 * d / T**2, rel=2e-2) and lp.need >= 4 * d / T**2 * (1 - 1e-9)
    u = lp.U[:, 0]
    assert np.all(u[: u.size // 2 - 2] > 0) and np.all(u[u.size // 2 + 2:] < 0)  # accelerate, then brake


@pytest.mark.parametrize("d, gamma", [(1.0, 1.0), (0.5, 2.0)])
def test_the_linear_minimum_time_is_two_root_d_over_gamma(d, gamma):
    req = check(PlanRequest(_mass(), [0.0, 0.0], [d, 0.0], AUTO, effort_limit=gamma))
    at_max = least_peak_input(req, 60.0)
    assert linear_minimum_time(req, gamma, at_max, 1e-3).duration == pytest.approx(2 * np.sqrt(d / gamma), rel=1e-2)


@pytest.mark.slow
def test_duration_auto_is_resolved_to_a_millisecond(fj):
    best = plan(PlanRequest(fj, FJ_START, FJ_GOAL, AUTO, effort_limit=2.5))
    assert best.success
    shorter = plan(PlanRequest(fj, FJ_START, FJ_GOAL, best.duration - 1e-3, effort_limit=2.5))
    assert not shorter.success
    assert best.peak_effort <= 2.5


@pytest.mark.slow
def test_duration_auto_with_two_effort_inputs_is_the_bang_bang_time():
    # each double integrator's minimum time under |u| <= 1 is 2 sqrt(d): the longer axis (1 m: 2 s) sets it
    res = plan(PlanRequest(two_masses(), [0, 0, 0, 0], [1.0, 0.25, 0, 0], AUTO, effort_limit=1.0,
                           options=PlanOptions(resolution=1e-3)))
    assert res.success, res.message
    assert res.duration == pytest.approx(2.0, abs=2e-3)


@pytest.mark.parametrize("request_, match", [
    (dict(effort_limit=None), "duration auto needs a finite effort limit"),
    (dict(robust=("k=0.7:1.3",), effort_limit=2.5), "duration auto is not defined for worst-case terms"),
])
def test_auto_refuses_what_has_no_minimum_time(fj, request_, match):
    with pytest.raises(PlanInputError, match=match):
        plan(PlanRequest(fj, FJ_START, FJ_GOAL, AUTO, **request_))
