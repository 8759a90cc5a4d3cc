"""The parameter table is the one source: docs, config validation and command-line typing follow it."""
import math
import re

import pytest

from robust_planner.files.config import from_parameters
from robust_planner.errors import ConfigError
from robust_planner.files.parameters import PLANNER, TABLES, check, check_value, node_table, parse_text
from robust_planner.files.resources import share_dir

NUMERIC = [p for p in PLANNER if p.type in ("double", "integer") and not p.node_only]


@pytest.mark.parametrize("node", sorted(TABLES))
def test_each_node_document_has_the_generated_table(node):
    doc = (share_dir() / "msg_docs" / f"{node}.md").read_text()
    assert node_table(node) in doc, \
        f"msg_docs/{node}.md differs from its table: run `python -m robust_planner.files.parameters --write msg_docs`"


@pytest.mark.parametrize("node", sorted(TABLES))
def test_every_documented_parameter_row_is_in_the_table(node):
    doc = (share_dir() / "msg_docs" / f"{node}.md").read_text()
    names = re.findall(r"^\| `([a-z_.<>]+)` \|", doc, flags=re.M)
    assert set(names) - {"model_parameters.<name>"} == {p.name for p in TABLES[node]}


@pytest.mark.parametrize("node, name, value, expected", [
    ("plant_node", "kp", 400, 400.0),  # an integer for a double: checked as a number
    ("plant_node", "kp", 2.5, 2.5),
    ("plant_node", "kp", -1.0, "kp must be in [0, 1e+07], got -1.0"),
    ("plant_node", "kp", "fast", "kp must be a number, got 'fast'"),
    ("plant_node", "kp", True, "kp must be a number, got True"),
    ("plant_node", "mode", "velocity", "mode must be 'position' or 'torque', got 'velocity'"),
    ("plant_node", "start_positions", [1, 0.5], [1.0, 0.5]),
    ("plant_node", "start_positions", [float("nan")], "start_positions must be finite"),
    ("plant_node", "start_positions", ["a"], "start_positions must be a list of numbers"),
    ("plant_node", "settle_time", 0.0, "settle_time must be in [0.01, 600] s"),
    ("recorder_node", "chunk_size", 512, "chunk_size must be in [1024, 6.71089e+07] B, got 512"),
    ("recorder_node", "chunk_size", 2048.5, "chunk_size must be a whole number"),
    ("recorder_node", "topics", ["/a", 3], "topics must be a list of names"),
    ("recorder_node", "max_bag_duration", 5, 5.0),
    ("planner_node", "solve_memory_limit", 600, 600),
    ("planner_node", "solve_memory_limit", 100, "solve_memory_limit must be in [512, 1048576] MiB, got 100"),
])
def test_each_table_checks_its_values(node, name, value, expected):
    spec = {p.name: p for p in TABLES[node]}[name]
    if isinstance(expected, str):
        with pytest.raises(ConfigError, match=re.escape(expected)):
            check_value(spec, value)
    else:
        got = check_value(spec, value)
        assert got == expected and type(got) is type(expected)


def test_the_recorder_table_default_chunk_is_the_writer_default():
    from robust_planner.bag.writer import DEFAULT_CHUNK

    assert {p.name: p for p in TABLES["recorder_node"]}["chunk_size"].default == DEFAULT_CHUNK


@pytest.mark.parametrize("p", NUMERIC, ids=[p.name for p in NUMERIC])
def test_config_validation_uses_the_table_ranges(p):
    """The bounds are accepted, a value just outside each is refused with the table's range in the message."""
    base = {"model": "flexible_joint", "duration": 2.0}
    for edge in (p.lo, p.hi):
        if edge is not None:
            from_parameters({**base, p.name: edge})
    for outside in ((p.lo - max(abs(p.lo), 1e-9) * 0.5) if p.lo is not None else None,
                    (p.hi * 1.5 + 1) if p.hi is not None else None, math.nan):
        if outside is None:
            continue
        with pytest.raises(ConfigError, match=re.escape(f"{p.name} must be")):
            from_parameters({**base, p.name: outside})


@pytest.mark.parametrize("name, value, match", [
    ("start_from", "later", "start_from must be 'measured' or 'parameter', got 'later'"),
    ("publish_effort", "yes", "publish_effort must be true or false"),
    ("queue_depth", 2.5, "queue_depth must be a whole number"),
    ("solve_timeout", 0.0, r"solve_timeout must be in \[0.1, 86400\] s, got 0.0"),
    ("effort_limit", "abc", "effort_limit must be a number"),
])
def test_check_refuses_with_the_expected_and_the_given(name, value, match):
    with pytest.raises(ConfigError, match=match):
        check(name, value)


@pytest.mark.parametrize("name, text, value", [
    ("smoothing_nu", "1e-9", 1e-9),  # a number, though YAML 1.1 reads it as text
    ("queue_depth", "8", 8),
    ("publish_effort", "True", True),
    ("duration", "3.5", "3.5"),  # number or string: the node parses it
    ("robust_parameters", "k@0.7,k@1.3", "k@0.7,k@1.3"),
    ("goal_positions", "[0.1, -0.2]", [0.1, -0.2]),
    ("model_parameters.k", "1.3", 1.3),
])
def test_command_line_values_are_typed_by_the_table(name, text, value):
    assert parse_text(name, text) == value


@pytest.mark.parametrize("name, text, match", [
    ("smoothing_nu", "tiny", "smoothing_nu expects a number"),
    ("queue_depth", "1.5", "queue_depth expects an integer"),
    ("publish_effort", "1", "publish_effort expects true or false"),
    ("goal_positions", "a,b", "goal_positions expects a list of numbers"),
])
def test_command_line_values_that_do_not_parse(name, text, match):
    with pytest.raises(ValueError, match=match):
        parse_text(name, text)


_RANGED = [(node, p) for node, table in TABLES.items() for p in table
           if p.type in ("double", "integer") and p.lo is not None and p.hi is not None]


@pytest.mark.parametrize("node, p", _RANGED, ids=[f"{n}.{p.name}" for n, p in _RANGED])
def test_every_documented_range_is_the_one_enforced(node, p):
    """The msg_docs tables print each range from the table; the same table refuses a value just outside it."""
    assert f"[{p.lo:g}, {p.hi:g}]" in node_table(node) or p.range_doc() in node_table(node)
    for inside in (p.lo, p.hi):
        check_value(p, int(inside) if p.type == "integer" else inside)
    step = max(abs(p.hi), abs(p.lo), 1.0) * 1e-6  # a relative step: 2**62 + 1 is 2**62 as a double
    if p.type == "integer":
        step = max(1, int(step))
    for outside in (p.lo - step, p.hi + step):
        with pytest.raises(ConfigError, match=f"{p.name} must be in"):
            check_value(p, int(outside) if p.type == "integer" else outside)
