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
