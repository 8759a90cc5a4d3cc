"""`robust-planner call plan`: bad input is one line and exit 2, before any node or DDS participant is made."""
import re

import pytest

from conftest import run_cli


@pytest.mark.parametrize("argv, match", [
    (["call", "plan", "--set", "duration"], "--set expects NAME=VALUE, got 'duration'"),
    (["call", "plan", "--set", "no_such=1"], "--set 'no_such': not a planner_node parameter"),
    (["call", "plan", "--set", "queue_depth=many"], "--set queue_depth"),
    (["call", "plan", "--timeout", "-1"], r"--timeout must be in \(0, 3600\] s, got -1.0"),
])
def test_bad_input_is_one_line_and_exit_2_before_any_node(capsys, argv, match):
    rc, out, err = run_cli(capsys, *argv)
    assert rc == 2 and out == "" and err.count("\n") == 1 and re.search(match, err), err
