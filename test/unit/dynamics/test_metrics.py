"""The residual metric: oracle is the flexible joint's energy written out from its documentation."""
import numpy as np

from robust_planner.dynamics.metrics import energy_function, peak_to_peak, residual_energy
from robust_planner.models import get_model


def test_residual_energy_is_the_documented_energy_above_the_goal():
    model = get_model("flexible_joint")
    params = {"J1": 1.5, "J2": 0.8, "k": 1.3}
    rng = np.random.default_rng(2)
    x = rng.uniform(-0.3, 0.3, size=(4, 9))  # q1, q2, w1, w2 at 9 instants
    goal = [0.1, 0.1, 0.0, 0.0]
    dq = x[0] - x[1]
    want = (1.5 * x[2] ** 2 + 0.8 * x[3] ** 2) / 2 + 1.3 * (dq**2 / 2 + dq**4 / 4)  # E(goal) = 0 (dq = 0)
    np.testing.assert_allclose(residual_energy(model, x, goal, params), want, rtol=1e-12, atol=1e-15)
    assert residual_energy(model, np.array(goal), goal, params) == 0.0


def test_energy_function_is_cached_per_model_and_p2p_by_joint():
    model = get_model("flexible_joint")
    assert energy_function(model) is energy_function(model)
    x = np.array([[0.0, 0.2, -0.1], [1.0, 1.5, 0.5], [0, 0, 0], [0, 0, 0]], dtype=float)
    assert peak_to_peak(model, x) == {"motor": 0.30000000000000004, "link": 1.0}
