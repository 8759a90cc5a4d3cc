"""The drive: oracle is the model's own dynamics evaluated with the input the drive returns."""
import numpy as np
import pytest

from robust_planner.dynamics.drive import affine_parts, hold, position_input, velocity_rows
from robust_planner.models import get_model
from robust_planner.dynamics.pmp import derive
from robust_planner.dynamics.rest import holding_input, rest_violation


@pytest.mark.parametrize("model_name", ["flexible_joint", "mass_spring"])
def test_position_input_gives_the_asked_acceleration(model_name):
    model = get_model(model_name)
    p = np.array(model.nominal, dtype=float)
    F = derive(model, (), False).F
    rng = np.random.default_rng(1)
    for _ in range(5):
        x = rng.uniform(-0.5, 0.5, model.n)
        acc = rng.uniform(-3, 3, len(model.actuated_joints))
        u = position_input(model, x, acc, p)
        np.testing.assert_allclose(F(x, u, p)[velocity_rows(model)], acc, rtol=1e-12, atol=1e-12)


def test_affine_parts_are_the_dynamics():
    model = get_model("flexible_joint")
    p = np.array(model.nominal, dtype=float)
    x = np.array([0.1, -0.2, 0.3, 0.05])
    a, G = affine_parts(model, x, p)
    F = derive(model, (), False).F
    u = np.array([0.7])
    np.testing.assert_allclose(a + G @ u, F(x, u, p), rtol=1e-13, atol=1e-14)


def test_hold_keeps_a_rest_state_still_and_refuses_a_moving_one():
    model = get_model("flexible_joint")
    params = dict(zip(model.param_names, model.nominal))
    u, r = holding_input(model, [0.2, 0.2, 0.0, 0.0], params)
    np.testing.assert_allclose(r, 0.0, atol=1e-14)
    assert rest_violation(model, [0.2, 0.2, 0.0, 0.0], params) is None
    assert "link would accelerate" in rest_violation(model, [0.2, 0.0, 0.0, 0.0], params)
    assert "not at rest" in rest_violation(model, [0.2, 0.2, 0.1, 0.0], params)
    u, r = hold(np.array([np.nan, 0.0]), np.ones((2, 1)))
    assert np.isnan(u).all() and np.isnan(r).all()
