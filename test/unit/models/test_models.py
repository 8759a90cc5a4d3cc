"""Model registry and model definitions."""
from pathlib import Path

import numpy as np
import pytest
import sympy as sp

from robust_planner.errors import ModelError
from robust_planner.models import builtin_models, get_model
from robust_planner.models.base import A_REF, Joint, Model

HERE = Path(__file__).resolve().parents[2] / "models"


def test_builtin_models_are_listed():
    assert builtin_models() == ["flexible_joint", "flexible_joint_position", "mass_spring"]


@pytest.mark.parametrize(
    "name, n, effort, joints",
    [
        ("mass_spring", 2, "u", ["mass"]),
        ("flexible_joint", 4, "u", ["motor", "link"]),
        ("flexible_joint_position", 4, "a", ["motor", "link"]),
    ],
)
def test_builtin_model_metadata(name, n, effort, joints):
    m = get_model(name)
    assert m.n == n and m.effort_input == effort
    assert [j.name for j in m.joints] == joints
    assert m.actuated_joints[0].name == joints[0]


def test_flexible_joint_dynamics_match_eq_23():
    m = get_model("flexible_joint")
    q1, q2, w1, w2 = m.states
    u = m.inputs[0]
    J1, J2, k = m.params
    dq = q2 - q1
    expected = sp.Matrix([w1, w2, (k * dq + k * dq**3 + u) / J1, (-k * dq - k * dq**3) / J2])
    assert sp.simplify(m.f - expected) == sp.zeros(4, 1)


def test_user_model_file_loads_without_touching_the_solver():
    m = get_model(str(HERE / "linear_oscillator_model.py"))
    assert m.name == "linear_oscillator"


@pytest.mark.parametrize(
    "name, match",
    [
        ("no_such_model", "unknown model 'no_such_model'"),
        ("", "non-empty string"),
        ("/nonexistent/model.py", "does not exist"),
        ("json.decoder", "does not define MODEL"),
        ("not_a_pkg.mod", "cannot import model module"),
    ],
)
def test_bad_model_names(name, match):
    with pytest.raises(ModelError, match=match):
        get_model(name)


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
