"""plan(request): closed-form oracles, the paper's cases, validation by re-simulation and failure paths
(the façade of methods/planning.py and the collocation method it picks)."""
from pathlib import Path

import numpy as np
import pytest

from conftest import FJ_GOAL, FJ_START
from robust_planner.methods.evaluation import residual
from robust_planner.models import get_model
from robust_planner.dynamics.pmp import derive
from robust_planner.dynamics.simulation import simulate_input
from robust_planner.methods.planning import PlanOptions, PlanRequest, Reason, Status, plan

HERE = Path(__file__).resolve().parents[2] / "models"


def _closed_form(q0, T):
    """Minimum-effort rest-to-rest move of q'' = -q + u from (q0, 0) to (0, 0).

    x = [q, v], e^{As} B = [sin s, cos s]^T, W(T) = int_0^T e^{As} B B^T e^{A^T s} ds,
    u(t) = B^T e^{A^T (T - t)} W^{-1} d with d = x_f - e^{AT} x0, J = d^T W^{-1} d / 2.
    """
    W = np.array([[T / 2 - np.sin(2 * T) / 4, np.sin(T) ** 2 / 2],
                  [np.sin(T) ** 2 / 2, T / 2 + np.sin(2 * T) / 4]])
    d = -np.array([q0 * np.cos(T), -q0 * np.sin(T)])
    nu = np.linalg.solve(W, d)

    def u(t):
        s = T - t
        return np.sin(s) * nu[0] + np.cos(s) * nu[1]

    return u, 0.5 * d @ nu


@pytest.mark.parametrize("q0, T", [(1.0, 2.0), (0.3, 5.0), (-2.0, 1.2)])
def test_linear_oscillator_matches_closed_form(q0, T):
    model = get_model(str(HERE / "linear_oscillator_model.py"))
    res = plan(PlanRequest(model, [q0, 0.0], [0.0, 0.0], T))
    assert res.success, res.message
    u_exact, J_exact = _closed_form(q0, T)
    t = np.linspace(0, T, 401)
    np.testing.assert_allclose(res.inputs(t)[:, 0], u_exact(t), rtol=1e-5, atol=1e-6 * abs(q0))
    assert res.cost == pytest.approx(J_exact, rel=1e-6)


@pytest.mark.slow
def test_paper_iii_robust_beats_nominal_everywhere(paper_iii):
    """Section III: lower peak residual at every k in [0.3, 1.7]; both reach the goal to 1e-6."""
    for res in paper_iii.values():
        assert res.success and res.goal_error < 1e-6
    nominal, robust = (paper_iii[k].profile() for k in ("nominal", "robust"))
    for k in np.linspace(0.3, 1.7, 15):
        if abs(k - 1.0) < 1e-9:
            continue
        rn, rr = residual(nominal, {"k": k}), residual(robust, {"k": k})
        assert rr.peak["mass"] < rn.peak["mass"], k


def test_paper_iv_constrained_plans_respect_the_limit(paper_iv):
    for name in ("nominal_constrained", "robust_constrained"):
        res = paper_iv[name]
        assert res.success, res.message
        u = res.inputs(np.linspace(0, res.duration, 200001))[:, 0]
        assert np.max(np.abs(u)) <= 2.5 + 1e-3
        assert np.max(np.abs(u)) > 2.5 - 1e-3  # the limit is active
    assert paper_iv["nominal"].peak_effort > 2.5
    assert paper_iv["robust"].peak_effort > 2.5


def test_paper_iv_residual_at_k_1_3(paper_iv):
    """Nominal constrained ~0.056 rad peak-to-peak (paper); robust constrained >= 3.4x less."""
    nom = residual(paper_iv["nominal_constrained"].profile(), {"k": 1.3})
    rob = residual(paper_iv["robust_constrained"].profile(), {"k": 1.3})
    assert nom.peak_to_peak["link"] == pytest.approx(0.056, rel=0.05)
    assert nom.peak_to_peak["link"] / rob.peak_to_peak["link"] >= 3.4


@pytest.mark.parametrize("name", ["nominal", "nominal_constrained", "robust", "robust_constrained"])
def test_every_plan_reaches_the_goal_on_the_nominal_model(paper_iv, name):
    res = paper_iv[name]
    assert res.success and res.goal_error < 1e-6 and res.max_bc_residual < 1e-9
    assert residual(res.profile(), None).end_error < 1e-6


def test_robust_plan_zeroes_its_sensitivities(paper_iv):
    res = paper_iv["robust_constrained"]
    S_end = res.sensitivities([res.duration])[0, :, 0]
    np.testing.assert_allclose(S_end, 0.0, atol=1e-8)


def test_start_equal_to_goal_is_the_trivial_plan(fj):
    res = plan(PlanRequest(fj, FJ_GOAL, FJ_GOAL, 2.0, ("k",), 2.5))
    assert res.success and res.cost == 0.0 and res.peak_effort == 0.0
    assert np.all(res.inputs(np.linspace(0, 2, 5)) == 0.0)


def test_effort_limit_too_small_fails_clearly(fj):
    res = plan(PlanRequest(fj, FJ_START, FJ_GOAL, 2.0, effort_limit=0.05))
    assert not res.success and res.status in (1, 2)
    assert "far above the effort limit 0.05" in res.message


def test_non_convergence_is_reported_not_raised(fj):
    res = plan(PlanRequest(fj, FJ_START, FJ_GOAL, 3.75, ("k",), 2.5, options=PlanOptions(max_nodes=60)))
    assert not res.success and res.status is Status.NOT_CONVERGED and res.reason is Reason.BVP_DIVERGED
    assert "did not converge" in res.message


def test_two_parameter_mass_spring_plan(ms):
    """Robust to k and m: S_k(tf) = 0 (m's conditions cannot be imposed: its warning says so), checked by
    re-simulating the plan's input on plants with k +- 0.1 %: the end state moves by O(dk^2) only."""
    res = plan(PlanRequest(ms, [1.0, 0.0], [0.0, 0.0], 2.0, ("k", "m")))
    assert res.success, res.message
    assert res.goal_error < 1e-6
    assert res.not_imposed == ("m",) and "robustness to m was not added" in res.warnings[0]
    np.testing.assert_allclose(res.sensitivities(np.array([2.0]))[0][:, 0], 0.0, atol=1e-9)
    F, nominal = derive(ms, (), False).F, ms.parameter_values()

    def end(k):
        p = np.array([k if n == "k" else nominal[n] for n in ms.param_names])
        return simulate_input(F, np.array([1.0, 0.0]), lambda t: res.inputs(np.array([t]))[0], p, (0.0, 2.0))[0]

    dk = 1e-3 * nominal["k"]
    assert np.max(np.abs(end(nominal["k"] + dk) - end(nominal["k"] - dk))) / (2 * dk) < 1e-4


def _two_input_mass(weights, two_axes=False):
    """A unit mass driven by two inputs at once (``x'' = u1 + u2``), or two masses each by its own input."""
    import sympy as sp

    from robust_planner.models.base import Joint, Model

    if two_axes:
        x, y, vx, vy, u1, u2 = sp.symbols("x y vx vy u1 u2", real=True)
        return Model(name="two_masses", states=(x, y, vx, vy), state_units=("m", "m", "m/s", "m/s"),
                     inputs=(u1, u2), input_units=("N", "N"), params=(), nominal=(), param_units=(),
                     f=sp.Matrix([vx, vy, u1, u2]), joints=(Joint("a", "x", "vx", True), Joint("b", "y", "vy", True)),
                     effort_input=("u1", "u2"), energy=(vx**2 + vy**2) / 2, input_weights=weights)
    x, v, u1, u2 = sp.symbols("x v u1 u2", real=True)
    return Model(name="two_input_mass", states=(x, v), state_units=("m", "m/s"), inputs=(u1, u2),
                 input_units=("N", "N"), params=(), nominal=(), param_units=(), f=sp.Matrix([v, u1 + u2]),
                 joints=(Joint("a", "x", "v", True),), effort_input="u1", energy=v**2 / 2, input_weights=weights)


@pytest.mark.parametrize("weights", [(), (1.0, 4.0), (9.0, 0.5)])
def test_weighted_inputs_share_the_effort_as_the_closed_form(weights):
    # min 1/2 int (r1 u1^2 + r2 u2^2) dt with u1 + u2 = a: u_i = a r_eff / r_i, r_eff = r1 r2 / (r1 + r2), and the
    # double integrator's a(t) = 6 d (1 - 2 t / T) / T^2: J = 6 d^2 r_eff / T^3 (d = 0.4 m, T = 1.5 s)
    r1, r2 = weights or (1.0, 1.0)
    model = _two_input_mass(weights)
    res = plan(PlanRequest(model, [0.0, 0.0], [0.4, 0.0], 1.5))
    assert res.success, res.message
    r_eff = r1 * r2 / (r1 + r2)
    assert res.cost == pytest.approx(6 * 0.4**2 * r_eff / 1.5**3, rel=1e-7)
    t = np.linspace(0.05, 1.45, 15)
    u = res.inputs(t)
    a = 6 * 0.4 * (1 - 2 * t / 1.5) / 1.5**2
    np.testing.assert_allclose(u[:, 0], a * r_eff / r1, rtol=1e-6, atol=1e-7)
    np.testing.assert_allclose(u[:, 1], a * r_eff / r2, rtol=1e-6, atol=1e-7)


def test_every_effort_input_meets_the_limit():
    # two masses moved 1 m and 0.2 m in 2 s under |u_i| <= 1.2: the long move saturates (its unconstrained peak
    # is 6 d / T^2 = 1.5), the short one does not (0.3); both arrive, the peak is the limit
    model = _two_input_mass((), two_axes=True)
    free = plan(PlanRequest(model, [0, 0, 0, 0], [1.0, 0.2, 0, 0], 2.0))
    res = plan(PlanRequest(model, [0, 0, 0, 0], [1.0, 0.2, 0, 0], 2.0, effort_limit=1.2))
    assert free.success and res.success, res.message
    u = res.inputs(np.linspace(0, 2.0, 2001))
    assert np.max(np.abs(u[:, 0])) == pytest.approx(1.2, rel=1e-3) and np.max(np.abs(u[:, 1])) < 0.31
    assert res.peak_effort == pytest.approx(1.2, rel=1e-3) and free.peak_effort == pytest.approx(1.5, rel=1e-4)
    assert res.goal_error < 1e-6 and res.cost > free.cost
