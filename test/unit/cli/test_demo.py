"""`robust-planner demo`: bad input is one line and exit 2, before any node or DDS participant is made."""
import re

import pytest

from conftest import run_cli


@pytest.mark.parametrize("argv, match", [
    (["demo", "--true-k", "nan"], "--true-k must be finite and > 0"),
    (["demo", "--settle", "0"], r"--settle must be in \[0.01, 600\] s"),
    (["demo", "--bag", "/no/such/folder/bag"], "--bag /no/such/folder/bag: folder /no/such/folder does not exist"),
])
def test_bad_input_is_one_line_and_exit_2_before_any_node(capsys, argv, match):
    rc, out, err = run_cli(capsys, *argv)
    assert rc == 2 and out == "" and err.count("\n") == 1 and re.search(match, err), err
