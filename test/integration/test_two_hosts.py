"""Two computers for real: the planner on one host, the plant and the recorder on the other.

The hosts are network namespaces this test makes (``test/netns.py``), joined by a veth pair. Every node is
started as ``ros2 run`` starts it, with nothing set: no ROS_DOMAIN_ID (domain 0), no discovery range
(``SUBNET``), no Fast DDS profile, and no parameters but the recorder's output folder. DDS then crosses the
pair and nothing else: each namespace sees only its loopback and its end of the pair.
"""
import json
import subprocess
import sys
import time

import pytest

from conftest import wait_for
from netns import default_ros_env, hosts

pytestmark = pytest.mark.integration


def _node(host, module, args, log):
    cmd = host.cmd(sys.executable, "-m", f"robust_planner.ros.{module}", *(["--ros-args", *args] if args else []))
    return subprocess.Popen(cmd, env=default_ros_env(PYTHONUNBUFFERED="1"), stdout=open(log, "w"),  # noqa: SIM115
                            stderr=subprocess.STDOUT, start_new_session=True)


def _stop(procs):
    for p in procs:
        if p.poll() is None:
            p.terminate()
    codes = []
    for p in procs:
        try:
            codes.append(p.wait(20))
        except subprocess.TimeoutExpired:
            p.kill()
            codes.append(p.wait())
    return codes


def _call_plan(host, timeout=60.0):
    """``robust-planner call plan`` on ``host``, asked again while the planner has no measurement yet."""
    deadline = time.monotonic() + timeout
    while True:
        out = subprocess.run(host.cmd(sys.executable, "-m", "robust_planner.cli", "call", "plan", "--timeout", "60"),
                             env=default_ros_env(), capture_output=True, text=True, timeout=120)
        if out.returncode == 0 or "no /joint_states received yet" not in out.stdout + out.stderr \
                or time.monotonic() > deadline:
            return out
        time.sleep(0.5)


def test_planner_and_plant_on_two_hosts_with_ros_defaults(tmp_path):
    bag = tmp_path / "bag"
    with hosts(2) as (planner_host, plant_host):
        for h in (planner_host, plant_host):
            assert sorted(h.links()) == sorted(["lo", h.link]), h.links()  # no real interface in either
        logs = {name: tmp_path / f"{name}.log" for name in ("planner", "plant", "recorder")}
        procs = [_node(plant_host, "recorder_node", ["-p", f"output:={bag}"], logs["recorder"])]
        procs += [_node(planner_host, "planner_node", [], logs["planner"]),
                  _node(plant_host, "plant_node", [], logs["plant"])]
        try:
            assert wait_for(lambda: "subscribed /joint_states" in logs["recorder"].read_text()
                            and "subscribed /planner_node/joint_trajectory" in logs["recorder"].read_text(), 60), \
                {k: v.read_text() for k, v in logs.items()}
            first = logs["planner"].read_text().splitlines()[0]
            assert "on domain 0 (ROS_DOMAIN_ID unset), discovery SUBNET (unset): planner for model flexible_joint" \
                in first
            rx_before = planner_host.rx_bytes()
            out = _call_plan(planner_host)
            assert out.returncode == 0, out.stdout + out.stderr
            assert "from the measured state" in out.stdout and "tf=2 s" in out.stdout
            assert wait_for(lambda: "move 1 done" in logs["plant"].read_text(), 60), logs["plant"].read_text()
            assert planner_host.rx_bytes() - rx_before > 10_000  # /joint_states crossed the link
        finally:
            codes = _stop(procs)
        plant_log = logs["plant"].read_text()
        assert "trajectory rejected" not in plant_log
        assert "executing move 1: 502 points, 2.000 s, position mode" in plant_log
        assert codes == [0, 0, 0], {k: v.read_text() for k, v in logs.items()}
    report = subprocess.run([sys.executable, "-m", "robust_planner.cli", "report", str(bag), "--out",
                             str(tmp_path / "report")], capture_output=True, text=True, timeout=300)
    assert report.returncode == 0, report.stderr
    moves = json.loads((tmp_path / "report" / "report.json").read_text())["moves"]
    assert len(moves) == 1
    move = moves[0]
    # the offline report, from the recorded /joint_states, agrees with what the plant measured
    assert move["window_s"] == pytest.approx(10.0, abs=0.05)  # the plant's default settle window
    reported = {k: float(v) for k, v in move["plant_reported"].items()}
    for joint in ("motor", "link"):
        assert move["peak_to_peak"][joint] == pytest.approx(reported[f"peak_to_peak.{joint}"], rel=0.05, abs=1e-5)
    assert 0 < reported["residual_energy"] < 1e-2
