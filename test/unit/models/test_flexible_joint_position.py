"""The flexible joint behind a position drive: the input is the motor's acceleration, the link obeys
J2 q2'' = -k (dq + dq^3), dq = q2 - q1; written out by hand and compared at random points."""
import numpy as np
import sympy as sp

from robust_planner.models import get_model


def test_the_motor_follows_its_acceleration_and_the_link_its_spring():
    m = get_model("flexible_joint_position")
    f = sp.lambdify((m.states, m.inputs, m.params), list(m.f))
    rng = np.random.default_rng(4)
    for _ in range(20):
        x, (a,), (J1, J2, k) = rng.normal(size=4), rng.normal(size=1), rng.uniform(0.2, 3.0, size=3)
        dq = x[1] - x[0]
        np.testing.assert_allclose(f(x, [a], [J1, J2, k]), [x[2], x[3], a, -k * (dq + dq**3) / J2], rtol=1e-13)
    assert m.effort_inputs == ("a",) and [j.name for j in m.actuated_joints] == ["motor"]
