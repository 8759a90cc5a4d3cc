"""Joint limits through the command line and the planner node, with a model that is not built in (a damped belt
drive in its own file) and a ros2_control joint_limits.yaml named relative to the params file."""
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
BELT = ROOT / "test" / "models" / "belt_drive.yaml"
CLI = [sys.executable, "-m", "robust_planner.cli"]


def _run(*argv, cwd=None):
    return subprocess.run([*CLI, *map(str, argv)], capture_output=True, text=True, timeout=600, cwd=cwd)


def test_plan_reports_each_limits_peak_use(tmp_path):
    out = tmp_path / "plan.json"
    r = _run("plan", BELT, "--out", out, "--csv", tmp_path / "plan.csv", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    data = json.loads(out.read_text())
    use = {u["limit"]: u for u in data["limit_use"]}
    assert set(use) == {"motor velocity", "stretch position", "F effort"}
    assert all(u["use"] <= 1.001 for u in use.values())
    assert data["joint_limits"]["stretch"] == {"has_position_limits": True, "min_position": -0.015,
                                               "max_position": 0.015}
    assert "limit |motor velocity| <= 0.2 m/s: peak" in r.stdout
    # the CSV table a PLC follows meets them too (the actuated joint's columns)
    import csv

    rows = list(csv.DictReader((tmp_path / "plan.csv").open()))
    assert max(abs(float(row["motor_velocity"])) for row in rows) <= 0.2 * 1.001
    assert max(abs(float(row["motor_effort"])) for row in rows) <= 2.0 * 1.001


@pytest.mark.parametrize("extra, match", [
    (["--max-velocity", "elbow=1"], "unknown joint 'elbow'"),
    (["--max-velocity", "motor=-0.5"], "--max-velocity motor=-0.5: max_velocity must be > 0 (a magnitude), got -0.5"),
    (["--max-effort", "load=1"], "'load' is not an actuated joint"),
    (["--joint-limits", "missing.yaml"], "joint limits file"),
])
def test_refusals_are_one_line_exit_2_and_write_nothing(tmp_path, extra, match):
    out = tmp_path / "plan.json"
    r = _run("plan", BELT, "--out", out, *extra, cwd=tmp_path)
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and match in lines[0], r.stderr
    assert not out.exists()


@pytest.mark.parametrize("limits, match", [
    ("elbow: {has_velocity_limits: true, max_velocity: 1.0}", "joint_limits.elbow: unknown joint 'elbow'"),
    ("motor: {has_velocity_limits: true, max_velocity: -1.0}", "joint_limits.motor.max_velocity: must be > 0"),
])
def test_a_bad_joint_limits_file_is_named_not_the_config(tmp_path, limits, match):
    bad = tmp_path / "joint_limits.yaml"
    bad.write_text("joint_limits:\n  " + limits + "\n")
    r = _run("plan", BELT, "--joint-limits", bad, "--out", tmp_path / "plan.json", cwd=tmp_path)
    assert r.returncode == 2
    assert r.stderr.startswith(f"robust-planner: error: {bad}: ") and r.stderr.count("\n") == 1, r.stderr
    assert match in r.stderr and "belt_drive.yaml" not in r.stderr, r.stderr


def test_an_infeasible_duration_is_exit_1_naming_the_binding_limit(tmp_path):
    out = tmp_path / "plan.json"
    r = _run("plan", BELT, "--duration", "1.5", "--out", out, cwd=tmp_path)
    assert r.returncode == 1
    line = r.stderr.strip().splitlines()
    assert len(line) == 1 and "binding: stretch position in [-0.015, 0.015] m" in line[0] \
        and "shortest feasible duration 1.56" in line[0], r.stderr
    assert json.loads(out.read_text())["status"] == 3


def test_the_planner_node_reads_joint_limits_file(tmp_path, monkeypatch):
    pytest.importorskip("rclpy")

    from conftest import listen_for_trajectories, wait_for
    from robust_planner.ros.client import PlannerClient
    from robust_planner.ros.launcher import start_node, stop_all

    monkeypatch.chdir(tmp_path)
    node = start_node("planner_node", ["--params-file", str(BELT), "-p", "start_from:=parameter"],
                      int(os.environ["ROS_DOMAIN_ID"]), tmp_path / "planner.log")
    client = PlannerClient()
    try:
        got = listen_for_trajectories(client, tmp_path / "planner.log")
        ok, message = client.plan(timeout=300.0)
        assert ok, message
        assert wait_for(lambda: bool(got), 30.0)
        traj = got[-1]
        assert list(traj.joint_names) == ["motor"]  # the actuated joint, as JTC drives it
        vel = [abs(pt.velocities[0]) for pt in traj.points]
        assert 0.15 < max(vel) <= 0.2 * 1.001
        # a duration the limits cannot meet: refused, nothing published
        ok, reason = client.set_parameters({"duration": "1.5"})
        assert ok, reason
        n = len(got)
        ok, message = client.plan(timeout=300.0)
        assert not ok and "binding: stretch position" in message, message
        assert len(got) == n
    finally:
        client.close()
        codes = stop_all([node])
    assert codes == [0], (tmp_path / "planner.log").read_text()


def test_compare_honours_the_configs_joint_limits(tmp_path):
    """The belt drive's limits (|motor velocity| <= 0.2, stretch in +-0.015, |F| <= 2) through `compare`: the plans
    meet them (equal peak at max_effort 2), and every shaped command that breaks one is a row that says which."""
    out = tmp_path / "cmp"
    r = _run("compare", BELT, "--param", "k", "--range", "0.8:1.2:3", "--effort-limit", "none", "--settle", "2",
             "--out", out, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    data = json.loads((out / "compare.json").read_text())
    assert data["joint_limits"]["motor"]["max_velocity"] == 0.2 and data["joint_limits"]["motor"]["max_effort"] == 2.0
    bases = {c["basis"]: c for c in data["comparisons"]}
    assert set(bases) == {"equal duration", "equal peak"} and bases["equal peak"]["target"] == 2.0
    for c in bases.values():
        rows = {m["name"]: m for m in c["commands"]}
        for name in ("nominal", "robust k"):
            assert rows[name]["worst_energy"] is not None and rows[name]["peak_effort"] <= 2.0 * 1.001, rows[name]
        flagged = [m for m in rows.values() if m["note"].startswith("breaks a joint limit: ")]
        assert flagged, [m["note"] for m in rows.values()]
        assert all(m["worst_energy"] is None for m in flagged)  # NaN: no numbers
    assert "could not be built (breaks a joint limit: " in r.stdout
    md = (out / "compare.md").read_text()
    assert "breaks a joint limit: |motor velocity| <= 0.2 m/s (peak " in md
