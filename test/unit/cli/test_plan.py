"""`robust-planner plan`: PLAN.json, the CSV profile and the plot, overrides, exit codes and one-line errors."""
import csv
import json
from pathlib import Path
import numpy as np
import pytest
from robust_planner.cli import main


ROOT = Path(__file__).resolve().parents[3]


FJ = str(ROOT / "config" / "flexible_joint.yaml")


MS = str(ROOT / "config" / "mass_spring.yaml")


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


def test_plan_json_carries_where_the_time_went(robust_plan):
    data = json.loads((robust_plan / "plan.json").read_text())
    split = data["time_split_s"]
    assert list(split) == ["derivation", "compilation", "solve", "validation"]
    assert sum(split.values()) == pytest.approx(data["solve_time_s"], rel=1e-9, abs=1e-12)
    assert min(split.values()) >= 0.0 and split["solve"] > 0.0 and split["validation"] > 0.0


def test_csv_profile_is_sampled_at_the_period(robust_plan):
    """Rows every period before tf, one at tf with u(tf-), the rest row 1 us later (the JointTrajectory's rule)."""
    rows = list(csv.reader((robust_plan / "plan.csv").open()))
    assert rows[0] == ["t", "motor_position", "motor_velocity", "motor_acceleration", "motor_effort"]
    t = np.array([float(r[0]) for r in rows[1:]])
    np.testing.assert_allclose(np.diff(t[:-2]), 0.004, atol=1e-12)  # 3.75 s = 937.5 periods: the last is half
    assert t[-2] == pytest.approx(3.75, abs=1e-12) and t[-1] - t[-2] == pytest.approx(1e-6, abs=1e-12)
    last = [float(v) for v in rows[-1][1:]]
    assert last[:3] == [0.0, 0.0, 0.0] and last[3] == 0.0  # the goal at rest, no holding effort here
    assert float(rows[-2][4]) == pytest.approx(2.5, abs=1e-3)  # the move ends saturated: u(tf-) = 2.5 N m
    assert float(rows[1][1]) == pytest.approx(0.1)


def _torque_run(csv_path, start, J1, J2, k, t_end):
    """The flexible joint driven by the CSV's effort column, interpolated linearly (the last row held after
    the table): equations written here, J1 q1'' = s + u, J2 q2'' = -s, s = k (d + d^3), d = q2 - q1; DOP853."""
    from scipy.integrate import solve_ivp

    rows = list(csv.reader(open(csv_path)))
    t = np.array([float(r[0]) for r in rows[1:]])
    u = np.array([float(r[4]) for r in rows[1:]])

    def f(tt, x):
        d = x[1] - x[0]
        s = k * (d + d ** 3)
        return [x[2], x[3], (s + np.interp(tt, t, u)) / J1, -s / J2]

    return solve_ivp(f, (0.0, t_end), start, method="DOP853", rtol=1e-11, atol=1e-13, max_step=1e-3,
                     dense_output=True)


@pytest.mark.parametrize("period, at_tf, at_end", [
    (0.004, 1e-4, 2e-4),  # at tf the motor speed is the plan's to 4e-5 (a ramp over the last period: 1.2e-3)
    (0.001, 2e-6, 3e-6),  # the rest is the table's interpolation error, which shrinks with the period
])
def test_a_csv_run_in_torque_mode_ends_at_rest(tmp_path, period, at_tf, at_end):
    out, table = tmp_path / "p.json", tmp_path / "p.csv"
    assert main(["plan", FJ, "--robust", "k", "--duration", "3.75", "--effort-limit", "2.5",
                 "--sample-period", str(period), "--out", str(out), "--csv", str(table)]) == 0
    plan = json.loads(out.read_text())
    p = plan["parameters"]
    sol = _torque_run(table, plan["start"], p["J1"], p["J2"], p["k"], 3.75 + 2.0)
    assert np.max(np.abs(sol.sol(3.75) - np.array(plan["goal"]))) < at_tf  # the plan's end: the goal at rest
    assert np.max(np.abs(sol.y[:, -1] - np.array(plan["goal"]))) < at_end  # and it stays there, held


def test_plot_written(robust_plan):
    assert (robust_plan / "plan.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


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
