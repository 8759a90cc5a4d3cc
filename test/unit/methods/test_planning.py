"""plan(request): closed-form oracles, the paper's cases, validation by re-simulation and failure paths
(the façade of methods/planning.py and the collocation method it picks)."""
import numpy as np
import pytest

from conftest import two_masses
from robust_planner.dynamics.pmp import derive
from robust_planner.dynamics.simulation import simulate_input
from robust_planner.methods.planning import PlanRequest, plan





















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


def _two_input_mass(weights):
    """A unit mass driven by two inputs at once (``x'' = u1 + u2``)."""
    import sympy as sp

    from robust_planner.models.base import Joint, Model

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
    model = two_masses()
    free = plan(PlanRequest(model, [0, 0, 0, 0], [1.0, 0.2, 0, 0], 2.0))
    res = plan(PlanRequest(model, [0, 0, 0, 0], [1.0, 0.2, 0, 0], 2.0, effort_limit=1.2))
    assert free.success and res.success, res.message
    u = res.inputs(np.linspace(0, 2.0, 2001))
    assert np.max(np.abs(u[:, 0])) == pytest.approx(1.2, rel=1e-3) and np.max(np.abs(u[:, 1])) < 0.31
    assert res.peak_effort == pytest.approx(1.2, rel=1e-3) and free.peak_effort == pytest.approx(1.5, rel=1e-4)
    assert res.goal_error < 1e-6 and res.cost > free.cost
