"""Minimum-time plans by switching times: closed forms, the linear program, re-simulation, the fallback."""
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from conftest import FJ_GOAL, FJ_START
from robust_planner.methods import mintime
from robust_planner.errors import InfeasibleError
from robust_planner.dynamics.linear import min_peak_effort
from robust_planner.models import get_model
from robust_planner.methods.collocation import setup
from robust_planner.methods.planning import AUTO, PlanOptions, PlanRequest, plan
from robust_planner.methods.request import check

MODELS = Path(__file__).resolve().parents[2] / "models"


@pytest.fixture(scope="module")
def osc():
    return get_model(str(MODELS / "linear_oscillator_model.py"))


@pytest.mark.parametrize("u, tf, signs, durations", [
    ([1, 1, -1, -1], 3.0, [1, -1], [1.5, 1.5]),                  # crossing half-way between knots 1 and 2
    ([-2, -2, 1, 1, 1], 4.0, [-1, 1], [1 + 2 / 3, 4 - 1 - 2 / 3]),  # crossing at 2/3 of the interval
    ([1, 1, 0, -1, -1], 4.0, [1, -1], [2.0, 2.0]),               # a zero knot: the crossing at it
    ([1, 1, 1, 1, 1], 2.0, [1], [2.0]),                          # one arc
    ([1, 1, -0.2, 1, 1, 1, 1], 6.0, [1], [6.0]),                 # a blip shorter than one interval: merged
    ([0, 0, 0], 1.0, [], []),                                    # no sign at all
])
def test_arcs_from_input(u, tf, signs, durations):
    got_signs, got_d = mintime.arcs_from_input(np.array(u, dtype=float), tf)
    assert got_signs == signs
    np.testing.assert_allclose(got_d, durations, rtol=0, atol=1e-12)
    if signs:
        assert got_d.sum() == pytest.approx(tf, abs=1e-12)


def _oscillator_minimum_time(D, gamma):
    """Rest-to-rest q'' = -q + u from (D, 0) to the origin, |u| <= gamma, D <= 2 gamma: two arcs.

    ``u = -gamma`` on a circle about (-gamma, 0) of radius D + gamma, then ``u = +gamma`` on the circle
    about (gamma, 0) through the origin (radius gamma); in the phase plane ``q - c = r cos(phi)``,
    ``v = -r sin(phi)``, ``dphi/dt = 1``.
    """
    r1 = D + gamma
    th1 = math.acos((3 * gamma**2 + r1**2) / (4 * gamma * r1))
    P = np.array([-gamma + r1 * math.cos(th1), -r1 * math.sin(th1)])
    phi_P = math.atan2(-P[1], P[0] - gamma)  # angle of P about (gamma, 0)
    return th1 + (math.pi - phi_P), th1


@pytest.mark.parametrize("D, gamma", [(0.5, 1.0), (1.0, 1.0), (0.2, 0.5)])
def test_oscillator_minimum_time_is_the_closed_form(osc, D, gamma):
    res = plan(PlanRequest(osc, [D, 0.0], [0.0, 0.0], AUTO, effort_limit=gamma))
    T, switch = _oscillator_minimum_time(D, gamma)
    assert res.success and res.trajectory is not None, res.message
    assert res.duration == pytest.approx(T, rel=1e-7)
    assert "bang-bang" in res.message
    # the input: -gamma, then +gamma from the closed-form switch
    np.testing.assert_allclose(res.inputs(np.array([0.5 * switch, 0.5 * (switch + T)]))[:, 0], [-gamma, gamma])
    tr = res.trajectory
    assert tr.knots[1] == pytest.approx(switch, rel=1e-6)


def _resimulated_end(model, res, params):
    """The model's own equations under the plan's input, by Radau, restarted at every switch."""
    from robust_planner.dynamics.pmp import derive

    nominal = derive(model, (), False)
    p = np.array([params[n] for n in model.param_names])
    edges = np.unique(res.trajectory.knots)
    x = np.array(res.start, dtype=float)
    for a, b in zip(edges[:-1], edges[1:]):
        u = res.inputs(np.array([0.5 * (a + b)]))[0]
        sol = solve_ivp(lambda _t, z: nominal.F(z, u, p), (a, b), x, method="Radau", rtol=1e-12, atol=1e-14)
        x = sol.y[:, -1]
    return x


@pytest.mark.parametrize("robust, switches", [((), 3), (("k",), 5)])
@pytest.mark.slow
def test_flexible_joint_minimum_time(fj, robust, switches):
    """Bang-bang within the limit, at the goal by an independent re-simulation, and no longer than the
    shortest duration at which the collocation planner succeeds (2 ms later it does)."""
    res = plan(PlanRequest(fj, FJ_START, FJ_GOAL, AUTO, robust, 2.5))
    assert res.success and res.trajectory is not None, res.message
    assert res.mesh_size == switches + 1
    t = np.linspace(0.0, res.duration, 20001)
    assert np.abs(res.inputs(t)[:, 0]).max() <= 2.5 + 1e-12
    assert res.cost == pytest.approx(0.5 * 2.5**2 * res.duration, rel=1e-12)
    x_end = _resimulated_end(fj, res, fj.parameter_values())
    np.testing.assert_allclose(x_end, FJ_GOAL, rtol=0, atol=1e-6)
    assert res.solve_time_s > 0
    later = plan(PlanRequest(fj, FJ_START, FJ_GOAL, res.duration + 2e-3, robust, 2.5))
    assert later.success and later.peak_effort <= 2.5 + 1e-6
    # the minimum-effort plan just after the minimum time costs a little less than the bang-bang one
    assert later.cost < res.cost < later.cost * 1.1


@pytest.mark.slow
def test_robust_sensitivities_vanish_at_the_end(fj):
    """S(tf) = dx(tf)/dk by central differences of the re-simulated end state: zero to first order."""
    res = plan(PlanRequest(fj, FJ_START, FJ_GOAL, AUTO, ("k",), 2.5))
    p = fj.parameter_values()
    dk = 1e-4
    hi = _resimulated_end(fj, res, {**p, "k": p["k"] + dk})
    lo = _resimulated_end(fj, res, {**p, "k": p["k"] - dk})
    S = (hi - lo) / (2 * dk)
    assert np.abs(S).max() < 1e-5, S


@pytest.mark.slow
def test_linear_plant_agrees_with_the_linear_program(osc):
    """For a linear plant the least-peak LP is the same problem: at the minimum time it needs the limit,
    and 1 % earlier more than the limit."""
    res = plan(PlanRequest(osc, [0.5, 0.0], [0.0, 0.0], AUTO, ("k",), 1.0))
    assert res.success and res.trajectory is not None, res.message

    def need(T):
        prob = setup(check(PlanRequest(osc, [0.5, 0.0], [0.0, 0.0], T, ("k",), options=PlanOptions(max_nodes=100))))
        return min_peak_effort(prob.lin_goal, prob.z0, prob.zf, prob.report.keep, T, 0, intervals=2000)

    assert need(res.duration * 1.001) <= 1.0 + 1e-3
    assert need(res.duration * 0.99) > 1.0


def _problem(fj, robust, T):
    req = check(PlanRequest(fj, FJ_START, FJ_GOAL, T, robust, options=PlanOptions(max_nodes=100)))
    return setup(req), req.params


def _switching(model, prob, params):
    return mintime.SwitchingProblem(model, ("k",), prob.z0, prob.zf, prob.report.keep, params, 2.5)


def _alternating(first, arcs, T, knots=201):
    t = np.linspace(0.0, T, knots)
    return first * 2.5 * (-1.0) ** np.searchsorted(np.linspace(0.0, T, arcs + 1)[1:-1], t)


@pytest.mark.parametrize("first, arcs, found", [
    (-1, 6, True),   # the right structure, even switches
    (1, 7, True),    # one arc too many: it shrinks to nothing
    (-1, 10, True),  # four too many
    (1, 6, False),   # the wrong first sign: no such plan (the caller keeps its collocation search)
    (-1, 5, False),  # too few arcs for the six end conditions
])
@pytest.mark.slow
def test_any_start_gives_the_minimum_or_declines(fj, first, arcs, found):
    """From a poor structure the method finds the one minimum time or says it failed: never a longer plan."""
    best = plan(PlanRequest(fj, FJ_START, FJ_GOAL, AUTO, ("k",), 2.5))
    prob, params = _problem(fj, ("k",), 4.5)
    out = mintime.solve_from_input(_switching(fj, prob, params), _alternating(first, arcs, 4.5), 4.5)
    assert out.success == found, out.message
    if found:
        assert out.duration == pytest.approx(best.duration, rel=1e-6)
        assert out.signs == (-1, 1, -1, 1, -1, 1)
    else:
        assert "IPOPT" in out.message or "no arc durations of this structure" in out.message


def test_the_switching_function_check_can_fail(fj):
    """At the minimum the switching function agrees with every arc; with the multipliers negated (the
    stationary point of the *longest* time) it disagrees almost everywhere."""
    prob, params = _problem(fj, ("k",), 4.5)
    problem = _switching(fj, prob, params)
    out = mintime.solve_from_input(problem, _alternating(-1, 6, 4.5), 4.5)
    assert out.success
    d = np.diff(np.r_[0.0, out.switches, out.duration])
    args = (problem, list(out.signs), d)
    assert mintime.violations(*args, np.array(out.multipliers)).size == 0
    assert mintime.violations(*args, -np.array(out.multipliers)).size > 0.5 * d.size * mintime.ARC_STEPS


@pytest.mark.parametrize("change, match", [
    (dict(inputs=2), "one input"),
    (dict(lp=np.zeros(201)), "no sign"),
])
def test_unsuitable_requests_are_declined(fj, change, match):
    prob, params = _problem(fj, ("k",), 3.6)
    model = fj
    if "inputs" in change:  # the check comes first: a stand-in with two inputs is enough
        from types import SimpleNamespace

        model = SimpleNamespace(inputs=("u", "extra"))
    lp = change.get("lp", np.ones(201))
    out = mintime.solve_from_input(_switching(model, prob, params), lp, 3.6)
    assert not out.success
    assert match in out.message


def test_infeasible_limit_is_refused_at_once(fj):
    with pytest.raises(InfeasibleError, match="linearised plant needs"):
        plan(PlanRequest(fj, FJ_START, FJ_GOAL, AUTO, ("k",), 1e-4, options=PlanOptions(t_max=10.0)))


@pytest.mark.slow
def test_the_collocation_search_remains_the_fallback(fj, monkeypatch):
    """Where the switching-time method declines, duration auto still answers by its collocation search."""
    monkeypatch.setattr(mintime, "solve", lambda *a, **k: mintime.MinTimeOutcome(False, "declined for the test"))
    res = plan(PlanRequest(fj, FJ_START, FJ_GOAL, AUTO, effort_limit=2.5))
    assert res.success and res.trajectory is None and res.sol is not None
    monkeypatch.undo()
    bang = plan(PlanRequest(fj, FJ_START, FJ_GOAL, AUTO, effort_limit=2.5))
    assert bang.duration <= res.duration <= bang.duration + 2e-3


@pytest.mark.parametrize("limit, T", [(50.0, 1.69598), (1000.0, 0.639358)])
@pytest.mark.slow
def test_large_limits_by_continuation_in_the_limit(fj, limit, T):
    """Large deflections stiffen the spring: the minimum time is well below the linearised one (LP: 2.21 s at
    50), out of reach from the linear structure; continuation gets there. Checked by an independent
    re-simulation (Radau) and the limit on a fine grid."""
    res = plan(PlanRequest(fj, FJ_START, FJ_GOAL, AUTO, ("k",), limit))
    assert res.success and res.trajectory is not None, res.message
    assert res.duration == pytest.approx(T, rel=1e-5)
    t = np.linspace(0.0, res.duration, 20001)
    assert np.abs(res.inputs(t)[:, 0]).max() <= limit * (1 + 1e-12)
    np.testing.assert_allclose(_resimulated_end(fj, res, fj.parameter_values()), FJ_GOAL, rtol=0, atol=1e-6)


def _fake(lp_ok):
    """An ``attempt(gamma, arcs)``: from the LP's structure it succeeds only at the limits in ``lp_ok``,
    from a neighbouring plan's arcs always (T = gamma^-1/2)."""
    calls = []

    def attempt(gamma, arcs):
        calls.append((gamma, arcs is not None))
        if arcs is not None or any(math.isclose(gamma, g) for g in lp_ok):
            T = gamma ** -0.5
            return mintime.MinTimeOutcome(True, "ok", T, (0.5 * T,), (-1, 1))
        return mintime.MinTimeOutcome(False, f"no at {gamma:g}")

    return attempt, calls


@pytest.mark.parametrize("lp_ok, ok, expected_calls", [
    ([8.0], True, [(8.0, False)]),                                              # no continuation
    ([4.0], True, [(8.0, False), (4.0, False), (8.0, True)]),                   # halved once, raised
    ([2.0], True, [(8.0, False), (4.0, False), (2.0, False), (4.0, True), (8.0, True)]),
    ([], False, [(8.0, False), (4.0, False), (2.0, False), (1.0, False), (0.5, False), (0.25, False),
                 (0.125, False)]),                                              # declined after 6 halvings
])
def test_continuation_in_the_limit(lp_ok, ok, expected_calls):
    attempt, calls = _fake(lp_ok)
    out = mintime.continued(attempt, 8.0)
    assert out.success == ok
    assert calls == expected_calls
    if ok:
        assert out.duration == pytest.approx(8.0 ** -0.5)
    else:
        assert "continuation in the limit found no start" in out.message


def test_nothing_to_move_is_the_shortest_zero_effort_plan(fj):
    res = plan(PlanRequest(fj, FJ_GOAL, FJ_GOAL, AUTO, ("k",), 2.5))
    assert res.success and res.duration == pytest.approx(1e-3) and res.cost == 0.0
    assert "start equals goal" in res.message
