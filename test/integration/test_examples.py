"""The shipped examples (examples/: a damped belt drive with a damping-ratio parameter, a double-pendulum crane)
through the CLI: compare with damped shapers over a damping-ratio range, spec mode over it, two modes shaped."""
import json
from pathlib import Path

import pytest

from conftest import run_cli as _run

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
BELT = EXAMPLES / "belt_drive.yaml"
CRANE = EXAMPLES / "double_pendulum_crane.yaml"


def test_compare_over_the_belts_damping_ratio(capsys, tmp_path):
    rc, out, err = _run(capsys, "compare", BELT, "--param", "zeta", "--range", "0.075:0.15:4", "--duration", "1.8",
                        "--effort-limit", "none", "--out", tmp_path / "cmp")
    assert rc == 0, err
    (comp,) = json.loads((tmp_path / "cmp" / "compare.json").read_text())["comparisons"]
    assert comp["modes"] == ["10.3280 rad/s, zeta 0.1"]  # sqrt(k / mu), mu = 0.375 kg; zeta as declared
    rows = {c["name"]: c for c in comp["commands"]}
    assert list(rows) == ["nominal", "robust k", "ZV", "ZVD", "MZV", "EI", "2-hump EI", "3-hump EI", "SI"]
    assert "zeta 0.075-0.15" in rows["SI"]["note"]
    for name in ("ZV", "ZVD", "MZV"):  # designed for the damped mode: nothing left on the nominal belt
        at = {round(r["value"], 9): r["residual_energy"] for r in rows[name]["residual"]}
        assert rows[name]["duration"] == pytest.approx(1.8) and at[0.1] < 1e-12, (name, at)


def test_spec_mode_over_a_damping_ratio_range_is_met_when_re_simulated(capsys, tmp_path):
    rc, out, err = _run(capsys, "plan", BELT, "--spec-param", "zeta", "--spec-range", "0.075:0.15",
                        "--spec-max-energy", "1e-6", "--duration", "auto", "--effort-limit", "4",
                        "--out", tmp_path / "spec.json")
    assert rc == 0, err
    plan = json.loads((tmp_path / "spec.json").read_text())
    assert plan["success"] and plan["duration"] < 1.8
    rc, out, err = _run(capsys, "evaluate", tmp_path / "spec.json", "--model", EXAMPLES / "belt_drive.py",
                        "--param", "zeta", "--range", "0.075:0.15:16", "--out", tmp_path / "e.json")
    assert rc == 0, err
    worst = max(r["residual_energy"] for r in json.loads((tmp_path / "e.json").read_text())["results"])
    assert worst <= 1e-6 * (1 + 2e-2)


def test_compare_shapes_both_modes_of_the_double_pendulum_crane(capsys, tmp_path):
    rc, out, err = _run(capsys, "compare", CRANE, "--param", "L2", "--range", "0.45:0.55:2", "--duration", "5",
                        "--effort-limit", "none", "--settle", "3", "--out", tmp_path / "cmp")
    assert rc == 0, err
    data = json.loads((tmp_path / "cmp" / "compare.json").read_text())
    (comp,) = data["comparisons"]
    assert len(comp["modes"]) == 2
    assert any("2 oscillatory modes" in f and "one shaper per mode convolved" in f for f in data["findings"])
    rows = {c["name"]: c for c in comp["commands"]}
    assert rows["ZVD"]["note"].startswith("designed at 2 modes: ")
    at = {r["value"]: r["residual_energy"] for r in rows["ZVD"]["residual"]}
    nominal = {r["value"]: r["residual_energy"] for r in rows["nominal"]["residual"]}
    assert at[0.45] < nominal[0.45] and at[0.55] < nominal[0.55]
