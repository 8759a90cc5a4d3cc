"""The robust-planner console script: outputs, exit codes, one-line errors."""
import subprocess
import sys
from pathlib import Path

import pytest

from robust_planner.cli import main

ROOT = Path(__file__).resolve().parents[3]
FJ = str(ROOT / "config" / "flexible_joint.yaml")
MS = str(ROOT / "config" / "mass_spring.yaml")




















@pytest.mark.slow
def test_console_script_runs_as_a_process(tmp_path):
    """No traceback from the real entry point on bad input."""
    proc = subprocess.run([sys.executable, "-m", "robust_planner.cli", "plan", FJ, "--duration", "x",
                           "--out", str(tmp_path / "p.json")], capture_output=True, text=True)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert proc.stderr.count("\n") == 1


def _parsers(parser, name="robust-planner"):
    """(command, parser) for the root and every subcommand, nested ones included."""
    import argparse

    yield name, parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub_name, sub in action.choices.items():
                yield from _parsers(sub, f"{name} {sub_name}")


def test_every_option_has_help_text_with_its_default():
    import argparse

    from robust_planner.cli import _build_parser

    for name, parser in _parsers(_build_parser()):
        text = parser.format_help()
        for action in parser._actions:
            if isinstance(action, (argparse._HelpAction, argparse._VersionAction, argparse._SubParsersAction)) \
                    or action.help == argparse.SUPPRESS:
                continue
            assert action.help, f"{name}: {action.option_strings or action.dest} has no help text"
            if action.option_strings and action.default not in (None, False, []):
                assert "default" in (action.help.lower() + text.lower()), (name, action.option_strings)


@pytest.mark.parametrize("argv, expected", [
    (["bag", "info", "--help"], "checking every chunk's CRC"),
    (["bag", "recover", "--help"], "Write a repaired copy of a bag"),
    (["evaluate", "--help"], "(default: torque)"),
    (["replay", "--help"], "(default: 1.0)"),
])
def test_subcommand_help_describes_its_own_command(capsys, argv, expected):

    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 0
    assert expected in " ".join(capsys.readouterr().out.split())


def test_bare_command_prints_usage_and_subcommands_and_version(capsys):

    assert main([]) == 0
    out = capsys.readouterr().out
    assert out.startswith("usage: robust-planner") and all(c in out for c in ("plan", "compare", "bag", "demo"))
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0 and capsys.readouterr().out.startswith("robust-planner ")
