"""The command line's parser is light: building it (``--version``, ``--help``) imports none of the numerical
stack, which every command imports when it runs (issue 33: the first plan of a user's model is quick)."""
import subprocess
import sys

import pytest

HEAVY = ("numpy", "scipy", "sympy", "casadi", "matplotlib", "rclpy", "robust_planner.methods", "robust_planner.files.config")


@pytest.mark.parametrize("argv", [["--version"], ["--help"], ["plan", "--help"], ["library", "--help"]])
def test_the_parser_imports_no_numerical_code(argv):
    code = ("import sys, runpy\nsys.argv = ['robust-planner'] + %r\n"
            "try:\n    runpy.run_module('robust_planner.cli', run_name='__main__')\nexcept SystemExit:\n    pass\n"
            "print(sorted(m for m in %r if m in sys.modules))" % (argv, HEAVY))
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip().splitlines()[-1] == "[]", out.stdout[-500:]
