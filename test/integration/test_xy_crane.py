"""Several actuated joints, with the XY gantry crane example (examples/xy_crane.py: two carts, a load swinging
in two directions, robust to the rope length), through the CLI and the nodes: synchronised plans of both carts
under effort and velocity limits, re-simulated by an integrator of our own here; `--duration auto` with the
velocity limits binding; the planner publishing both joints and the plant executing them."""
import csv
import json
import os
from pathlib import Path

import numpy as np
import pytest
import sympy as sp
from scipy.integrate import solve_ivp

from conftest import run_cli as _run

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
XY = EXAMPLES / "xy_crane.yaml"
XY_PY = EXAMPLES / "xy_crane.py"
GOAL = {"cart_x": 1.0, "cart_y": 0.5}


def _resimulate(csv_path, L, tf):
    """The CSV's efforts (linear between samples, the last extrapolated to tf) on the crane's equations, integrated by scipy (DOP853), with
    the rope length ``L``, over the move ``[0, tf]``: the end state and the residual energy ``T + V`` (which the
    zero holding force keeps after the move)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("xy_oracle", XY_PY)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    m = mod.MODEL
    f = sp.lambdify((m.states, m.inputs, m.params), list(m.f), "numpy")
    E = sp.lambdify((m.states, m.params), m.energy, "numpy")
    rows = list(csv.DictReader(open(csv_path)))
    t = np.array([float(r["t"]) for r in rows])
    F = np.array([[float(r["cart_x_effort"]), float(r["cart_y_effort"])] for r in rows])
    # the last row is the rest the controller holds after tf (effort 0); the move's own effort runs up to tf
    F[-1] = 2 * F[-2] - F[-3]
    p = [1.0, 2.0, 0.5, L, 9.81]
    sol = solve_ivp(lambda tt, x: f(x, [np.interp(tt, t, F[:, 0]), np.interp(tt, t, F[:, 1])], p), (0, tf),
                    np.zeros(8), method="DOP853", rtol=1e-10, atol=1e-12)
    x = sol.y[:, -1]
    return x, float(E(x, p))


@pytest.fixture(scope="module")
def robust_plan(tmp_path_factory):
    d = tmp_path_factory.mktemp("xy")
    from robust_planner.cli import main

    assert main(["plan", str(XY), "--sample-period", "0.001", "--out", str(d / "plan.json"),
                 "--csv", str(d / "plan.csv")]) == 0
    return d


def test_both_carts_arrive_together_and_the_limits_hold(robust_plan):
    plan = json.loads((robust_plan / "plan.json").read_text())
    assert plan["success"] and plan["duration"] == pytest.approx(4.0)
    use = {u["limit"]: u for u in plan["limit_use"]}
    assert set(use) == {"cart_x velocity", "cart_y velocity", "Fx effort", "Fy effort"}
    assert all(u["use"] <= 1.0 for u in use.values())
    x, energy = _resimulate(robust_plan / "plan.csv", 1.0, 4.0)
    np.testing.assert_allclose(x[:2], [GOAL["cart_x"], GOAL["cart_y"]], atol=1e-5)
    assert np.max(np.abs(x[2:])) < 1e-4 and energy < 1e-8


@pytest.mark.parametrize("L", [0.8, 1.2])
def test_the_robust_plan_leaves_less_swing_than_the_nominal_at_the_ends_of_the_range(robust_plan, tmp_path, L):
    from robust_planner.cli import main

    assert main(["plan", str(XY), "--robust", "", "--sample-period", "0.001", "--out", str(tmp_path / "n.json"),
                 "--csv", str(tmp_path / "n.csv")]) == 0
    _, robust = _resimulate(robust_plan / "plan.csv", L, 4.0)
    _, nominal = _resimulate(tmp_path / "n.csv", L, 4.0)
    assert robust < 0.2 * nominal, (robust, nominal)


def test_evaluate_agrees_with_the_independent_simulation(robust_plan, capsys):
    rc, out, err = _run(capsys, "evaluate", robust_plan / "plan.json", "--model", XY_PY, "--param", "L",
                        "--range", "0.8:1.2:3", "--out", robust_plan / "eval.json")
    assert rc == 0, err
    results = json.loads((robust_plan / "eval.json").read_text())["results"]
    for r in results:
        _, energy = _resimulate(robust_plan / "plan.csv", r["value"], 4.0)
        assert r["residual_energy"] == pytest.approx(energy, rel=2e-2, abs=1e-9), r


def test_duration_auto_binds_the_velocity_limits(tmp_path, capsys):
    # nominal (8 states, an exact Hessian): the robust search is the benchmark's (BENCHMARKS.md, minutes)
    rc, out, err = _run(capsys, "plan", XY, "--duration", "auto", "--robust", "", "--out", tmp_path / "auto.json",
                        "--csv", tmp_path / "auto.csv", "--sample-period", "0.001")
    assert rc == 0, err
    plan = json.loads((tmp_path / "auto.json").read_text())
    use = {u["limit"]: u["use"] for u in plan["limit_use"]}
    assert 2.0 < plan["duration"] < 4.0
    assert max(use["cart_x velocity"], use["cart_y velocity"]) > 0.98  # the minimum time presses a limit
    assert all(v <= 1.0 + 1e-3 for v in use.values())
    x, _ = _resimulate(tmp_path / "auto.csv", 1.0, plan["duration"])
    np.testing.assert_allclose(x[:2], [GOAL["cart_x"], GOAL["cart_y"]], atol=1e-4)


def _without_velocity_limits(folder):
    """The example's config without its joint_limits (the carts' velocity limits), beside its model file."""
    text = XY.read_text()
    cut = text.index("    joint_limits:")
    path = folder / "xy_free.yaml"
    path.write_text(text[:cut].replace("model: xy_crane.py", f"model: {XY_PY}"))
    return path


@pytest.mark.parametrize("robust, velocity_limits", [("L", True), ("L=0.8:1.2", False)])
def test_each_carts_max_effort_bounds_its_own_force(tmp_path, capsys, robust, velocity_limits):
    """max_effort 0.6 N for cart_x and 0.4 N for cart_y, robust to L: first order with the config's velocity limits
    (the direct method), and the worst case over a range without them (minimax; with them it is issue 34's
    open item 3). Each force meets its own bound and presses it (the x cart's is above the y cart's, so it is not
    the tightest bounding both), and the carts arrive (scipy's integrator)."""
    config = XY if velocity_limits else _without_velocity_limits(tmp_path)
    rc, out, err = _run(capsys, "plan", config, "--robust", robust, "--effort-limit", "none", "--max-effort", "cart_x=0.6",
                        "--max-effort", "cart_y=0.4", "--sample-period", "0.001", "--out", tmp_path / "p.json",
                        "--csv", tmp_path / "p.csv")
    assert rc == 0, err
    plan = json.loads((tmp_path / "p.json").read_text())
    assert plan["effort_limit"] == [0.6, 0.4]
    use = {u["limit"]: u for u in plan["limit_use"]}
    assert (use["Fx effort"]["bound"], use["Fy effort"]["bound"]) == ("|Fx| <= 0.6", "|Fy| <= 0.4")
    rows = list(csv.DictReader(open(tmp_path / "p.csv")))
    peaks = [max(abs(float(r[f"{j}_effort"])) for r in rows) for j in ("cart_x", "cart_y")]
    assert peaks[0] <= 0.6 * (1 + 1e-6) and peaks[1] <= 0.4 * (1 + 1e-6)
    assert peaks[0] > 0.59 and peaks[1] > 0.39, peaks  # both bounds active at 4 s
    x, energy = _resimulate(tmp_path / "p.csv", 1.0, 4.0)
    np.testing.assert_allclose(x[:2], [GOAL["cart_x"], GOAL["cart_y"]], atol=1e-4)
    if velocity_limits:
        assert energy < 1e-6
    else:  # the reported worst case bounds the residual over the range, re-simulated here
        worst = plan["worst_energy"]
        assert worst < 1e-5
        for L in (0.8, 1.0, 1.2):
            assert _resimulate(tmp_path / "p.csv", L, 4.0)[1] <= worst * 1.05 + 1e-9, L


def test_a_max_effort_for_one_cart_only_is_refused_naming_the_other(tmp_path, capsys):
    rc, out, err = _run(capsys, "plan", XY, "--effort-limit", "none", "--max-effort", "cart_x=0.6",
                        "--out", tmp_path / "p.json")
    assert rc == 2
    assert "max_effort bounds cart_x but no limit bounds the effort input(s) Fy" in err and len(err.splitlines()) == 1
    assert not (tmp_path / "p.json").exists()


def test_the_planner_node_bounds_each_carts_force_by_its_joint_limits_file(tmp_path, monkeypatch):
    """planner_node started as `ros2 run` starts it, with the example's params file, effort_limit 0 and a
    ros2_control joint_limits.yaml giving each cart its own max_effort: the published efforts keep each bound
    (and press both), and the plan's diagnostics carry both bounds."""
    pytest.importorskip("rclpy")
    from diagnostic_msgs.msg import DiagnosticArray

    from conftest import listen_for_trajectories, wait_for
    from robust_planner.bag.keys import PLAN_STATUS
    from robust_planner.ros.client import PlannerClient
    from robust_planner.ros.launcher import start_node, stop_all

    monkeypatch.chdir(tmp_path)
    limits = tmp_path / "joint_limits.yaml"
    limits.write_text("joint_limits:\n  cart_x:\n    has_effort_limits: true\n    max_effort: 0.6\n"
                      "  cart_y:\n    has_effort_limits: true\n    max_effort: 0.4\n")
    node = start_node("planner_node", ["--params-file", str(XY), "-p", "start_from:=parameter", "-p",
                                       "publish_effort:=true", "-p", "effort_limit:=0.0", "-p",
                                       f"joint_limits_file:={limits}"], int(os.environ["ROS_DOMAIN_ID"]),
                      tmp_path / "planner.log")
    client = PlannerClient()
    plans: list[dict[str, str]] = []
    try:
        client.node.create_subscription(DiagnosticArray, "/diagnostics", lambda m: plans.extend(
            {kv.key: kv.value for kv in st.values} for st in m.status if st.name == PLAN_STATUS), 10)
        got = listen_for_trajectories(client, tmp_path / "planner.log")
        ok, message = client.plan(timeout=300.0)
        assert ok, message
        assert "limit Fx 0.6, Fy 0.4" in message
        assert wait_for(lambda: bool(got) and bool(plans), 30.0)
        efforts = np.array([p.effort for p in got[-1].points])
    finally:
        client.close()
        codes = stop_all([node])
    assert codes == [0], (tmp_path / "planner.log").read_text()
    assert plans[-1]["effort_limit"] == "0.6,0.4"
    peaks = np.abs(efforts).max(axis=0)
    assert peaks[0] <= 0.6 * (1 + 1e-6) and peaks[1] <= 0.4 * (1 + 1e-6) and peaks[0] > 0.59 and peaks[1] > 0.39


@pytest.mark.parametrize("mode", ["torque", "position"])
def test_the_nodes_publish_and_execute_both_carts(tmp_path, monkeypatch, capsys, mode):
    pytest.importorskip("rclpy")

    from conftest import listen_for_trajectories, wait_for
    from robust_planner.ros.client import PlannerClient
    from robust_planner.ros.launcher import start_node, stop_all

    monkeypatch.chdir(tmp_path)
    domain = int(os.environ["ROS_DOMAIN_ID"])
    effort = "true" if mode == "torque" else "false"
    nodes = [start_node("planner_node", ["--params-file", str(XY), "-p", "start_from:=parameter",
                                         "-p", f"publish_effort:={effort}"], domain, tmp_path / "planner.log"),
             start_node("plant_node", ["--params-file", str(XY), "-p", f"mode:={mode}", "-p", "settle_time:=3.0",
                                       "-p", "use_sim_time:=true"], domain, tmp_path / "plant.log")]
    bag = tmp_path / "bag"
    if mode == "torque":  # recorded, for `report`
        nodes.append(start_node("recorder_node", ["-p", f"output:={bag}", "-p", "use_sim_time:=true"], domain,
                                tmp_path / "recorder.log"))
    client = PlannerClient()
    try:
        got = listen_for_trajectories(client, tmp_path / "planner.log")
        if mode == "torque":
            from robust_planner.ros.launcher import _wait_for_recorder

            _wait_for_recorder(client.node, ["/joint_states", "/diagnostics", "/planner_node/joint_trajectory"])
        ok, message = client.plan(timeout=300.0)
        assert ok, message
        assert wait_for(lambda: bool(got), 30.0)
        traj = got[-1]
        assert list(traj.joint_names) == ["cart_x", "cart_y"]  # both actuated joints, as JTC drives them
        assert list(traj.points[-1].positions) == pytest.approx([1.0, 0.5], abs=1e-12)
        assert len(traj.points[0].effort) == (2 if mode == "torque" else 0)
        report = client.wait_report(1, timeout=300.0)
    finally:
        client.close()
        codes = stop_all(nodes)
    assert codes == [0] * len(nodes), (tmp_path / "plant.log").read_text()
    assert report["mode"] == mode
    # the nominal plant (L = 1): in torque mode the plan's own residual; the position loop without feedforward
    # lags its reference, a swing of millimetres
    bound = 1e-6 if mode == "torque" else 1e-3
    assert float(report["residual_energy"]) < bound, report
    if mode == "torque":  # the recording's report: both carts' efforts, the plant's energy recomputed
        rc, out, err = _run(capsys, "report", bag, "--model", XY_PY, "--out", tmp_path / "rep", "--settle", "3")
        assert rc == 0, err
        (move,) = json.loads((tmp_path / "rep" / "report.json").read_text())["moves"]
        assert move["peak_effort"] == pytest.approx(float(report["peak_effort"]), rel=1e-3)
        assert move["residual_energy"] == pytest.approx(float(report["residual_energy"]), rel=5e-2, abs=1e-9)
