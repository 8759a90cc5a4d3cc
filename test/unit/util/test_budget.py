"""Time budgets (--timeout, --model-timeout) and progress bars: one line, the exit code, nothing written."""
import time
from pathlib import Path

import pytest

from robust_planner.util import budget
from robust_planner.cli import main
from robust_planner.errors import ModelError

ROOT = Path(__file__).resolve().parents[3]
FJ = str(ROOT / "config" / "flexible_joint.yaml")


@pytest.fixture
def sleepy(tmp_path):
    (tmp_path / "sleepy.py").write_text("import time\ntime.sleep(30)\n")
    (tmp_path / "sleepy.yaml").write_text("planner_node:\n  ros__parameters:\n    model: sleepy.py\n")
    return tmp_path / "sleepy.yaml"


def test_a_model_that_sleeps_at_import_is_stopped_in_one_line(sleepy, tmp_path, capsys):
    t0 = time.monotonic()
    rc = main(["plan", str(sleepy), "--model-timeout", "0.5", "--out", str(tmp_path / "p.json")])
    err = capsys.readouterr().err
    assert rc == 2 and time.monotonic() - t0 < 10
    assert err.count("\n") == 1 and "importing model file" in err and "took longer than 0.5 s (--model-timeout" in err
    assert not (tmp_path / "p.json").exists()


@pytest.mark.parametrize("argv", [
    ["plan", FJ, "--robust", "k", "--effort-limit", "2.5", "--duration", "auto", "--timeout", "0.05"],
    ["compare", FJ, "--param", "k", "--range", "0.7:1.3:5", "--robust", "k", "--timeout", "0.2"],
])
def test_timeout_ends_a_long_command_with_exit_1_and_writes_nothing(tmp_path, capsys, argv):
    out = tmp_path / ("cmp" if argv[0] == "compare" else "p.json")
    rc = main(argv + ["--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 1 and err.count("\n") == 1 and f"ran past its --timeout of {argv[-1]} s; nothing was written" in err
    assert not out.exists() and list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("flag, value", [("--timeout", "-1"), ("--timeout", "nan"), ("--model-timeout", "1e9")])
def test_bad_budgets_are_refused(tmp_path, capsys, flag, value):
    assert main(["plan", FJ, flag, value, "--out", str(tmp_path / "p.json")]) == 2
    assert f"{flag} must be in [0, 86400] s" in capsys.readouterr().err


def test_budgets_nest_and_the_inner_one_ends_first():
    with pytest.raises(ModelError, match="inner"):
        with budget.budget(5.0, lambda: TimeoutError("outer")):
            with budget.budget(0.05, lambda: ModelError("inner")):
                time.sleep(2)
    # the outer one is armed again after the inner ends; its error comes out at its own boundary, past any
    # `except Exception` of the work inside
    with pytest.raises(TimeoutError, match="outer"):
        with budget.budget(0.3, lambda: TimeoutError("outer")):
            with budget.budget(5.0, lambda: ModelError("inner")):
                pass
            try:
                time.sleep(2)
            except Exception:  # noqa: BLE001 - what broad handlers in the work would do
                pytest.fail("the budget's expiry was swallowed")


def test_no_progress_bar_when_stderr_is_not_a_terminal(tmp_path, capsys):
    plan = tmp_path / "p.json"
    assert main(["plan", FJ, "--out", str(plan)]) == 0
    capsys.readouterr()
    assert main(["evaluate", str(plan), "--param", "k", "--range", "0.7:1.3:3", "--out", str(tmp_path / "e.json")]) == 0
    assert capsys.readouterr().err == ""
