"""`robust-planner replay`: bad input is one line and exit 2, before any node or DDS participant is made."""
import re

import pytest

from conftest import run_cli


@pytest.mark.parametrize("argv, match", [
    (["replay", "BAG", "--rate", "0"], r"--rate must be in \[0.001, 1000\], got 0.0"),
    (["replay", "BAG", "--wait-timeout", "inf"], r"--wait-timeout must be in \[0, 3600\]"),
])
def test_bad_input_is_one_line_and_exit_2_before_any_node(capsys, argv, match):
    rc, out, err = run_cli(capsys, *argv)
    assert rc == 2 and out == "" and err.count("\n") == 1 and re.search(match, err), err
