"""The built-in mass-spring (paper section III): m q'' = -k (q + q^3) + u, written out by hand and compared at
random states, inputs and parameters."""
import numpy as np
import sympy as sp

from robust_planner.models import get_model


def test_the_dynamics_are_the_hardening_spring_by_hand():
    m = get_model("mass_spring")
    f = sp.lambdify((m.states, m.inputs, m.params), list(m.f))
    rng = np.random.default_rng(3)
    for _ in range(20):
        (q, v), (u,), (mass, k) = rng.normal(size=2), rng.normal(size=1), rng.uniform(0.2, 3.0, size=2)
        np.testing.assert_allclose(f([q, v], [u], [mass, k]), [v, (-k * (q + q**3) + u) / mass], rtol=1e-13)
    assert m.param_names == ("m", "k") and m.effort_inputs == ("u",)
