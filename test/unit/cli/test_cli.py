"""The robust-planner console script: outputs, exit codes, one-line errors."""
import csv
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from robust_planner.cli import main

ROOT = Path(__file__).resolve().parents[3]
FJ = str(ROOT / "config" / "flexible_joint.yaml")
MS = str(ROOT / "config" / "mass_spring.yaml")


@pytest.fixture(scope="module")
def robust_plan(tmp_path_factory):
    d = tmp_path_factory.mktemp("cli")
    rc = main(["plan", FJ, "--robust", "k", "--duration", "3.75", "--effort-limit", "2.5",
               "--out", str(d / "plan.json"), "--csv", str(d / "plan.csv"), "--plot", str(d / "plan.png")])
    assert rc == 0
    return d


def test_plan_json_fields(robust_plan):
    data = json.loads((robust_plan / "plan.json").read_text())
    for key in ("model", "parameters", "robust_parameters", "duration", "effort_limit", "success", "message",
                "cost", "peak_effort", "solve_time_s", "goal_error", "t", "state_names", "states", "inputs"):
        assert key in data
    assert data["success"] and data["robust_parameters"] == ["k"] and data["effort_limit"] == 2.5
    states, t = np.array(data["states"]), np.array(data["t"])
    assert states.shape == (t.size, 4) and np.array(data["inputs"]).shape == (t.size, 1)
    assert data["goal_error"] < 1e-6
    assert np.max(np.abs(data["inputs"])) <= 2.5 + 1e-3


def test_csv_profile_is_sampled_at_the_period(robust_plan):
    rows = list(csv.reader((robust_plan / "plan.csv").open()))
    assert rows[0] == ["t", "motor_position", "motor_velocity", "motor_acceleration", "motor_effort"]
    t = np.array([float(r[0]) for r in rows[1:]])
    np.testing.assert_allclose(np.diff(t), 0.004, atol=1e-12)
    assert t[-1] == pytest.approx(3.752)  # 3.75 s snapped up to 938 periods
    last = [float(v) for v in rows[-1][1:]]
    assert last[:3] == [0.0, 0.0, 0.0]
    assert float(rows[1][1]) == pytest.approx(0.1)


def test_plot_written(robust_plan):
    assert (robust_plan / "plan.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize("mode", ["torque", "position"])
@pytest.mark.slow
def test_evaluate(robust_plan, mode):
    out = robust_plan / f"eval_{mode}.json"
    assert main(["evaluate", str(robust_plan / "plan.json"), "--param", "k", "--range", "0.7:1.3:3",
                 "--mode", mode, "--out", str(out), "--plot", str(robust_plan / "eval.png")]) == 0
    data = json.loads(out.read_text())
    assert data["values"] == [0.7, 1.0, 1.3]
    res = data["results"]
    assert set(res[0]["peak_to_peak"]) == {"motor", "link"}
    assert res[1]["residual_energy"] < 1e-12 < res[0]["residual_energy"]


def test_set_start_goal_override(tmp_path):
    out = tmp_path / "p.json"
    assert main(["plan", MS, "--set", "k=1.2", "--start", "0.5", "--goal", "0", "--out", str(out)]) == 0
    data = json.loads(out.read_text())
    assert data["parameters"]["k"] == 1.2 and data["start"] == [0.5, 0.0]


def test_start_equal_goal(tmp_path):
    out = tmp_path / "p.json"
    assert main(["plan", FJ, "--start", "0", "--goal", "0", "--out", str(out)]) == 0
    assert json.loads(out.read_text())["cost"] == 0.0


def test_infeasible_effort_limit_exit_1(tmp_path, capsys):
    out = tmp_path / "p.json"
    assert main(["plan", FJ, "--effort-limit", "0.05", "--out", str(out)]) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "plan failed" in err and "effort limit 0.05" in err
    assert json.loads(out.read_text())["success"] is False


@pytest.mark.parametrize(
    "args, match",
    [
        (["plan", "/nonexistent.yaml", "--out", "{d}/p.json"], "cannot read config file"),
        (["plan", "{bad}", "--out", "{d}/p.json"], "malformed YAML"),
        (["plan", FJ, "--set", "c=2", "--out", "{d}/p.json"], "has no parameter 'c'"),
        (["plan", FJ, "--set", "k=nan", "--out", "{d}/p.json"], "must be finite"),
        (["plan", FJ, "--set", "k", "--out", "{d}/p.json"], "NAME=VALUE"),
        (["plan", FJ, "--duration", "0", "--out", "{d}/p.json"], "must be finite and > 0"),
        (["plan", FJ, "--duration", "-3", "--out", "{d}/p.json"], "must be finite and > 0"),
        (["plan", FJ, "--duration", "auto", "--out", "{d}/p.json"], "needs an effort limit"),
        (["plan", FJ, "--start", "inf", "--out", "{d}/p.json"], "must be finite"),
        (["plan", FJ, "--goal", "0,0,0", "--out", "{d}/p.json"], "1 or 2 entries"),
        (["plan", FJ, "--robust", "zeta", "--out", "{d}/p.json"], "has no parameter 'zeta'"),
        (["plan", FJ, "--effort-limit", "-1", "--out", "{d}/p.json"], "must be > 0 or 'none'"),
        (["plan", FJ, "--out", "/nonexistent/dir/p.json"], "does not exist"),
        (["evaluate", "/nonexistent.json", "--param", "k", "--range", "0.7:1.3:3", "--out", "{d}/e.json"],
         "cannot read plan"),
        (["evaluate", "{bad}", "--param", "k", "--range", "0.7:1.3:3", "--out", "{d}/e.json"], "not a plan file"),
        (["plan", "{unknown_model}", "--out", "{d}/p.json"], "unknown model 'warp_drive'"),
    ],
)
def test_bad_input_one_line_error_exit_2(tmp_path, capsys, args, match):
    bad = tmp_path / "bad.yaml"
    bad.write_text("planner_node:\n  ros__parameters: {model: [\n")
    unk = tmp_path / "unknown.yaml"
    unk.write_text("planner_node:\n  ros__parameters: {model: warp_drive}\n")
    args = [a.format(d=tmp_path, bad=bad, unknown_model=unk) for a in args]
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("robust-planner: error:")
    assert match in err
    assert not (tmp_path / "p.json").exists() and not (tmp_path / "e.json").exists()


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
    from robust_planner.cli import main

    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 0
    assert expected in " ".join(capsys.readouterr().out.split())


def test_bare_command_prints_usage_and_subcommands_and_version(capsys):
    from robust_planner.cli import main

    assert main([]) == 0
    out = capsys.readouterr().out
    assert out.startswith("usage: robust-planner") and all(c in out for c in ("plan", "compare", "bag", "demo"))
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0 and capsys.readouterr().out.startswith("robust-planner ")
