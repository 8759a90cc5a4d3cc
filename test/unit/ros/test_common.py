"""The nodes' shared pieces without DDS: a parameter set checked against its table, the folder a relative
model path is relative to."""
import re

import pytest
from rclpy.parameter import Parameter

from robust_planner.files.parameters import PLANNER, PLANT, RECORDER
from robust_planner.ros.common import fp_range, model_base_dir, refused

TABLES = {"planner": {p.name: p for p in PLANNER}, "plant": {p.name: p for p in PLANT},
          "recorder": {p.name: p for p in RECORDER}}


@pytest.mark.parametrize("table, name, value, match", [
    ("plant", "kp", -1.0, r"kp must be in \[0, 1e\+07\]"),
    ("plant", "mode", "velocity", "mode must be 'position' or 'torque', got 'velocity'"),
    ("planner", "queue_depth", -3, "queue_depth"),
    ("recorder", "max_bag_size", -1, "max_bag_size"),
])
def test_a_bad_value_is_refused_with_the_reason(table, name, value, match):
    reason = refused([Parameter(name, value=value)], TABLES[table])
    assert reason is not None and re.search(match, reason), reason


@pytest.mark.parametrize("table, name, value", [
    ("plant", "kp", 250.0), ("plant", "mode", "torque"), ("planner", "queue_depth", 4),
    ("planner", "not_in_the_table", "anything"),  # another layer's parameter: not this table's to judge
])
def test_a_good_set_is_accepted(table, name, value):
    assert refused([Parameter(name, value=value)], TABLES[table]) is None


def test_the_first_bad_value_of_a_set_is_named():
    reason = refused([Parameter("kp", value=10.0), Parameter("kd", value=-2.0), Parameter("kp", value=-5.0)],
                     TABLES["plant"])
    assert reason is not None and reason.startswith("kd")


def test_a_descriptor_range_is_closed():
    (r,) = fp_range(0.5, 2.0)
    assert (r.from_value, r.to_value, r.step) == (0.5, 2.0, 0.0)


def test_a_relative_model_path_is_relative_to_the_params_file_that_sets_it(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    a.mkdir(), b.mkdir()
    (a / "p.yaml").write_text("planner_node:\n  ros__parameters:\n    model: m.py\n")
    (b / "p.yaml").write_text("/**:\n  ros__parameters:\n    model: other.py\n")
    argv = ["planner_node", "--ros-args", "--params-file", str(a / "p.yaml"), "--params-file", str(b / "p.yaml")]
    assert model_base_dir("planner_node", "m.py", argv) == str(a)
    assert model_base_dir("planner_node", "other.py", argv) == str(b)
    assert model_base_dir("planner_node", "unset.py", argv) is None
    (b / "p.yaml").write_text(": not yaml [")  # a damaged file is passed over
    assert model_base_dir("planner_node", "other.py", argv) is None
