"""Identification from bags the plant node recorded, with its sensor model on (2 000 counts per revolution,
1e-4 rad of position noise). The true values are drawn by a seeded generator, given to the plant node only,
and never to the fit: each must lie in its reported interval."""
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

pytest.importorskip("rclpy")

from conftest import wait_for  # noqa: E402
from robust_planner.ros.launcher import ros_env, start_node, stop_all  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
CLI = [sys.executable, "-m", "robust_planner.cli"]
RNG = np.random.default_rng(181219)
TRUE_K = round(float(RNG.uniform(0.6, 1.6)), 6)  # as the plant node gets it
TRUE_L = round(float(RNG.uniform(0.8, 1.2)), 6)
DOMAIN = int(os.environ["ROS_DOMAIN_ID"])


def _cli(*argv, timeout=600):
    return subprocess.run([*CLI, *map(str, argv)], capture_output=True, text=True, env=ros_env(DOMAIN),
                          timeout=timeout)


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    """The demo on a plant of a drawn k: its three moves, then its identified worst-case move."""
    folder = tmp_path_factory.mktemp("identify") / "session"
    # 14 s of settle: the link rings at about 0.18 Hz and --frequency needs 1.5 periods (8.2 s) of it; the
    # margin keeps the estimate when a loaded recorder loses samples at either end of the free vibration
    res = _cli("demo", "--bag", folder, "--settle", "14", "--true-k", f"{TRUE_K}", timeout=600)
    assert res.returncode == 0, res.stdout + res.stderr
    return folder, res.stdout


def test_the_demo_identifies_k_and_plans_its_worst_case(demo):
    _, out = demo
    line = next(x for x in out.splitlines() if "identified from 3 moves" in x)
    lo, hi = (float(v) for v in line.split("interval [")[1].split("]")[0].split(", "))
    assert lo <= TRUE_K <= hi, line
    rows = [x for x in out.splitlines() if x.strip()[:1].isdigit()]
    assert len(rows) == 4 and "worst" in rows[3]
    energy = [float(r.split()[-1]) for r in rows]
    assert energy[3] < energy[1] / 10, out  # the identified worst case against the robust k move


def test_identify_the_demos_bag_writes_a_fragment_that_plan_and_the_node_take(demo, tmp_path):
    folder, _ = demo
    frag, png = tmp_path / "k.yaml", tmp_path / "fit.png"
    res = _cli("identify", folder, "--model", "flexible_joint", "--param", "k", "--out", frag, "--plot", png)
    assert res.returncode == 0, res.stderr
    ident = yaml.safe_load(frag.read_text())["/**"]["ros__parameters"]["identified"]["k"]
    assert ident["interval"][0] <= TRUE_K <= ident["interval"][1] and ident["coverage"] == 0.99
    assert png.read_bytes()[:4] == b"\x89PNG"
    # plan takes it as an overlay
    plan = _cli("plan", ROOT / "config" / "flexible_joint.yaml", "--overlay", frag, "--robust", "k",
                "--duration", "3.75", "--out", tmp_path / "plan.json")
    assert plan.returncode == 0, plan.stderr
    import json

    assert json.loads((tmp_path / "plan.json").read_text())["parameters"]["k"] == pytest.approx(ident["estimate"])
    # the planner node takes it as a params file
    from robust_planner.ros.client import PlannerClient

    node = start_node("planner_node", ["--params-file", str(ROOT / "config" / "flexible_joint.yaml"),
                                       "--params-file", str(frag)], DOMAIN, tmp_path / "planner.log")
    client = PlannerClient()
    try:
        assert client._params.wait_for_service(timeout_sec=60.0), (tmp_path / "planner.log").read_text()
        from rcl_interfaces.srv import GetParameters

        getter = client.node.create_client(GetParameters, "/planner_node/get_parameters")
        got = client._call(getter, GetParameters.Request(names=["model_parameters.k"]), 30.0)
        assert got.values[0].double_value == pytest.approx(ident["estimate"])
    finally:
        client.close()
        assert stop_all([node]) == [0]


@pytest.mark.parametrize("argv, match", [
    (["--param", "q"], "model 'flexible_joint' has no parameter 'q'"),
    (["--param", "k", "--moves", "9"], "the bag has no move 9"),
    (["--param", "k", "--coverage", "1.5"], "--coverage must be in [0.5, 1)"),
    (["--frequency", "--window", "0"], "--frequency needs free vibration to look at: --window must be > 0 s, got 0"),
])
def test_identify_refusals_are_one_line_and_exit_2(demo, tmp_path, argv, match):
    folder, _ = demo
    out = tmp_path / "k.yaml"
    res = _cli("identify", folder, "--model", "flexible_joint", *argv, "--out", out)
    assert res.returncode == 2, res.stdout + res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and match in lines[0], res.stderr
    assert not out.exists()


def test_the_frequency_of_the_demos_residual_vibration_maps_to_k(demo):
    folder, _ = demo
    res = _cli("identify", folder, "--model", "flexible_joint", "--frequency", "--param", "k", "--moves", "1")
    assert res.returncode == 0, res.stderr
    link = next((x for x in res.stdout.splitlines() if " link: " in x), None)
    assert link is not None and "; k = " in link, res.stdout  # the line says why when there is no estimate
    k = float(link.split("; k = ")[1].split()[0])
    assert k == pytest.approx(TRUE_K, rel=0.03), link


def _record_one_move(tmp_path, planner_args, plant_args):
    """A recorder, then a planner and a plant (``*_args``: their command lines), one planned move executed and
    reported, every node stopped; the bag's folder."""
    from robust_planner.ros.client import PlannerClient
    from robust_planner.ros.launcher import _wait_for_recorder

    out = tmp_path / "bag"
    recorder = [start_node("recorder_node", ["-p", f"output:={out}", "-p", "use_sim_time:=true"], DOMAIN,
                           tmp_path / "recorder.log")]
    procs = []
    client = PlannerClient()
    try:
        _wait_for_recorder(client.node, ["/parameter_events"], proc=recorder[0], log=tmp_path / "recorder.log")
        procs = [start_node("planner_node", planner_args, DOMAIN, tmp_path / "planner.log"),
                 start_node("plant_node", plant_args, DOMAIN, tmp_path / "plant.log")]
        assert client._params.wait_for_service(timeout_sec=60.0)
        _wait_for_recorder(client.node, ["/joint_states", "/diagnostics", "/planner_node/joint_trajectory"],
                           proc=recorder[0], log=tmp_path / "recorder.log")
        assert wait_for(lambda: client.node.count_publishers("/diagnostics") >= 2, 60.0)
        ok, message = client.plan(timeout=120.0)
        assert ok, message
        client.wait_report(1, timeout=120.0)
    finally:
        client.close()
        stop_all(procs)
        stop_all(recorder)
    return out


def _interval(res, name):
    """(lo, hi) of ``name``'s interval in identify's output."""
    assert res.returncode == 0, res.stderr
    line = next(x for x in res.stdout.splitlines() if x.startswith(f"{name} = "))
    lo, hi = (float(v) for v in line.split("interval [")[1].split("]")[0].split(", "))
    return lo, hi, line


def test_the_rope_length_of_a_user_crane(tmp_path):
    """A user model (the gantry crane in its own file), position mode, a move recorded by the recorder."""
    crane_yaml, crane_py = ROOT / "test" / "models" / "gantry_crane.yaml", ROOT / "test" / "models" / "gantry_crane.py"
    out = _record_one_move(tmp_path, ["--params-file", str(crane_yaml), "-p", "start_from:=parameter",
                                      "-p", "effort_limit:=1.0"],
                           ["-p", f"model:={crane_py}", "-p", f"model_parameters.L:={TRUE_L}",
                            "-p", "start_positions:=[0.0, 0.0]", "-p", "settle_time:=6.0",
                            "-p", "use_sim_time:=true", "-p", "encoder_counts:=2000",
                            "-p", "position_noise:=1e-4", "-p", "seed:=7", "-p", "kp:=200.0",
                            "-p", "kd:=40.0", "-p", "max_real_time_factor:=3.0"])
    lo, hi, line = _interval(_cli("identify", out, "--model", crane_py, "--param", "L"), "L")
    assert lo <= TRUE_L <= hi, line


TRUE_MP = round(float(RNG.uniform(0.3, 0.8)), 6)  # a payload class the planner does not know (it plans 0.5)


def test_the_payload_of_a_vertical_two_link_arm(tmp_path):
    """A user model whose inertia depends on the configuration (the two-link elastic arm, its own file), in a
    vertical plane: the plant carries a drawn payload, executes a planned move in torque mode (its sensor model
    on), the recorder records it, and identify finds the payload, which enters through M(th)^-1. The sensor's
    noise is about one count (20 000 counts per revolution, 3e-4 rad): far below a count the quantisation error
    of a slow signal is not white, and the fit's interval, which assumes it is, came out 3 sigma short."""
    arm_yaml, arm_py = ROOT / "test" / "models" / "two_link_vertical.yaml", ROOT / "test" / "models" / "two_link_elastic.py"
    out = _record_one_move(tmp_path, ["--params-file", str(arm_yaml), "-p", "start_from:=parameter"],
                           ["--params-file", str(arm_yaml), "-p", f"model_parameters.mp:={TRUE_MP}",
                            "-p", "settle_time:=6.0", "-p", "use_sim_time:=true",
                            "-p", "encoder_counts:=20000", "-p", "position_noise:=3e-4",
                            "-p", "velocity_noise:=1e-3", "-p", "seed:=7", "-p", "max_real_time_factor:=3.0"])
    lo, hi, line = _interval(_cli("identify", out, "--model", arm_py, "--param", "mp", "--set", "g=9.81"), "mp")
    assert lo <= TRUE_MP <= hi and hi - lo < 0.1, (line, TRUE_MP)
