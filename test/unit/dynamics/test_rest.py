"""Rest states: the holding input, the reason a state is not one, the goal of a move, coasting."""
import re

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from robust_planner.dynamics.rest import coast, holding_input, rest_goal, rest_violation
from robust_planner.models import get_model

P = {"J1": 1.0, "J2": 1.0, "k": 1.0}


def test_the_flexible_joint_rests_with_its_spring_relaxed(fj):
    u, r = holding_input(fj, [0.3, 0.3, 0.0, 0.0], P)
    np.testing.assert_allclose(u, [0.0], atol=1e-15)
    np.testing.assert_allclose(r, 0.0, atol=1e-15)
    assert rest_violation(fj, [0.3, 0.3, 0.0, 0.0], P) is None


@pytest.mark.parametrize("x, match", [
    ([0.0, 0.0, 0.1, 0.0], r"joint\(s\) motor not at rest"),
    ([0.0, 0.2, 0.0, 0.0], "would accelerate"),  # a loaded spring: no motor torque holds the link still
])
def test_a_state_that_is_not_at_rest_is_named(fj, x, match):
    why = rest_violation(fj, x, P)
    assert why is not None and re.search(match, why), why


def test_a_mass_spring_held_off_centre_needs_the_spring_force_within_the_limit():
    ms = get_model("mass_spring")
    p = ms.parameter_values()
    u, r = holding_input(ms, [0.5, 0.0], p)
    force = p["k"] * (0.5 + 0.5**3)  # the spring k (q + q^3)
    assert u[0] == pytest.approx(force, rel=1e-12) and np.allclose(r, 0.0)
    assert rest_violation(ms, [0.5, 0.0], p, effort_limit=0.1) == (
        f"holding it needs u = {force:.4g}, beyond the effort limit 0.1")
    assert rest_violation(ms, [0.5, 0.0], p, effort_limit=1.0) is None


def test_the_goal_of_a_move_is_a_rest_state(fj):
    np.testing.assert_array_equal(rest_goal(fj, [0.4], P), [0.4, 0.4, 0.0, 0.0])


def test_coasting_matches_an_independent_integration(fj):
    x0 = [0.1, 0.0, 0.0, 0.0]

    def f(_t, x):  # the flexible joint by hand, no input
        tau = P["k"] * ((x[1] - x[0]) + (x[1] - x[0]) ** 3)
        return [x[2], x[3], tau / P["J1"], -tau / P["J2"]]

    ref = solve_ivp(f, (0.0, 0.8), x0, rtol=1e-11, atol=1e-13).y[:, -1]
    np.testing.assert_allclose(coast(fj, x0, P, 0.8), ref, atol=1e-9)
    assert coast(fj, x0, P, 0.0).tolist() == x0


def _gravity_joint():
    """A user's model: a motor (B, torque u) driving a pendulum link (inertia I, mass m at distance l, hanging at
    th = 0) through a torsion spring k: B q'' = u - k (q - th), I th'' = k (q - th) - m g l sin th."""
    import sympy as sp
    from robust_planner.models.base import Joint, Model

    q, th, w, v, u = sp.symbols("q th w v u", real=True)
    B, Il, k, m, g, lc = sp.symbols("B I k m g l", positive=True)
    return Model(name="gravity_joint", states=(q, th, w, v), state_units=("rad", "rad", "rad/s", "rad/s"),
                 inputs=(u,), input_units=("N m",), params=(B, Il, k, m, g, lc), nominal=(0.5, 1.0, 20.0, 2.0, 9.81, 0.5),
                 param_units=("kg m^2", "kg m^2", "N m/rad", "kg", "m/s^2", "m"),
                 f=sp.Matrix([w, v, (u - k * (q - th)) / B, (k * (q - th) - m * g * lc * sp.sin(th)) / Il]),
                 joints=(Joint("motor", "q", "w", actuated=True), Joint("link", "th", "v")), effort_input="u",
                 energy=(B * w**2 + Il * v**2) / 2 + k * (q - th) ** 2 / 2 - m * g * lc * sp.cos(th) - u * q)


@pytest.mark.parametrize("q", [0.0, 0.3, -0.8, 1.2])
def test_under_gravity_the_goal_has_the_spring_deflected_as_the_closed_form_says(q):
    """k (q - th) = m g l sin th at rest, and the motor holds u = k (q - th): checked on the equation, not our code."""
    from robust_planner.dynamics.rest import rest_from_positions

    model = _gravity_joint()
    p = model.parameter_values()
    for x in (rest_goal(model, [q], p), np.array(rest_from_positions(model, [q], p))):
        th = x[1]
        assert x[0] == q and x[2] == x[3] == 0.0
        assert p["k"] * (q - th) == pytest.approx(p["m"] * p["g"] * p["l"] * np.sin(th), abs=1e-10)
        assert holding_input(model, x, p)[0][0] == pytest.approx(p["k"] * (q - th), abs=1e-9)
        assert (q == 0.0) == (th == 0.0) and abs(th) < abs(q) + 1e-15  # gravity pulls the link back towards 0


def test_motor_positions_of_the_wrong_count_are_refused():
    from robust_planner.dynamics.rest import rest_from_positions
    from robust_planner.errors import ModelError

    model = _gravity_joint()
    with pytest.raises(ModelError, match=r"has 2 joints"):
        rest_from_positions(model, [0.1, 0.2, 0.3], model.parameter_values())
