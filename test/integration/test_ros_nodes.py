"""ROS 2 layer across processes: planner_node and plant_node over DDS (loopback, own domain)."""
import os
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from conftest import children, running_child, wait_for
from jtc import _t  # (s) a builtin_interfaces Duration
from robust_planner.ros import participant_lease

pytestmark = pytest.mark.integration  # separate processes over DDS


rclpy = pytest.importorskip("rclpy")

from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_srvs.srv import Trigger  # noqa: E402
from trajectory_msgs.msg import JointTrajectory  # noqa: E402

from robust_planner.ros.client import PlannerClient  # noqa: E402
from robust_planner.files.resources import config_file  # noqa: E402
from robust_planner.ros.launcher import start_node, stop_all  # noqa: E402

CONFIG = config_file("flexible_joint.yaml")

QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
DOMAIN = int(os.environ["ROS_DOMAIN_ID"])


@pytest.fixture(scope="module")
def graph(tmp_path_factory):
    logs = tmp_path_factory.mktemp("ros")
    procs = [
        # these tests plan from start_positions (a reset plant is there); measured starts have their own test
        start_node("planner_node", ["--params-file", str(CONFIG), "-p", "publish_effort:=true",
                                    "-p", "effort_limit:=2.5", "-p", "start_from:=parameter"], DOMAIN,
                   logs / "planner.log"),
        start_node("plant_node", ["-p", "mode:=torque", "-p", "model_parameters.k:=1.3", "-p", "settle_time:=4.0",
                                  "-p", "use_sim_time:=true"], DOMAIN, logs / "plant.log"),
    ]
    client = PlannerClient()
    received: list[JointTrajectory] = []
    client.node.create_subscription(JointTrajectory, "/planner_node/joint_trajectory", received.append, QOS)
    client.received = received
    client.logs = logs
    client.procs = procs
    client.reset = client.node.create_client(Trigger, "/plant_node/reset")
    from rcl_interfaces.srv import SetParametersAtomically
    client.plant_params = client.node.create_client(SetParametersAtomically, "/plant_node/set_parameters_atomically")
    assert client._params.wait_for_service(timeout_sec=30.0), (logs / "planner.log").read_text()
    yield client
    client.close()
    codes = stop_all(procs)
    assert codes == [0, 0], f"nodes did not stop cleanly on SIGTERM: {codes}"




def _plan(graph, **params):
    ok, reason = graph.set_parameters(params)
    assert ok, reason
    n = len(graph.received)
    ok, message = graph.plan()
    return ok, message, n


def _received_through(graph, n, match, timeout=30.0):
    """The trajectories received after the first ``n``, up to the first that ``match``es, once it has come.

    The topic is reliable and delivers in order, so a trajectory published before the matching one (a request
    or more earlier, not replaced in the depth-1 histories meanwhile) has arrived by then: a barrier that shows
    nothing else was published, where waiting a while would only hope so."""
    assert wait_for(lambda: any(match(m) for m in graph.received[n:]), timeout)
    new = graph.received[n:]
    return new[:next(i for i, m in enumerate(new) if match(m)) + 1]


def test_plan_publishes_a_contract_conforming_trajectory(graph):
    from diagnostic_msgs.msg import DiagnosticArray

    from robust_planner.bag.keys import PLAN_TIMING_STATUS

    timings: list[dict[str, str]] = []
    sub = graph.node.create_subscription(DiagnosticArray, "/diagnostics", lambda m: timings.extend(
        {kv.key: kv.value for kv in st.values} for st in m.status if st.name == PLAN_TIMING_STATUS), 10)
    ok, message, n = _plan(graph, robust_parameters="k", duration="3.75", publish_effort=True, sample_period=0.004)
    assert ok, message
    assert "tf=3.75 s" in message and "peak effort" in message and "cost J" in message and "solve" in message
    spent = dict(part.rsplit(" ", 1) for part in message.split("; time split (ms): ")[1].split(", "))
    assert list(spent) == ["derivation", "compilation", "solve", "validation", "sampling", "publication"], message
    assert float(spent["solve"]) > 0 and float(spent["publication"]) > 0
    assert wait_for(lambda: timings, timeout=10.0)
    graph.node.destroy_subscription(sub)
    assert timings[-1]["plan_id"] in message
    assert {f"time_{name}_s" for name in spent} <= set(timings[-1])
    assert wait_for(lambda: len(graph.received) > n)
    msg = graph.received[-1]
    assert msg.header.stamp.sec == 0 and msg.header.stamp.nanosec == 0
    assert list(msg.joint_names) == ["motor"]
    t = [_t(p.time_from_start) for p in msg.points]
    assert all(b - a == pytest.approx(0.004, abs=1e-9) for a, b in zip(t[:-2], t[1:-2]))  # the period up to tf
    assert t[-2] == pytest.approx(3.75, abs=1e-9) and t[-1] == pytest.approx(3.75 + 1e-6, abs=1e-9)  # tf, then rest
    assert msg.points[-1].accelerations[0] == 0.0 and msg.points[-1].effort[0] == 0.0
    for p in msg.points:
        assert len(p.positions) == len(p.velocities) == len(p.accelerations) == len(p.effort) == 1
        assert abs(p.effort[0]) <= 2.5 + 1e-3
    assert msg.points[-1].velocities[0] == 0.0
    assert msg.points[0].positions[0] == pytest.approx(0.1) and msg.points[-1].positions[0] == 0.0


def test_effort_only_when_enabled(graph):
    ok, message, n = _plan(graph, robust_parameters="", duration="2.0", publish_effort=False)
    assert ok, message
    assert wait_for(lambda: len(graph.received) > n)
    assert all(len(p.effort) == 0 for p in graph.received[-1].points)
    graph.set_parameters({"publish_effort": True})


@pytest.mark.parametrize(
    "params, reason",
    [
        ({"duration": "-1"}, "duration must be finite and > 0"),
        ({"duration": "soon"}, "number of seconds or 'auto'"),
        ({"robust_parameters": "zeta"}, "has no parameter 'zeta'"),
        ({"robust_parameters": "k^3"}, "must be NAME, NAME^2, NAME@VALUE, NAME=LO:HI or exact"),
        ({"effort_limit": -1.0}, "effort_limit"),
        ({"model_parameters.k": -2.0}, "model_parameters.k"),
        ({"start_positions": [0.1, 0.2, 0.3]}, "1 or 2 entries"),
        ({"sample_period": 0.0}, "sample_period"),
    ],
)
def test_bad_parameters_rejected_with_reason(graph, params, reason):
    ok, why = graph.set_parameters(params)
    assert not ok and reason in why


def test_infeasible_request_publishes_nothing(graph):
    ok, message, n = _plan(graph, robust_parameters="", duration="2.0", effort_limit=0.05)
    assert not ok and "effort limit 0.05" in message
    ok, message, _ = _plan(graph, duration="2.5", effort_limit=2.5)
    assert ok, message
    assert len(_received_through(graph, n, lambda m: _t(m.points[-1].time_from_start) == pytest.approx(2.5 + 1e-6))) == 1


def test_parameters_answered_during_a_solve(graph):
    """The parameter services are served while ``~/plan`` solves (the queue contract: test_load.py)."""
    assert graph.set_parameters({"robust_parameters": "k^2", "duration": "auto", "effort_limit": 1.0})[0]
    fut = graph._plan.call_async(Trigger.Request())  # shortest-duration search, second order: seconds
    assert wait_for(lambda: running_child(graph.procs[0].pid) or fut.done(), 30.0)
    t0 = time.monotonic()
    ok, _ = graph.set_parameters({"sample_period": 0.004})
    latency = time.monotonic() - t0
    assert ok and (latency < 0.1 or fut.done()), f"parameter request took {latency * 1e3:.0f} ms during a solve"
    assert wait_for(fut.done, 120.0)
    assert fut.result().success, fut.result().message
    assert graph.set_parameters({"robust_parameters": "", "duration": "2.0", "effort_limit": 2.5})[0]


def test_a_solve_over_its_time_budget_fails_cleanly_and_the_next_one_works(graph):
    # a request this session's solve process has not planned (nothing to start warm from): the shortest move with
    # six plant copies, 2 s in a fresh process (0.34 s again); robust to k alone it took 0.15 s on an idle machine,
    # inside the 0.2 s budget, once the session had planned its class
    copies = ",".join(f"k@{0.5 + 0.1 * i:.1f}" for i in range(6))
    assert graph.set_parameters({"robust_parameters": copies, "duration": "auto", "effort_limit": 2.5,
                                 "solve_timeout": 0.2})[0]
    ok, msg = graph.plan(timeout=30.0)
    assert not ok and "over the time budget: no plan after 0.2 s (solve_timeout)" in msg, msg
    assert graph.set_parameters({"robust_parameters": "", "duration": "2.0", "solve_timeout": 300.0})[0]
    ok, msg = graph.plan(timeout=60.0)  # a new solve process
    assert ok, msg


def test_a_solve_over_its_memory_budget_fails_cleanly(graph):
    # eight plant copies in a short move: the collocation mesh of 72 states grows far beyond 600 MiB of
    # address space (the minimum-time search no longer does: its switching times are a small problem)
    terms = ",".join(f"k@{0.5 + 0.1 * i:.1f}" for i in range(8))
    # (its symbolic derivation alone may run long without reaching the memory budget: the time budget then ends it)
    assert graph.set_parameters({"robust_parameters": terms, "duration": "4.0", "effort_limit": 0.0,
                                 "solve_memory_limit": 600, "solve_timeout": 45.0})[0]
    ok, msg = graph.plan(timeout=120.0)
    assert not ok and ("over the memory budget of 600 MiB" in msg or "over the time budget" in msg), msg
    assert graph.set_parameters({"robust_parameters": "", "duration": "2.0", "solve_memory_limit": 4096,
                                 "solve_timeout": 300.0})[0]
    ok, msg = graph.plan(timeout=60.0)
    assert ok, msg


def _residual(graph, mode, robust, duration):
    req_ok = graph._call(graph.plant_params, __import__("rcl_interfaces.srv", fromlist=["x"])
                         .SetParametersAtomically.Request(parameters=[
                             __import__("robust_planner.ros.client", fromlist=["x"]).parameter_msg("mode", mode)]),
                         10.0).result.successful
    assert req_ok
    graph._call(graph.reset, Trigger.Request(), 10.0)
    count = len(graph.reports)
    ok, message, _ = _plan(graph, robust_parameters=robust, duration=duration)
    assert ok, message
    return graph.wait_report(count + 1, timeout=60.0)


def test_a_plant_starved_of_cpu_for_less_than_the_lease_loses_no_report(graph):
    """The plant is stopped (SIGSTOP) for 2 s just before its settle window ends, so that it publishes its
    report on resumption: it stays in the graph throughout and the report arrives. (With the former 0.8 s
    lease, the plant was taken for gone and the report, published before the re-match, was lost.)"""
    import signal

    from rcl_interfaces.srv import SetParametersAtomically

    from robust_planner.ros.client import parameter_msg

    lease, announce = participant_lease()
    stall = 2.0
    assert announce < 0.8 < stall < lease - 0.5  # longer than the old lease, well within the current one

    def plant_param(name, value):
        req = SetParametersAtomically.Request(parameters=[parameter_msg(name, value)])
        assert graph._call(graph.plant_params, req, 10.0).result.successful

    samples: list[tuple[float, float]] = []  # (stamp s, effort) of /joint_states
    sub = graph.node.create_subscription(JointState, "/joint_states", lambda m: samples.append(
        (m.header.stamp.sec + m.header.stamp.nanosec * 1e-9, m.effort[0])), 100)
    plant = graph.procs[1]
    plant_param("max_real_time_factor", 1.0)  # the move at the pace of the wall clock: the stop lands in time
    try:
        plant_param("mode", "torque")
        graph._call(graph.reset, Trigger.Request(), 10.0)
        count = len(graph.reports)
        ok, message, _ = _plan(graph, robust_parameters="", duration="2.0")
        assert ok, message
        assert wait_for(lambda: any(e != 0.0 for _, e in samples), 30.0)
        started = next(t for t, e in samples if e != 0.0)
        due = started + 2.0 + 4.0  # tf + the fixture's settle_time: the report's plant time
        assert wait_for(lambda: samples[-1][0] >= due - 0.15, 30.0)
        plant.send_signal(signal.SIGSTOP)
        try:
            gone = 0
            end = time.monotonic() + stall
            while time.monotonic() < end:  # the stall itself (the stimulus), watching the graph meanwhile
                gone += graph.node.count_publishers("/joint_states") == 0
                time.sleep(0.05)
        finally:
            plant.send_signal(signal.SIGCONT)
        assert len(graph.reports) == count  # stopped before its report
        report = graph.wait_report(count + 1, timeout=30.0)
        assert gone == 0
        assert float(report["duration"]) == pytest.approx(2.0)
    finally:
        plant.send_signal(signal.SIGCONT)
        plant_param("max_real_time_factor", 0.0)
        graph.node.destroy_subscription(sub)


@pytest.mark.parametrize("mode", ["torque", "position"])
def test_robust_plan_leaves_less_vibration_on_a_k_1_3_plant(graph, mode):
    nominal = _residual(graph, mode, "", "2.0")
    robust = _residual(graph, mode, "k", "3.75")
    assert robust["mode"] == mode
    assert float(robust["peak_to_peak.link"]) < float(nominal["peak_to_peak.link"]) / 2
    assert float(robust["residual_energy"]) < float(nominal["residual_energy"]) / 4


def test_goal_topic_plans_from_measured_state(graph):
    assert graph.set_parameters({"robust_parameters": "", "duration": "2.0"})[0]
    graph._call(graph.reset, Trigger.Request(), 10.0)
    pub = graph.node.create_publisher(JointState, "/planner_node/goal", 10)
    n = len(graph.received)
    assert wait_for(lambda: pub.get_subscription_count() > 0)
    pub.publish(JointState(name=["nope"], position=[0.0]))
    assert wait_for(lambda: "~/goal rejected: unknown joint names ['nope']" in (graph.logs / "planner.log").read_text())
    pub.publish(JointState(name=["motor", "link"], position=[0.05, 0.05]))
    new = _received_through(graph, n, lambda m: m.points[-1].positions[0] == pytest.approx(0.05))
    assert len(new) == 1  # the rejected goal planned nothing


def _rss_kb(pid):
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    return 0


def test_load_four_clients_fifty_requests(graph):
    """4 clients x 50 ~/plan calls at once: every call gets its plan (queued, first come first served)."""
    assert graph.set_parameters({"robust_parameters": "", "duration": "2.0", "effort_limit": 0.0})[0]
    pid = graph.procs[0].pid
    answers, lock = {i: [] for i in range(4)}, threading.Lock()
    rss_start = _rss_kb(pid)
    from robust_planner.ros.client import PlannerClient

    def client(i):
        c = PlannerClient()  # a client (a node) of its own, as four users would have
        try:
            for _ in range(50):
                ok, msg = c.plan(timeout=120.0)
                with lock:
                    answers[i].append((ok, msg))
        finally:
            c.close()

    threads = [threading.Thread(target=client, args=(i,)) for i in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(300)
    served = {i: sum(ok for ok, _ in a) for i, a in answers.items()}
    refused = [m for a in answers.values() for ok, m in a if not ok]
    assert served == {0: 50, 1: 50, 2: 50, 3: 50}, (served, refused[:3])
    assert graph.procs[0].poll() is None
    rss_end = _rss_kb(pid)
    assert rss_end - rss_start < 100_000, f"planner RSS grew by {(rss_end - rss_start) / 1024:.0f} MiB"
    assert graph.set_parameters({"effort_limit": 2.5})[0]


@pytest.mark.parametrize(
    "sets, rc, text",
    [
        (["robust_parameters=k", "duration=3.75"], 0, "robust to k, tf=3.75 s"),
        (["robust_parameters=k@0.7,k@1.3", "duration=6.0"], 0, "robust to k@0.7,k@1.3, tf=6 s"),
        (["robust_parameters=k^2", "duration=6.0"], 0, "robust to k^2, tf=6 s"),
        (["duration=-2"], 2, "parameters rejected: duration must be finite and > 0"),
        (["effort_limit=0.05", "robust_parameters=", "duration=2.0"], 1, "plan failed"),
        (["bogus=1", "duration=2.0"], 2, "'bogus': not a planner_node parameter (parameters: model,"),
        (["model_parameters.zzz=1"], 2, "/planner_node has no parameter(s) model_parameters.zzz (its parameters: duration,"),
        (["queue_depth=0"], 2, "Parameter queue_depth out of range. Min: 1"),
    ],
)
def test_call_plan_client_command(graph, sets, rc, text):
    import subprocess
    import sys

    args = [sys.executable, "-m", "robust_planner.cli", "call", "plan"]
    for s in sets:
        args += ["--set", s]
    proc = subprocess.run(args, capture_output=True, text=True, timeout=120, env=dict(os.environ))
    assert proc.returncode == rc, proc.stdout + proc.stderr
    assert text in proc.stdout + proc.stderr
    assert graph.set_parameters({"effort_limit": 2.5})[0]


def test_duration_accepts_a_number_too(graph):
    ok, reason = graph.set_parameters({"duration": 2.5})
    assert ok, reason
    ok, message = graph.plan()
    assert ok and "tf=2.5 s" in message
    assert graph.set_parameters({"duration": "2.0"})[0]


def test_plans_start_from_the_measured_state(graph):
    """start_from=measured: the plan's first point is the plant's measured (vibrating) state, with no reset."""
    states: list = []
    graph.node.create_subscription(JointState, "/joint_states", states.append, 100)
    from rcl_interfaces.srv import SetParametersAtomically
    from robust_planner.ros.client import parameter_msg
    assert graph._call(graph.plant_params, SetParametersAtomically.Request(parameters=[
        parameter_msg("mode", "torque")]), 10.0).result.successful  # undamped: it keeps vibrating after a move
    ok, reason = graph.set_parameters({"start_from": "measured", "robust_parameters": "", "duration": "2.0",
                                       "goal_positions": [0.0], "max_state_age": 0.5})
    assert ok, reason
    graph._call(graph.reset, Trigger.Request(), 10.0)
    n0 = len(states)
    assert wait_for(lambda: len(states) > n0 + 3 and all(
        abs(p - 0.1) < 1e-12 for m in states[-3:] for p in m.position))  # the planner sees the reset too
    count = len(graph.reports)
    ok, message = graph.plan()
    assert ok and "from the measured state" in message, message
    graph.wait_report(count + 1, timeout=60.0)  # the k = 1.3 plant now vibrates around 0
    ok, reason = graph.set_parameters({"robust_parameters": "k", "duration": "3.75", "goal_positions": [0.1]})
    assert ok, reason
    n = len(graph.received)
    ok, message = graph.plan()
    assert ok and "from the measured state" in message, message
    assert wait_for(lambda: len(graph.received) > n)
    first = graph.received[-1].points[0]
    assert abs(first.positions[0]) < 0.05 and abs(first.velocities[0]) > 1e-4  # where the plant was, moving
    assert graph.received[-1].points[-1].positions[0] == pytest.approx(0.1)
    ok, reason = graph.set_parameters({"start_from": "sideways"})
    assert not ok and "start_from must be 'measured' or 'parameter'" in reason
    assert graph.set_parameters({"start_from": "parameter", "max_state_age": 0.5, "goal_positions": [0.0]})[0]


def _bad_trajectory(kind):
    from builtin_interfaces.msg import Duration
    from trajectory_msgs.msg import JointTrajectoryPoint

    msg = JointTrajectory(joint_names=["motor"])
    for k in range(3):
        msg.points.append(JointTrajectoryPoint(positions=[0.1], velocities=[0.0], effort=[0.5],
                                               time_from_start=Duration(sec=k)))
    if kind == "empty positions":
        msg.points[1].positions = []
    elif kind == "nan effort":
        msg.points[1].effort = [float("nan")]
    elif kind == "huge effort":
        msg.points[1].effort = [1e308]
    elif kind == "times":
        msg.points[2].time_from_start = Duration(sec=1)
    elif kind == "one point":
        msg.points = msg.points[:1]
    return msg


@pytest.mark.parametrize("kind, reason", [
    ("empty positions", "one entry per joint"),
    ("nan effort", "non-finite"),
    ("huge effort", "exceeds the plant's max_effort"),
    ("times", "increase strictly"),
    ("one point", "2 to 100000 points"),
])
def test_plant_rejects_a_rogue_trajectory_with_a_reason_and_keeps_its_state(graph, kind, reason):
    from diagnostic_msgs.msg import DiagnosticArray

    rejected: list = []
    states: list = []
    graph.node.create_subscription(DiagnosticArray, "/diagnostics", lambda m: rejected.extend(
        s.message for s in m.status if s.name == "plant_node: trajectory rejected"), 10)
    graph.node.create_subscription(JointState, "/joint_states", states.append, 100)
    pub = graph.node.create_publisher(JointTrajectory, "/planner_node/joint_trajectory", QOS)
    assert wait_for(lambda: pub.get_subscription_count() > 0 and graph.node.count_publishers("/diagnostics") >= 2)
    assert wait_for(lambda: len(states) > 0)
    pub.publish(_bad_trajectory(kind))
    assert wait_for(lambda: any(reason in r for r in rejected), 30.0), rejected
    n = len(states)
    assert wait_for(lambda: len(states) > n + 2)
    assert all(np.isfinite(states[-1].position)) and all(np.isfinite(states[-1].velocity))
    graph.node.destroy_publisher(pub)


STUCK_NODE = """
import time
from rclpy.node import Node
from robust_planner.ros.common import run_node
class Stuck(Node):
    def __init__(self):
        super().__init__("stuck_teardown")
        print("ready", flush=True)
    def destroy_node(self):
        time.sleep(60)  # a teardown that never ends
run_node(Stuck)
"""


@pytest.mark.parametrize("node, args, match", [
    ("plant_node", ["-p", "start_positions:=[.nan]"], "start_positions must be finite"),
    ("plant_node", ["-p", "mode:=bogus"], "invalid parameters: mode must be 'position' or 'torque', got 'bogus'"),
    ("plant_node", ["-p", "max_effort:=-1"], r"invalid parameters: max_effort must be in \[0, 1e\+09\].*got -1"),
    ("plant_node", ["-p", "kp:=fast"], "invalid parameters: kp must be a number, got 'fast'"),
    ("plant_node", ["-p", "joint_names:=[a]"], "joint_names must be 2 distinct names"),
    ("plant_node", ["-p", "model_parameters.k:=.nan"], "parameter k must be finite and > 0"),
    ("plant_node", ["-p", "model:=/no/such/model.py"], "no/such/model.py"),
    ("planner_node", ["-p", "duration:=-1"], "duration must be finite and > 0 s, got -1"),
    ("planner_node", ["-p", "queue_depth:=0"], "bad parameter: .*queue_depth out of range. Min: 1"),
    ("planner_node", ["-p", "solve_timeout:=.nan"], "bad parameter: .*solve_timeout out of range"),
    ("planner_node", ["-p", "solve_memory_limit:=10"], "solve_memory_limit out of range. Min: 512"),
    ("planner_node", ["-p", "model:=nope"], "unknown model 'nope'"),
    ("planner_node", ["-p", "robust_parameters:=zzz"], "has no parameter 'zzz'"),
    ("planner_node", ["-p", "sample_period:=1e-9"], "bad parameter: .*sample_period out of range"),
    ("recorder_node", ["-p", "output:=/proc/version/bag"], "cannot create its folder"),
    ("recorder_node", ["-p", "chunk_size:=1"], "bad parameter: .*chunk_size out of range"),
])
def test_bad_node_parameters_at_start_are_one_line(tmp_path, node, args, match):
    import re
    import subprocess
    import sys

    from robust_planner.ros.launcher import ros_env

    res = subprocess.run([sys.executable, "-m", f"robust_planner.ros.{node}", "--ros-args", *args],
                         capture_output=True, text=True, env=ros_env(DOMAIN), timeout=60)
    # the node's first log line (domain, discovery, model) may come first; the error is one line of its own
    lines = [x for x in res.stderr.splitlines() if x.strip() and not x.startswith("[INFO]")]
    assert res.returncode == 1 and len(lines) == 1 and re.search(match, lines[0]), res.stderr
    assert "Traceback" not in res.stderr + res.stdout


def test_a_stuck_teardown_still_ends_the_process_after_sigterm(tmp_path):
    import signal
    import subprocess
    import sys

    from robust_planner.ros.common import CLEANUP_TIMEOUT
    from robust_planner.ros.launcher import ros_env

    log = tmp_path / "stuck.log"
    with open(log, "w") as fh:
        proc = subprocess.Popen([sys.executable, "-c", STUCK_NODE], env=ros_env(DOMAIN), stdout=fh,
                                stderr=subprocess.STDOUT)
    assert wait_for(lambda: "ready" in log.read_text(), 60.0)
    t0 = time.monotonic()
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(CLEANUP_TIMEOUT + 10.0) == 0
    assert time.monotonic() - t0 < CLEANUP_TIMEOUT + 5.0
    assert "teardown took over" in log.read_text()


@pytest.mark.parametrize("sig", ["SIGTERM", "SIGKILL"])
def test_a_node_stopped_mid_solve_ends_at_once_and_the_call_notices(tmp_path, sig):
    """SIGTERM during a long solve: the node exits within a second (the solve process is killed). SIGTERM or
    SIGKILL: the client's pending call ends within the node's DDS lease from the project's Fast DDS profile
    (SIGTERM: at its goodbye, at once), not at its timeout."""
    import signal

    from robust_planner.ros.client import PlannerClient

    node = start_node("planner_node", ["--params-file", str(CONFIG), "-p", "start_from:=parameter",
                                       "-p", "effort_limit:=2.5", "-p", "duration:=auto",
                                       "-p", "robust_parameters:=k@0.7,k@1.3,k", "-r", f"__node:=stopped_{sig.lower()}"],
                      DOMAIN, tmp_path / "planner.log")
    client = PlannerClient(f"/stopped_{sig.lower()}")  # not the module's planner_node
    try:
        assert client._plan.wait_for_service(timeout_sec=60.0)
        result: dict = {}

        def call():
            try:
                result["answer"] = client.plan(timeout=120.0)
            except Exception as exc:  # noqa: BLE001 - whatever ends the call, it must end
                result["error"] = f"{type(exc).__name__}: {exc}"

        # the solve process has loaded the core and waits (so the kill below lands in a solve)
        assert wait_for(lambda: children(node.pid) and running_child(node.pid) is None, 30.0)
        workers = children(node.pid)
        th = threading.Thread(target=call)
        th.start()
        log = tmp_path / "planner.log"
        # the request has reached the node (the solve process is busy with it); the search takes seconds
        assert wait_for(lambda: running_child(node.pid), 30.0)
        stopped = time.monotonic()
        node.send_signal(getattr(signal, sig))
        code = node.wait(10)
        exit_s = time.monotonic() - stopped
        th.join(30.0)
        noticed_s = time.monotonic() - stopped
        assert not th.is_alive() and "error" in result, (result, log.read_text()[-2000:])
        assert "went away" in result["error"], result
        if sig == "SIGTERM":
            assert code == 0 and exit_s < 1.0, (code, exit_s)
        lease, _ = participant_lease()
        assert noticed_s < (1.5 if sig == "SIGTERM" else lease + 1.5), (exit_s, noticed_s)
        print(f"{sig}: node exited after {exit_s:.3f} s, the call noticed after {noticed_s:.3f} s")
        assert wait_for(lambda: not any(os.path.exists(f"/proc/{w}") for w in workers), 5.0)  # no orphan solve
    finally:
        client.close()
        stop_all([node])


INT_PARAMS = """
plant_node:
  ros__parameters:
    kp: 400
    settle_time: 2
/**:
  ros__parameters:
    model: flexible_joint
    model_parameters: {J1: 1, J2: 1, k: 2}
"""


@pytest.mark.parametrize("node, args, expected", [
    # integers where doubles are declared: on the command line and in a params file (one file, every node)
    ("planner_node", ["-p", "effort_limit:=2", "-p", "model_parameters.k:=2", "-p", "duration:=3"],
     "ready: model flexible_joint, nominal, duration 3.0"),
    ("plant_node", ["-p", "model_parameters.k:=2", "-p", "kp:=400", "-p", "start_positions:=[1]"],
     "plant flexible_joint {'J1': 1.0, 'J2': 1.0, 'k': 2.0} in position mode"),
    ("plant_node", ["--params-file", "{file}"], "plant flexible_joint {'J1': 1.0, 'J2': 1.0, 'k': 2.0} in position mode"),
    ("planner_node", ["--params-file", "{file}"], "ready: model flexible_joint, nominal, duration 2.0"),
])
def test_a_double_accepts_an_integer_at_start(tmp_path, node, args, expected):
    file = tmp_path / "all_nodes.yaml"
    file.write_text(INT_PARAMS.replace("plant_node:", "int_plant:"))
    log = tmp_path / f"{node}.log"
    # names of their own: a second /planner_node beside the module's graph would answer its clients too
    name = {"planner_node": "int_planner", "plant_node": "int_plant"}[node]
    proc = start_node(node, [a.format(file=file) for a in args] + ["-r", f"__node:={name}"], DOMAIN, log)
    try:
        assert wait_for(lambda: expected in log.read_text() or proc.poll() is not None, 60)
        assert expected in log.read_text(), log.read_text()
    finally:
        assert stop_all([proc]) == [0], log.read_text()


_STORM_CHOICES = {"duration": ["2.0", "3.0", "-1", "auto"], "effort_limit": [0.0, 2.5, -1.0],
                  "queue_depth": [1, 2, 4, 16, 0], "solve_memory_limit": [600, 1024, 4096, 10],
                  "solve_timeout": [0.1, 20.0, 20.0, 20.0], "robust_parameters": ["", "k", "zzz"],
                  "sample_period": [0.004, 0.01]}


def _parameter_storm(rng, stop, changes):
    """Up to 2000 parameter sets of two random names each (valid and rejected), counted in ``changes``."""
    from robust_planner.ros.client import PlannerClient

    c = PlannerClient()
    try:
        for _ in range(2000):
            if stop.is_set():
                break
            values = {name: rng.choice(_STORM_CHOICES[name]) for name in rng.sample(sorted(_STORM_CHOICES), 2)}
            ok, _ = c.set_parameters(values, timeout=30.0)
            changes["ok" if ok else "rejected"] += 1
    finally:
        c.close()


def _plan_calls(answers, lock):
    """Ten ~/plan calls, each answer (ok or None when it timed out, message, seconds) appended to ``answers``."""
    from robust_planner.ros.client import PlannerClient

    c = PlannerClient()
    try:
        for _ in range(10):
            t0 = time.monotonic()
            try:
                ok, msg = c.plan(timeout=20.0 + 30.0)  # the solve budget, and a margin
            except TimeoutError as exc:
                ok, msg = None, str(exc)
            with lock:
                answers.append((ok, msg, time.monotonic() - t0))
    finally:
        c.close()


def test_every_plan_call_is_answered_during_parameter_changes(graph):
    """50 ~/plan calls from 5 clients while another changes parameters 2000 times (valid sets and rejected
    ones, budgets and queue depth included): every call is answered (plan, failure or busy) within its solve
    budget plus a margin, and the node keeps serving afterwards."""
    import random

    assert graph.set_parameters({"robust_parameters": "", "duration": "2.0", "effort_limit": 0.0,
                                 "solve_timeout": 20.0})[0]
    stop = threading.Event()
    changes = {"ok": 0, "rejected": 0}
    answers, lock = [], threading.Lock()

    def storm():
        _parameter_storm(random.Random(7), stop, changes)

    def caller():
        _plan_calls(answers, lock)

    threads = [threading.Thread(target=storm)] + [threading.Thread(target=caller) for _ in range(5)]
    for t in threads:
        t.start()
    for t in threads[1:]:
        t.join(600)
    stop.set()
    threads[0].join(120)
    unanswered = [a for a in answers if a[0] is None]
    counts = {"plan": sum(a[0] is True for a in answers),
              "busy": sum(a[0] is False and a[1].startswith("busy:") for a in answers),
              "failed": sum(a[0] is False and not a[1].startswith("busy:") for a in answers)}
    print(f"calls {len(answers)}: {counts}, unanswered {len(unanswered)}; parameter sets {changes}")
    assert len(answers) == 50 and unanswered == [], unanswered[:3]
    assert changes["ok"] > 0 and changes["rejected"] > 0
    assert graph.set_parameters({"robust_parameters": "", "duration": "2.0", "effort_limit": 2.5,
                                 "queue_depth": 16, "solve_memory_limit": 4096, "solve_timeout": 300.0,
                                 "sample_period": 0.004})[0]
    ok, msg = graph.plan(timeout=60.0)
    assert ok, msg


@pytest.mark.parametrize("values, reason", [
    ({"goal_positions": [1e308]}, r"goal_positions must be within \+-1e\+06"),
    ({"start_positions": [-2e6]}, r"start_positions must be within \+-1e\+06"),
    ({"duration": 1e-300}, "duration must be at least one sample_period"),
    ({"duration": "1e-300"}, "duration must be at least one sample_period"),
    ({"sample_period": 0.5, "duration": "0.1"}, "duration must be at least one sample_period"),
])
def test_nonsense_node_values_are_refused_with_the_range(graph, values, reason):
    import re

    ok, why = graph.set_parameters(values)
    assert not ok and re.search(reason, why), why


def test_a_goal_naming_a_joint_twice_is_refused(graph):
    from rcl_interfaces.msg import Log

    logs: list[str] = []
    sub = graph.node.create_subscription(Log, "/rosout", lambda m: logs.append(m.msg), 100)
    pub = graph.node.create_publisher(JointState, "/planner_node/goal", 10)
    try:
        assert wait_for(lambda: pub.get_subscription_count() > 0, 30)
        n = len(graph.received)
        pub.publish(JointState(name=["motor", "motor"], position=[0.0, 0.05]))
        assert wait_for(lambda: any("~/goal rejected: joint(s) motor named more than once" in m for m in logs), 30), logs
        assert len(graph.received) == n  # nothing planned
    finally:
        graph.node.destroy_publisher(pub)
        graph.node.destroy_subscription(sub)
