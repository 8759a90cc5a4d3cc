"""Config files: the ros__parameters YAML shared with the ROS nodes."""
from pathlib import Path

import pytest

from robust_planner.files.config import from_parameters, load_config, parse_duration
from robust_planner.errors import ConfigError

ROOT = Path(__file__).resolve().parents[3]


@pytest.mark.parametrize("name, model, joints", [("flexible_joint.yaml", "flexible_joint", 2),
                                                 ("mass_spring.yaml", "mass_spring", 1)])
def test_shipped_configs_load(name, model, joints):
    cfg = load_config(ROOT / "config" / name)
    assert cfg.model.name == model and len(cfg.joint_names) == joints
    assert cfg.duration == 2.0 and cfg.robust_terms == () and cfg.effort_limit is None


def test_flexible_joint_config_start_state():
    cfg = load_config(ROOT / "config" / "flexible_joint.yaml")
    assert cfg.start_state == [0.1, 0.1, 0.0, 0.0] and cfg.goal_state == [0.0] * 4


def test_dotted_ros_parameter_names_are_accepted():
    cfg = from_parameters({"model": "flexible_joint", "model_parameters.k": 1.3, "duration": 3.0})
    assert cfg.parameters["k"] == 1.3


BASE = {"model": "flexible_joint", "duration": "2.0"}


@pytest.mark.parametrize(
    "changes, match",
    [
        ({"model": "nope"}, "unknown model 'nope'"),
        ({"model_parameters": {"c": 1.0}}, "has no parameter 'c'"),
        ({"model_parameters": {"k": float("nan")}}, "must be finite"),
        ({"model_parameters": {"k": -1.0}}, "k must be finite and > 0"),
        ({"duration": 0}, "finite and > 0"),
        ({"duration": "soon"}, "number of seconds or 'auto'"),
        ({"robust_parameters": "k,k"}, "repeat"),
        ({"robust_parameters": "zeta"}, "has no parameter 'zeta'"),
        ({"robust_parameters": "k^3"}, r"must be NAME, NAME\^2, NAME@VALUE, NAME=LO:HI or exact"),
        ({"robust_parameters": "k@0"}, "finite and > 0"),
        ({"effort_limit": -2.0}, r"effort_limit must be in \[0, 1e\+09\]"),
        ({"smoothing_nu": 0.0}, r"smoothing_nu must be in \[1e-12, 1\]"),
        ({"sample_period": 0.0}, r"sample_period must be in \[1e-05, 1\] s"),
        ({"start_positions": [0.1, 0.2, 0.3]}, "1 or 2 entries"),
        ({"start_positions": ["x"]}, r"start_positions\[0\] must be a number"),
        ({"joint_names": ["a"]}, "2 distinct names"),
        ({"publish_effort": "yes"}, "true or false"),
        ({"colour": "red"}, "unknown key"),
    ],
)
def test_bad_parameters(changes, match):  # noqa: D103
    with pytest.raises(ConfigError, match=match):
        from_parameters({**BASE, **changes}, "cfg.yaml")


@pytest.mark.parametrize(
    "text, match",
    [
        ("planner_node:\n  ros__parameters:\n    model: [unclosed\n", r"malformed YAML at line \d+"),
        ("- just\n- a list\n", "expected a mapping"),
        ("other:\n  x: 1\n", "no ros__parameters section"),
    ],
)
def test_bad_files_name_the_path(tmp_path, text, match):
    f = tmp_path / "bad.yaml"
    f.write_text(text)
    with pytest.raises(ConfigError, match=match) as info:
        load_config(f)
    assert str(f) in str(info.value)


def test_missing_file(tmp_path):
    with pytest.raises(ConfigError, match="cannot read config file"):
        load_config(tmp_path / "missing.yaml")


@pytest.mark.parametrize("value, expected", [("auto", None), ("AUTO", None), (3, 3.0), ("1.5", 1.5)])
def test_parse_duration(value, expected):
    assert parse_duration(value) == expected


@pytest.mark.parametrize("terms, expected", [
    ("k^2", ("k^2",)),
    ("k@0.7, k@1.3", ("k@0.7", "k@1.3")),
    ("k,J2", ("k", "J2")),
])
def test_robustness_terms_accepted(terms, expected):
    cfg = from_parameters({**BASE, "robust_parameters": terms}, "cfg.yaml")
    assert cfg.robust_terms == expected
    with pytest.warns(DeprecationWarning, match="use robust_terms"):
        assert cfg.robust_parameters == expected  # the deprecated alias
