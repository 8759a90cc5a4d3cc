"""Starting a plan from a measurement: the state vector, the refusals, the forward prediction."""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from robust_planner.errors import PlanInputError
from robust_planner.analysis.measured import Measurement, StartRule, measured_start

P = {"J1": 1.0, "J2": 1.0, "k": 1.0}
J = ["motor", "link"]


def test_state_from_positions_and_velocities_in_any_order(fj):
    x = measured_start(fj, J, Measurement(["link", "motor"], [0.2, 0.1], [-0.5, 0.3], 0.01), P, StartRule(0.5))
    assert x == [0.1, 0.2, 0.3, -0.5]  # q1, q2, w1, w2


@pytest.mark.parametrize("names, pos, vel, age, match", [
    (J, [0.1, 0.1], [0.0, 0.0], 0.8, r"the latest /joint_states is 0.80 s old \(max_state_age 0.5 s\)"),
    (["motor"], [0.1], [0.0], 0.0, "lacks joint\\(s\\) link"),
    (J, [0.1, 0.1], [], 0.0, "incomplete: a plan needs the position and velocity of every joint"),
    (J, [0.1], [0.0, 0.0], 0.0, "incomplete"),
    (J, [0.1, math.nan], [0.0, 0.0], 0.0, "non-finite"),
    (J, [0.1, 0.1], [math.inf, 0.0], 0.0, "non-finite"),
    (J + ["motor"], [0.1, 0.1, 0.2], [0.0, 0.0, 0.0], 0.0, "names joint\\(s\\) motor more than once"),
])
def test_refusals(fj, names, pos, vel, age, match):
    with pytest.raises(PlanInputError, match=match):
        measured_start(fj, J, Measurement(names, pos, vel, age), P, StartRule(0.5))


def test_prediction_forward_matches_an_independent_integration(fj):
    x0 = [0.1, 0.05, 0.0, 0.2]
    got = measured_start(fj, J, Measurement(J, x0[:2], x0[2:], 0.0), P, StartRule(0.5, delay=0.7))

    def f(_t, x):  # the flexible joint written out by hand (oracle), no input: holding effort 0 here
        d = x[1] - x[0]
        tau = P["k"] * (d + d**3)
        return [x[2], x[3], tau / P["J1"], -tau / P["J2"]]

    ref = solve_ivp(f, (0, 0.7), x0, rtol=1e-11, atol=1e-13).y[:, -1]
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-9)
