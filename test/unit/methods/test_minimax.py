"""Worst-case (minimax) plans: the issue's physical limits, independent re-simulation, failure paths."""
import math
from pathlib import Path

import numpy as np
import pytest

from conftest import FJ_GOAL, FJ_START
from robust_planner.methods import minimax
from robust_planner.errors import ModelError, PlanInputError
from robust_planner.methods.evaluation import end_energies, residual
from robust_planner.models import get_model
from robust_planner.methods.planning import AUTO, plan, PlanOptions, PlanRequest

CRANE = str(Path(__file__).resolve().parents[2] / "models" / "gantry_crane.py")


@pytest.fixture(scope="module")
def fj_plans(fj):
    """The issue's case: flexible joint 0.1 -> 0 rad, tf 3.75 s, |u| <= 2.5, k in [0.7, 1.3]."""
    return {exact: plan(PlanRequest(fj, FJ_START, FJ_GOAL, 3.75, ("k=0.7:1.3",) + (("exact",) if exact else ()), 2.5))
            for exact in (False, True)}


@pytest.mark.parametrize("exact, bound", [
    (False, 2.55e-5),  # the linearised global minimum is 2.47e-5; the paper's first-order plan 1.136e-4
    (True, 8.7e-5),  # with "exact at nominal" the limit is about 8.5e-5
])
@pytest.mark.slow
def test_worst_case_reaches_the_physical_limit(fj_plans, exact, bound):
    res = fj_plans[exact]
    assert res.success, res.message
    assert res.worst_energy <= bound
    # independent oracle: the offline evaluation (solve_ivp, rtol 1e-11, settle window) on a grid
    prof = res.profile()
    grid = np.linspace(0.7, 1.3, 25)
    e = np.array([residual(prof, {"k": float(v)}).residual_energy for v in grid])
    assert e.max() <= res.worst_energy * (1 + 1e-3)  # the plan's own validation is not optimistic
    k_worst = dict(res.worst_at)["k"]
    at = residual(prof, {"k": k_worst}).residual_energy
    np.testing.assert_allclose(at, res.worst_energy, rtol=2e-3)


def test_worst_case_beats_the_first_order_plan(fj, fj_plans):
    first = plan(PlanRequest(fj, FJ_START, FJ_GOAL, 3.75, ("k",), 2.5))
    e_first = end_energies(first.profile(), "k", np.linspace(0.7, 1.3, 61)).max()
    assert e_first > 4 * fj_plans[False].worst_energy  # 1.136e-4 against 2.46e-5


@pytest.mark.parametrize("exact", [False, True])
def test_effort_limit_and_end_conditions_hold_on_a_fine_grid(fj, fj_plans, exact):
    res = fj_plans[exact]
    t = np.linspace(0.0, res.duration, 20001)
    assert np.abs(res.inputs(t)[:, 0]).max() <= 2.5 + 1e-3
    nominal = residual(res.profile(), {"k": 1.0})
    if exact:  # the nominal plant ends at the goal
        assert nominal.end_error <= 1e-6 and nominal.residual_energy <= 1e-10
    else:  # only the common angle is fixed: the energy does not see it
        x_tf = res.states(np.array([res.duration]))[0]
        assert abs(x_tf[0] + x_tf[1]) <= 1e-6


def test_states_are_the_nominal_re_simulation(fj, fj_plans):
    """The plan's states (Hermite on the fine re-simulation) against an independent integration."""
    from scipy.integrate import solve_ivp

    res = fj_plans[False]
    F = res.model.f
    import sympy as sp

    f = sp.lambdify((res.model.states, res.model.inputs, res.model.params), list(F))
    sol = solve_ivp(lambda t, x: f(x, res.inputs(np.array([t]))[0], [1.0, 1.0, 1.0]), (0, res.duration),
                    FJ_START, rtol=1e-11, atol=1e-13, dense_output=True, max_step=0.01)
    t = np.linspace(0, res.duration, 301)
    np.testing.assert_allclose(res.states(t), sol.sol(t).T, atol=1e-7)


@pytest.mark.slow
def test_a_box_of_two_parameters(fj):
    res = plan(PlanRequest(fj, FJ_START, FJ_GOAL, 4.0, ("k=0.8:1.2", "J2=0.9:1.1"), 2.5))
    assert res.success, res.message
    at = dict(res.worst_at)
    assert set(at) == {"k", "J2"} and 0.8 <= at["k"] <= 1.2 and 0.9 <= at["J2"] <= 1.1
    prof = res.profile()
    for k, j2 in [(0.8, 0.9), (1.2, 1.1), (0.8, 1.1), (1.2, 0.9), (1.0, 1.0)]:
        assert residual(prof, {"k": k, "J2": j2}).residual_energy <= res.worst_energy * (1 + 1e-3)


@pytest.mark.slow
def test_a_user_model_the_crane():
    crane = get_model(CRANE)
    res = plan(PlanRequest(crane, [0, 0, 0, 0], [1, 0, 0, 0], 4.0, ("L=0.8:1.2",), 2.0))
    assert res.success, res.message
    nominal = plan(PlanRequest(crane, [0, 0, 0, 0], [1, 0, 0, 0], 4.0, (), 2.0))
    grid = np.linspace(0.8, 1.2, 21)
    assert end_energies(res.profile(), "L", grid).max() <= res.worst_energy * (1 + 1e-3)
    assert res.worst_energy < 0.2 * end_energies(nominal.profile(), "L", grid).max()
    assert abs(res.states(np.array([4.0]))[0][0] - 1.0) <= 1e-6  # the cart arrives


@pytest.mark.parametrize("terms, limit, match, error", [
    (("k=0.7:1.3",), None, "need an effort limit", PlanInputError),
    (("k=1.1:1.3",), 2.5, r"must contain the planned value k=1", PlanInputError),
    (("k=0.7:1.3", "k"), 2.5, "cannot be combined", ModelError),
    (("exact",), 2.5, "needs a range term", ModelError),
    (("k=1.3:0.7",), 2.5, "LO < HI", ModelError),
    (("k=0.7:1.3", "J1=1:2", "J2=1:2"), 2.5, "one or two ranges", ModelError),
    (("k=0.7:x",), 2.5, "LO:HI numbers", ModelError),
    (("k=0:1.3",), 2.5, "must be finite and > 0", ModelError),
])
def test_bad_worst_case_requests(fj, terms, limit, match, error):
    with pytest.raises(error, match=match):
        plan(PlanRequest(fj, FJ_START, FJ_GOAL, 3.75, terms, limit))


def test_duration_auto_points_to_spec_mode(fj):
    with pytest.raises(PlanInputError, match="ask spec mode"):
        plan(PlanRequest(fj, FJ_START, FJ_GOAL, AUTO, ("k=0.7:1.3",), 2.5))


def test_a_duration_too_short_fails_with_the_reason(fj):
    res = plan(PlanRequest(fj, FJ_START, FJ_GOAL, 0.5, ("k=0.7:1.3", "exact"), 2.5))
    assert not res.success and "misses its end conditions" in res.message
    assert math.isfinite(res.worst_energy) or res.trajectory is None


def test_warm_start_from_a_neighbouring_duration(fj, fj_plans):
    warm = plan(PlanRequest(fj, FJ_START, FJ_GOAL, 3.8, ("k=0.7:1.3",), 2.5, options=PlanOptions(guess=fj_plans[False])))
    assert warm.success and warm.worst_energy < fj_plans[False].worst_energy * 1.01


def test_the_trajectory_pickles(fj_plans):
    import pickle

    res = pickle.loads(pickle.dumps(fj_plans[False]))
    np.testing.assert_allclose(res.inputs(np.array([1.0])), fj_plans[False].inputs(np.array([1.0])))


@pytest.mark.parametrize("values, dims, expected", [
    (np.array([0.0, 2.0, 1.0, 3.0]), 1, [3, 1]),
    (np.array([5.0, 1.0, 2.0, 1.5]), 1, [0, 2]),
    (np.array([1.0, .5, .2, .5, .3, .1, .2, .1, 2.0, 7.0]), 2, [8, 0]),  # a refinement appended: not a grid point
])
def test_local_maxima(values, dims, expected):
    grid = np.zeros((values.size, dims))
    assert minimax._local_maxima(values, grid, dims) == expected


def _bump(x):
    """A smooth energy with two interior maxima (x = 0.3037 exactly, between grid points; the other near 0.72) and a rise to the right end."""
    return np.exp(-((x - 0.3037) / 0.05) ** 2) + 0.8 * np.exp(-((x - 0.72) / 0.08) ** 2) * (1 + 0.3 * (x - 0.72)) \
        + 0.6 * np.exp((x - 1.0) / 0.02)


@pytest.mark.parametrize("fn, where, rtol", [
    (_bump, 0.3037, 1e-9),  # an interior maximum between grid points: its value to 1e-9
    (_bump, None, 1e-9),  # the asymmetric one: the dense maximum is the oracle
    (lambda x: 1.0 - x, 0.0, 0.0),  # at the box's end, falling inward: the end itself, exactly
    (lambda x: np.ones_like(x), None, 0.0),  # flat: no vertex, the grid value
    (lambda x: x ** 2, 1.0, 0.0),  # convex: the end of the box
])
def test_refined_peaks_against_a_dense_oracle(fn, where, rtol):
    axis = np.linspace(0.0, 1.0, 81)
    values = fn(axis)
    peaks = minimax._local_maxima(values, axis[:, None], 1)[:3]
    calls = []

    def energy(points):
        calls.append(points.size)
        return fn(points)

    pts, es = minimax._refine_peaks(energy, axis, values, peaks)
    assert len(calls) == 2 and pts.shape == es.shape == (4 * len(peaks),)  # two batched re-simulations
    assert np.all((pts >= 0.0) & (pts <= 1.0))
    np.testing.assert_allclose(es, fn(pts), rtol=0, atol=0)
    best = max(es.max(), values.max())
    if where is not None:
        np.testing.assert_allclose(best, float(fn(np.array([where]))[0]), rtol=rtol, atol=0)
    for i in peaks:  # against a dense grid around every peak
        dense = np.linspace(max(0.0, axis[i] - axis[1]), min(1.0, axis[i] + axis[1]), 20001)
        near = np.abs(pts - axis[i]) <= axis[1]
        found = max(es[near].max(initial=-np.inf), values[i])
        np.testing.assert_allclose(found, fn(dense).max(), rtol=max(rtol, 1e-9), atol=0)


def test_no_peaks_no_refinement():
    pts, es = minimax._refine_peaks(lambda p: p, np.linspace(0, 1, 5), np.zeros(5), [])
    assert pts.size == es.size == 0
