"""The parameter table is the one source: docs, config validation and command-line typing follow it."""
import math
import re

import pytest

from robust_planner.config import from_parameters
from robust_planner.errors import ConfigError
from robust_planner.parameters import MODEL_PARAMETERS_ROW, PLANNER, PLANNER_BY_NAME, check, markdown_table, parse_text
from robust_planner.resources import share_dir

NUMERIC = [p for p in PLANNER if p.type in ("double", "integer") and not p.node_only]


def test_the_planner_node_document_has_the_generated_table():
    doc = (share_dir() / "msg_docs" / "planner_node.md").read_text()
    assert markdown_table((MODEL_PARAMETERS_ROW,)) in doc, \
        "msg_docs/planner_node.md differs from the table: paste `python -m robust_planner.parameters` into it"


def test_every_documented_parameter_row_is_in_the_table():
    doc = (share_dir() / "msg_docs" / "planner_node.md").read_text()
    names = re.findall(r"^\| `([a-z_.<>]+)` \|", doc, flags=re.M)
    assert set(names) - {"model_parameters.<name>"} == set(PLANNER_BY_NAME)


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
