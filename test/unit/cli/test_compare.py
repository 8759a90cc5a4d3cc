"""`robust-planner compare`: the tables and plots it writes, one-line errors and nothing written."""
import json
import pytest
from robust_planner.analysis import compare as C
from robust_planner.cli import main


@pytest.mark.slow
def test_compare_cli_writes_tables_and_plots(tmp_path, capsys):
    out = tmp_path / "cmp"
    rc = main(["compare", "config/mass_spring.yaml", "--param", "k", "--range", "0.7:1.3:3", "--mode", "both",
               "--duration", "7", "--settle", "4", "--out", str(out)])
    assert rc == 0, capsys.readouterr().err
    data = json.loads((out / "compare.json").read_text())
    assert [(c["basis"], c["mode"]) for c in data["comparisons"]] == [("equal duration", "torque"),
                                                                       ("equal duration", "position")]
    torque = {m["name"]: m for m in data["comparisons"][0]["commands"]}
    assert set(torque) == {"nominal", "robust k", *C.SHAPERS}
    unfit = {n for n in torque if torque[n]["note"].startswith("does not fit")}
    assert unfit == {"2-hump EI", "3-hump EI"}  # 1.5 and 2 periods of the 1 rad/s mode: longer than 7 s
    assert all(torque[n]["duration"] == pytest.approx(7.0) for n in torque if n not in unfit)
    assert all(torque[n]["duration"] is None for n in unfit)  # NaN in the table, null in the JSON
    assert len(torque["ZVD"]["residual"]) == 3
    md = (out / "compare.md").read_text()
    assert "| ZVD | 7.000 |" in md and "## Findings" in md
    for f in ("residual_equal-duration_torque.png", "effort_equal-duration_position.png"):
        assert (out / f).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize("extra, match", [
    (["--range", "0.7:1.3"], "range must be LO:HI:N"),
    (["--range", "0:1.3:3"], "value of k must be finite and > 0"),
    (["--param", "c"], "has no parameter 'c'"),
    (["--duration", "-1"], "--duration must be > 0 or 'none'"),
    (["--duration", "none"], "needs a duration"),
    (["--settle", "0"], "--settle must be in \\(0, 10000\\] s"),
])
def test_compare_cli_errors_are_one_line(tmp_path, capsys, extra, match):
    args = ["compare", "config/mass_spring.yaml", "--param", "k", "--range", "0.7:1.3:3", "--out",
            str(tmp_path / "x")]
    rc = main(args + extra)
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and err.startswith("robust-planner: error:")
    assert __import__("re").search(match, err), err
    assert not (tmp_path / "x").exists()
