"""robust_planner.methods.limits: ros2_control's joint-limit fields, their checks, and the limited quantities."""
from pathlib import Path

import numpy as np
import pytest
import sympy as sp
from scipy.integrate import solve_ivp

from robust_planner.errors import ConfigError
from robust_planner.methods.limits import (limit_overrides, limit_use, parse_joint_limits,
    read_joint_limits_file, values)
from robust_planner.models import get_model
from robust_planner.models.base import Joint, Model

JOINTS = ["motor", "link"]


@pytest.fixture(scope="module")
def fj():
    return get_model("flexible_joint")


@pytest.mark.parametrize("mapping, match", [
    ({"elbow": {"has_velocity_limits": True, "max_velocity": 1.0}},
     r"joint_limits.elbow: unknown joint 'elbow' \(joints of model 'flexible_joint': motor, link; expressions: "
     r"deflection\)"),
    ({"motor": {"has_velocity_limits": True, "max_velocity": -0.5}},
     r"joint_limits.motor.max_velocity: must be > 0 \(a magnitude\), got -0.5"),
    ({"motor": {"has_velocity_limits": True}}, r"has_velocity_limits is true, so max_velocity must be given"),
    ({"motor": {"has_position_limits": True, "min_position": 1.0, "max_position": 0.5}},
     r"min_position must be below max_position, got \[1, 0.5\]"),
    ({"motor": {"max_speed": 1.0}}, r"unknown joint-limit field 'max_speed'"),
    ({"motor": {"has_velocity_limits": "yes", "max_velocity": 1.0}}, r"has_velocity_limits: expected true or false"),
    ({"motor": {"has_velocity_limits": True, "max_velocity": float("nan")}}, r"expected a finite number"),
    ({"motor": {"has_velocity_limits": True, "max_velocity": "fast"}}, r"max_velocity: expected a finite number, got 'fast'"),
    ({"motor": {"has_velocity_limits": True, "max_velocity": "inf"}}, r"expected a finite number, got 'inf'"),
    ({"motor": {"has_deceleration_limits": True, "max_deceleration": 1.0}}, r"has_deceleration_limits: refused"),
    ({"link": {"has_effort_limits": True, "max_effort": 2.0}}, r"'link' is not an actuated joint"),
    ({"motor": [1, 2]}, r"joint_limits.motor: expected a mapping"),
    ([1, 2], r"joint_limits: expected a mapping of joint names"),
])
def test_refusals_name_the_joint_and_the_field(fj, mapping, match):
    with pytest.raises(ConfigError, match=match):
        parse_joint_limits(fj, JOINTS, mapping)


@pytest.mark.parametrize("text, expected", [("1e-3", 1e-3), ("25e-1", 2.5), ("0.5", 0.5), ("2", 2.0), ("1.0e+1", 10.0)])
def test_a_limits_file_reads_numbers_as_rcl_reads_a_params_file(fj, tmp_path, text, expected):
    """YAML 1.1 (PyYAML) reads ``1e-3`` as a string; rcl, and this file, read a double."""
    path = tmp_path / "joint_limits.yaml"
    path.write_text(f"joint_limits:\n  motor:\n    has_velocity_limits: true\n    max_velocity: {text}\n")
    (lim,) = parse_joint_limits(fj, JOINTS, read_joint_limits_file(path)).limits
    assert lim.hi == pytest.approx(expected, rel=1e-15)


def test_a_flag_that_is_false_ignores_its_value_as_ros2_control_does(fj):
    jl = parse_joint_limits(fj, JOINTS, {"motor": {"has_velocity_limits": False, "max_velocity": -3.0,
                                                   "has_acceleration_limits": True, "max_acceleration": 2.0}})
    assert [lim.label for lim in jl.limits] == ["motor acceleration"]
    assert jl.max_effort is None and jl.effort_limit(1.5) == 1.5


def test_max_effort_tightens_the_effort_limit(fj):
    jl = parse_joint_limits(fj, JOINTS, {"motor": {"has_effort_limits": True, "max_effort": 2.0}})
    assert (jl.effort_limit(None), jl.effort_limit(2.5), jl.effort_limit(1.0)) == (2.0, 2.0, 1.0)
    assert jl.to_dict() == {"motor": {"has_effort_limits": True, "max_effort": 2.0}}


def test_expressions_are_the_model_derivatives(fj):
    """Oracle: the limited quantities along an independent simulation, against finite differences."""
    fields = {kind: {f"has_{kind}_limits": True, f"max_{kind}": 1.0} for kind in ("velocity", "acceleration", "jerk")}
    jl = parse_joint_limits(fj, JOINTS, {"link": {**fields["velocity"], **fields["acceleration"], **fields["jerk"]},
                                         "deflection": {"has_position_limits": True, "min_position": -1,
                                                        "max_position": 1}})
    p = np.array([1.0, 1.3, 0.8])
    f = sp.lambdify((fj.states, fj.inputs, fj.params), list(fj.f))
    u = lambda t: np.array([np.sin(3 * t)])  # noqa: E731
    sol = solve_ivp(lambda t, x: f(x, u(t), p), (0, 2), [0.1, 0.0, 0.0, 0.0], method="DOP853", rtol=1e-12,
                    atol=1e-12, dense_output=True)
    t = np.linspace(0.5, 1.5, 201)
    x = sol.sol(t).T
    uu = np.array([u(ti) for ti in t])
    du = np.array([[3 * np.cos(3 * ti)] for ti in t])
    got = {lim.label: values(fj, lim, x, uu, du, p) for lim in jl.limits}
    dt = t[1] - t[0]
    np.testing.assert_allclose(got["deflection position"], x[:, 1] - x[:, 0], atol=1e-14)
    np.testing.assert_allclose(got["link velocity"], x[:, 3], atol=1e-14)
    np.testing.assert_allclose(got["link acceleration"][1:-1], np.gradient(x[:, 3], dt)[1:-1], rtol=1e-3, atol=1e-6)
    np.testing.assert_allclose(got["link jerk"][2:-2], np.gradient(got["link acceleration"], dt)[2:-2], rtol=1e-3,
                               atol=1e-5)


def test_peak_use_is_a_fraction_of_the_limit(fj):
    jl = parse_joint_limits(fj, JOINTS, {"motor": {"has_velocity_limits": True, "max_velocity": 0.5},
                                         "deflection": {"has_position_limits": True, "min_position": -0.2,
                                                        "max_position": 0.1}})
    x = np.array([[0.0, 0.05, 0.25, 0.0], [0.0, -0.1, -0.4, 0.0]])
    use = limit_use(fj, jl, x, np.array([[1.0], [-2.0]]), np.zeros((2, 1)), np.ones(3), effort_limit=2.5)
    assert [(u.label, u.peak, u.use) for u in use] == [("motor velocity", -0.4, pytest.approx(0.8)),
                                                       ("deflection position", -0.1, pytest.approx(0.5)),
                                                       ("u effort", 2.0, pytest.approx(0.8))]


@pytest.mark.parametrize("text", [
    "joint_limits:\n  motor: {has_velocity_limits: true, max_velocity: 0.5}\n",
    "robot_description_planning:\n  joint_limits:\n    motor: {has_velocity_limits: true, max_velocity: 0.5}\n",
    "/**:\n  ros__parameters:\n    joint_limits:\n      motor: {has_velocity_limits: true, max_velocity: 0.5}\n",
    "controller:\n  ros__parameters:\n    joint_limits.motor.has_velocity_limits: true\n"
    "    joint_limits.motor.max_velocity: 0.5\n",
])
def test_joint_limits_files_in_the_layouts_ros_users_write(tmp_path, text):
    path = tmp_path / "joint_limits.yaml"
    path.write_text(text)
    assert read_joint_limits_file(path) == {"motor": {"has_velocity_limits": True, "max_velocity": 0.5}}


@pytest.mark.parametrize("text, match", [
    ("robot: {}\n", r"no joint_limits mapping"),
    ("joint_limits: [\n", r"malformed YAML at line 2"),
])
def test_bad_joint_limits_files_name_the_path(tmp_path, text, match):
    path = tmp_path / "limits.yaml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=match) as err:
        read_joint_limits_file(path)
    assert str(path) in str(err.value)


def test_a_missing_or_special_file_is_refused(tmp_path):
    with pytest.raises(ConfigError, match="joint limits file"):
        read_joint_limits_file(tmp_path / "none.yaml")
    with pytest.raises(ConfigError, match="joint limits file"):
        read_joint_limits_file(tmp_path)


@pytest.mark.parametrize("field, texts, expected, match", [
    ("max_velocity", ["motor=0.4"], {"motor": {"has_velocity_limits": True, "max_velocity": 0.4}}, None),
    ("position", ["deflection=-0.12:0.12"],
     {"deflection": {"has_position_limits": True, "min_position": -0.12, "max_position": 0.12}}, None),
    ("max_velocity", ["motor"], None, r"--x: expected NAME=VALUE, got 'motor'"),
    ("max_velocity", ["motor=fast"], None, r"--x: expected a number, got 'fast'"),
    ("position", ["deflection=0.1"], None, r"expected NAME=LO:HI"),
])
def test_command_line_overrides(field, texts, expected, match):
    if match:
        with pytest.raises(ConfigError, match=match):
            limit_overrides({}, field, texts, "--x")
    else:
        assert limit_overrides({}, field, texts, "--x") == expected


def test_a_model_declares_its_limit_expressions_with_checked_names():
    q, v, u, m = sp.symbols("q v u m")
    common = dict(name="m1", states=(q, v), state_units=("m", "m/s"), inputs=(u,), input_units=("N",), params=(m,),
                  nominal=(1.0,), param_units=("kg",), f=sp.Matrix([v, u / m]), joints=(Joint("j", "q", "v", True),),
                  effort_input="u", energy=m * v**2 / 2)
    with pytest.raises(Exception, match="limit expression name 'q' must be an identifier that is not a state"):
        Model(**common, limit_expressions={"q": 2 * q})
    with pytest.raises(Exception, match="may use states and parameters only"):
        Model(**common, limit_expressions={"push": u})
    assert Model(**common, limit_expressions={"twice": 2 * q}).limit_expressions == {"twice": 2 * q}


@pytest.mark.parametrize("joint, limit, move, expected", [
    ("cart_x", 0.5, (1.0, 0.5), 2.0),     # 1 m at 0.5 m/s
    ("cart_y", 0.3, (1.0, 0.5), 0.5 / 0.3),
    ("cart_y", 0.3, (1.0, 0.0), 0.0),     # the cart that does not move needs no time
])
def test_a_speed_limit_bounds_the_duration_from_below(joint, limit, move, expected):
    from robust_planner.models import get_model

    model = get_model(str(Path(__file__).resolve().parents[3] / "examples" / "xy_crane.py"))
    names = [j.name for j in model.joints]
    lims = parse_joint_limits(model, names, {joint: {"has_velocity_limits": True, "max_velocity": limit}}, "x")
    (lim,) = lims.limits
    x0, xf = model.rest_state([0, 0, 0, 0]), model.rest_state([*move, 0, 0])
    assert lim.shortest_move(model, np.array(x0), np.array(xf), model.parameter_values()) == pytest.approx(expected)


def _xy_crane():
    from robust_planner.models import get_model

    return get_model(str(Path(__file__).resolve().parents[3] / "examples" / "xy_crane.py"))


@pytest.mark.parametrize("given, other, expected", [
    ({"cart_x": 4.0, "cart_y": 2.5}, None, (4.0, 2.5)),   # each cart's input its own bound (Fx, Fy)
    ({"cart_y": 2.5, "cart_x": 4.0}, None, (4.0, 2.5)),   # in the model's input order, not the file's
    ({"cart_x": 4.0, "cart_y": 2.5}, 3.0, (3.0, 2.5)),    # a request-wide limit tightens each
    ({"cart_x": 4.0, "cart_y": 2.5}, 2.0, 2.0),           # equal bounds: one number
    ({"cart_x": 2.5, "cart_y": 2.5}, None, 2.5),
    ({"cart_x": 4.0}, 3.0, 3.0),                          # cart_y from the request-wide limit: equal again
    ({"cart_x": 4.0}, 5.0, (4.0, 5.0)),
])
def test_each_carts_max_effort_bounds_its_own_input(given, other, expected):
    model = _xy_crane()
    names = [j.name for j in model.joints]
    lims = parse_joint_limits(model, names, {j: {"has_effort_limits": True, "max_effort": v}
                                             for j, v in given.items()}, "x")
    assert lims.max_effort == min(given.values())
    assert lims.effort_limit(other) == expected
    assert lims.to_dict() == {j: {"has_effort_limits": True, "max_effort": v} for j, v in given.items()}


def test_a_max_effort_on_some_carts_only_is_refused_without_a_limit_for_the_others():
    model = _xy_crane()
    lims = parse_joint_limits(model, [j.name for j in model.joints],
                              {"cart_x": {"has_effort_limits": True, "max_effort": 4.0}}, "x")
    with pytest.raises(ConfigError, match=r"max_effort bounds cart_x but no limit bounds the effort input\(s\) Fy"):
        lims.effort_limit(None)
