"""Model (models/base.py): the checks of a model's definition, its rest states, parameters and effort inputs."""
import numpy as np
import pytest
import sympy as sp
from robust_planner.errors import ModelError
from robust_planner.models import get_model
from robust_planner.models.base import A_REF, Joint, Model


def _model(**changes):
    x, v, u, k = sp.symbols("x v u k")
    base = dict(name="t", states=(x, v), state_units=("m", "m/s"), inputs=(u,), input_units=("N",),
                params=(k,), nominal=(1.0,), param_units=("N/m",), f=sp.Matrix([v, -k * x + u]),
                joints=(Joint("j", "x", "v", True),), effort_input="u", energy=v**2 / 2)
    base.update(changes)
    return base


@pytest.mark.parametrize(
    "changes, match",
    [
        (dict(f=sp.Matrix([sp.Symbol("v")])), "f must have shape"),
        (dict(nominal=(1.0, 2.0)), "nominal must have 1 entries"),
        (dict(effort_input="tau"), "effort_input 'tau' is not an input"),
        (dict(f=sp.Matrix([sp.Symbol("v"), sp.Symbol("u") ** 2])), "affine in the inputs"),
        (dict(f=sp.Matrix([sp.Symbol("v"), sp.Symbol("zz")])), "undeclared symbols"),
        (dict(joints=(Joint("j", "x", "nope", True),)), "unknown state 'nope'"),
        (dict(joints=(Joint("j", "x", "v", False),)), "at least one joint must be actuated"),
        (dict(effort_input=()), "must name one input or several distinct ones"),
        (dict(effort_input=("u", "u")), "must name one input or several distinct ones"),
        (dict(inputs=sp.symbols("u w"), input_units=("N", "N"), effort_input=("u", "w")),
         "2 effort inputs need as many actuated joints"),
        (dict(input_weights=(0.0,)), "input_weights must be 1 finite numbers > 0"),
        (dict(input_weights=(1.0, 2.0)), "input_weights must be 1 finite numbers > 0"),
        (dict(input_weights=(float("nan"),)), "input_weights must be 1"),
        (dict(rigid_effort=(A_REF, 2 * A_REF)), "one expression per effort input"),
    ],
)
def test_malformed_models_are_rejected(changes, match):
    with pytest.raises(ModelError, match=match):
        Model(**_model(**changes))


@pytest.mark.parametrize(
    "positions, expected, match",
    [
        ([0.1], [0.1, 0.1, 0.0, 0.0], None),
        ([0.1, 0.2], [0.1, 0.2, 0.0, 0.0], None),
        ([0.1, 0.2, 0.3], None, "has 2 joints"),
    ],
)
def test_rest_state(positions, expected, match):
    m = get_model("flexible_joint")
    if match:
        with pytest.raises(ModelError, match=match):
            m.rest_state(positions)
    else:
        assert m.rest_state(positions) == expected


def test_unknown_parameter():
    with pytest.raises(ModelError, match="has no parameter 'c'"):
        get_model("mass_spring").parameter_values({"c": 1.0})


def test_two_effort_inputs_drive_their_joints_in_order():
    x, y, vx, vy, ux, uy = sp.symbols("x y vx vy ux uy")
    m = Model(name="xy", states=(x, y, vx, vy), state_units=("m",) * 2 + ("m/s",) * 2, inputs=(ux, uy),
              input_units=("N", "N"), params=(), nominal=(), param_units=(), f=sp.Matrix([vx, vy, uy, ux]),
              joints=(Joint("a", "x", "vx", True), Joint("b", "y", "vy", True)), effort_input=("uy", "ux"),
              energy=(vx**2 + vy**2) / 2, input_weights=(1.0, 3.0))
    assert m.effort_indices == (1, 0) and m.effort_label == "uy, ux"
    assert [m.effort_of(j) for j in m.joints] == [1, 0]
    np.testing.assert_array_equal(m.joint_efforts([[2.0, 5.0]]), [[5.0, 2.0]])
    np.testing.assert_allclose(m.cost_density([[2.0, 1.0], [0.0, 2.0]]), [0.5 * (4 + 3), 0.5 * 12])
