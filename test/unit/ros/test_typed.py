"""A typed request's own configuration (robust_planner.ros.typed.request_config): the table of what a request
sets, what it keeps, and the one-line refusals; no DDS."""
import math

import pytest

from robust_planner.errors import PlanInputError
from robust_planner.files.config import load_config
from robust_planner.files.resources import config_file
from robust_planner.ros.typed import request_config

NAN = math.nan


@pytest.fixture(scope="module")
def cfg():
    return load_config(config_file("flexible_joint.yaml"))  # joints motor, link; start 0.1, goal 0


def _req(cfg, goal=((), ()), start=((), ()), duration=NAN, robust="", effort=NAN):
    return request_config(cfg, goal, start, duration, robust, effort)


def test_an_empty_request_is_the_node_configuration(cfg):
    new, measured = _req(cfg)
    assert new == cfg and measured == (cfg.start_from == "measured")


@pytest.mark.parametrize("kwargs, field, expected", [
    ({"goal": (["link", "motor"], [0.3, 0.3])}, "goal_positions", (0.3, 0.3)),
    ({"goal": (["motor", "link"], [0.2, 0.2])}, "goal_positions", (0.2, 0.2)),
    ({"duration": 0.0, "effort": 2.5}, "duration", None),  # auto
    ({"duration": 2.5}, "duration", 2.5),
    ({"robust": "k"}, "robust_terms", ("k",)),
    ({"robust": "none"}, "robust_terms", ()),
    ({"effort": 2.5}, "effort_limit", 2.5),
    ({"effort": 0.0}, "effort_limit", None),
])
def test_what_a_request_sets(cfg, kwargs, field, expected):
    new, _ = _req(cfg, **kwargs)
    assert getattr(new, field) == expected
    assert cfg.robust_terms == () and cfg.duration == 2.0  # the node's configuration is untouched


def test_a_start_plans_from_it_and_not_from_the_measurement(cfg):
    new, measured = _req(cfg, start=(["motor", "link"], [0.05, 0.05]))
    assert new.start_positions == (0.05, 0.05) and new.start_from == "parameter" and not measured


@pytest.mark.parametrize("kwargs, match", [
    ({"goal": (["elbow"], [0.1])}, r"goal: unknown joint\(s\) 'elbow' \(joints: motor, link\)"),
    ({"goal": (["link"], [0.1, 0.2])}, "goal: 1 names and 2 positions"),
    ({"goal": (["link", "link"], [0.1, 0.2])}, r"goal: joint\(s\) link named more than once"),
    ({"goal": (["link"], [NAN])}, "goal: position of link must be finite"),
    ({"goal": (["link"], [1e300])}, "goal: position of link must be finite and within"),
    ({"start": (["motor"], [math.inf])}, "start: position of motor must be finite"),
    ({"duration": -1.0}, r"duration must be >= 0 s"),
    ({"duration": 0.0}, r"duration 0 \(the shortest under the limits\) needs an effort limit > 0"),
    ({"duration": math.inf}, r"duration must be >= 0 s"),
    ({"effort": -2.0}, r"effort_limit must be >= 0"),
    ({"effort": math.inf}, r"effort_limit must be >= 0"),
    ({"robust": "x" * 2000}, "robust_parameters must be at most 1000 characters"),
    ({"robust": "stiffness"}, "stiffness"),  # not a parameter of the model: the config's own message
    # the link alone moved, the motor kept at the node's goal 0: a deflected spring, not a rest state
    ({"goal": (["link"], [0.3])}, "goal_positions motor = 0 rad, link = 0.3 rad is not a rest state"),
])
def test_bad_requests_are_refused_in_one_line(cfg, kwargs, match):
    with pytest.raises(PlanInputError, match=match) as info:
        _req(cfg, **kwargs)
    assert "\n" not in str(info.value)


@pytest.fixture(scope="module")
def arm():
    """The vertical two-link arm: its config gives the motors' positions only (the links rest under gravity)."""
    from pathlib import Path

    return load_config(Path(__file__).resolve().parents[2] / "models" / "two_link_vertical.yaml")


@pytest.mark.parametrize("goal, positions", [
    ((["motor2"], [0.1]), (0.5, 0.1)),  # the motors' form kept: the links rest where gravity puts them
    ((["motor1", "motor2"], [0.2, -0.2]), (0.2, -0.2)),
])
def test_a_request_for_the_motors_of_an_arm_under_gravity_puts_the_links_at_rest(arm, goal, positions):
    new, _ = _req(arm, goal=goal)
    assert new.goal_positions == positions
    state = new.goal_state
    assert abs(state[2] - positions[0]) > 1e-3  # link1 deflected below motor1, derived, not the configured link
    from robust_planner.dynamics.rest import rest_violation

    assert rest_violation(new.model, state, new.parameters) is None


def test_a_request_that_names_a_link_of_an_arm_under_gravity_is_refused_unless_it_rests(arm):
    with pytest.raises(PlanInputError, match="is not a rest state"):
        _req(arm, goal=(["link1"], [0.2]))  # every joint given: the configured motors, a link that gravity moves
