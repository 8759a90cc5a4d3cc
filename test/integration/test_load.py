"""Load at the nodes: bursts of callers, goal bursts and faults, counted by what the clients receive.

Real nodes over DDS (loopback, the session's own domain), started as ``ros2 run`` starts them and with their
defaults; client nodes many in one process (:func:`robust_planner.ros.load.burst`) and one per process
(``python -m robust_planner.ros.load --wait-go``); real signals. Every wait is on a condition.
"""
import json
import os
import signal
import subprocess
import sys
import threading
import time

import pytest

from conftest import call_service, running_child, wait_for

pytestmark = pytest.mark.integration

rclpy = pytest.importorskip("rclpy")

from rcl_interfaces.msg import ParameterValue  # noqa: E402
from rcl_interfaces.srv import GetParameters, SetParametersAtomically  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_srvs.srv import Trigger  # noqa: E402
from trajectory_msgs.msg import JointTrajectory  # noqa: E402

from robust_planner.ros.client import PlannerClient, parameter_msg  # noqa: E402
from robust_planner.ros.launcher import ros_env, start_node, stop_all  # noqa: E402
from robust_planner.ros.load import Target, burst  # noqa: E402
from robust_planner.ros.qos import SERVICE_QOS  # noqa: E402

DOMAIN = int(os.environ["ROS_DOMAIN_ID"])
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
SLOW = {"robust_parameters": "k^2", "duration": "auto", "effort_limit": 1.0}  # a duration search: ~3 s a solve
"""A slow request: second-order robust, shortest duration under a tight effort limit."""


def _busy_text(depth):
    return f"busy: {depth} requests wait behind the one being solved (queue_depth {depth})"


@pytest.fixture(scope="module")
def cell(tmp_path_factory):
    """planner_node and plant_node with their defaults (start from the measured state), and a client."""
    logs = tmp_path_factory.mktemp("load")
    procs = [start_node("planner_node", [], DOMAIN, logs / "planner.log"),
             start_node("plant_node", [], DOMAIN, logs / "plant.log")]
    client = PlannerClient()
    client.logs, client.procs = logs, procs
    assert client._params.wait_for_service(timeout_sec=60.0), (logs / "planner.log").read_text()
    ok, message = client.plan(60.0)  # the plant's /joint_states is there, the planner plans from it
    assert ok and "from the measured state" in message, message
    yield client
    client.close()
    codes = stop_all(procs)
    assert codes == [0, 0], f"nodes did not stop cleanly on SIGTERM: {codes}"
    for name in ("planner.log", "plant.log"):
        assert "Traceback" not in (logs / name).read_text(), name


def _check_split(result, total, depth=16):
    """Every request answered, planned or busy; the first ``depth`` + 1 always planned; busy the documented text."""
    c = result.counts
    assert result.success, result.message
    assert c["ok"] + c["busy"] == total and c["refused"] == 0, result.message
    assert c["ok"] >= depth + 1, result.message  # the queue cannot be full before depth + 1 were accepted
    assert all(a.message.startswith(_busy_text(depth)) for a in result.answers if a.kind == "busy"), \
        {a.message for a in result.answers if a.kind == "busy"}


@pytest.fixture
def cpu_load():
    """Both cores kept busy by two spinning processes while the test runs."""
    hogs = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(2)]
    yield
    for h in hogs:
        h.kill()
        h.wait()


def test_forty_client_nodes_in_one_process_under_cpu_load_all_answered(cell, cpu_load):
    result = burst(nodes=40, calls=1, timeout=120.0, target=Target(qos=SERVICE_QOS))
    _check_split(result, 40)
    assert len({a.node for a in result.answers}) == 40


def test_two_hundred_calls_from_fifty_nodes_all_answered(cell):
    result = burst(nodes=50, calls=4, timeout=120.0, target=Target(qos=SERVICE_QOS))
    _check_split(result, 200)
    busy = [a.latency for a in result.answers if a.kind == "busy"]
    planned = sorted(a.latency for a in result.answers if a.kind == "ok")
    assert busy and max(busy) < planned[-1], "a busy answer comes at once, before the last plan"


def _await_ready(procs, timeout):
    """The processes of ``procs`` that printed ``ready`` within ``timeout`` s (the others are still starting)."""
    ready = []

    def read(p):
        # Fast DDS logs to stdout too (a stale shared-memory port, for instance): read up to the word
        for line in iter(p.stdout.readline, ""):
            if line.strip() == "ready":
                ready.append(p)
                return

    for p in procs:
        threading.Thread(target=read, args=(p,), daemon=True).start()
    wait_for(lambda: len(ready) == len(procs) or any(p.poll() is not None for p in procs), timeout)
    return list(ready)


def _start_ready(start, n, timeout=150.0, replacements=8, batch=10):
    """``n`` processes of ``start()``, every one ready (``load --wait-go`` printed ``ready``), started ``batch``
    at a time (the next batch once this one is ready: forty DDS participants discovering each other at once
    on two cores took over a minute on a slow day).

    A process that is not ready in time has made no call yet: it is stuck creating its DDS endpoints (seen
    once in 40 under CI load, inside Fast DDS's ``create_service``), or it gave up waiting to discover the
    service (exit 2, before any call). Its Python stacks go to the test's output, and a fresh process takes its
    place, at most ``replacements`` times; the burst still comes from ``n`` client processes and every one of
    its calls is counted."""
    procs = []
    for first in range(0, n, batch):
        pending = [start() for _ in range(min(batch, n - first))]
        while pending:
            ready = _await_ready(pending, timeout)
            late = [p for p in pending if p not in ready]
            procs += ready
            if late:
                _dump_stacks_and_kill(late)
                stuck = [(p.returncode, p.stderr.read()[-2000:]) for p in late]
                if len(late) > replacements or not all(_before_any_call(code, err) for code, err in stuck):
                    for p in procs:
                        p.kill()
                    raise AssertionError(f"{len(late)} of {n} never ready: {stuck[:2]!r}")
                replacements -= len(late)
                print(f"{len(late)} load process(es) stuck before any call, replaced: {stuck!r}", file=sys.stderr)
            pending = [start() for _ in late]
    return procs


def _before_any_call(code, err):
    """A load process that ended before calling: killed while stuck, or given up discovering the service."""
    return code in (-9, None) or (code == 2 and "not seen by every client node" in err)


def _dump_stacks_and_kill(procs):
    """SIGUSR1 (``load`` dumps its Python stacks on stderr, faulthandler), then SIGKILL, and wait."""
    for p in procs:
        p.send_signal(signal.SIGUSR1)
    time.sleep(1.0)  # the handler writes the dump; nothing to wait on from outside, and the kill follows anyway
    for p in procs:
        p.kill()
        p.wait()


def _communicate(p, timeout):
    """``p.communicate``; a process still running after ``timeout`` s dumps its Python stacks (SIGUSR1) first."""
    try:
        return p.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        _dump_stacks_and_kill([p])
        out, err = p.communicate()
        raise AssertionError(f"a load process did not end within {timeout:g} s: {out[-500:]!r} {err[-3000:]}") from None


def _tail(path, chars=3000):
    """The end of a node's log, for a failure's message."""
    return path.read_text(errors="replace")[-chars:] if path.exists() else f"(no {path})"


ISOLATED = DOMAIN + 100 if DOMAIN < 132 else DOMAIN - 100
"""A domain of the forty-process test's own: forty participants that start and vanish at once leave nothing
behind for the other tests (and this test process takes no part in it)."""


def test_forty_client_processes_all_answered(tmp_path):
    """Forty client processes, a planner and a plant of their own, on a domain of their own; the test process
    only starts them and reads what each client received."""
    nodes = [start_node("planner_node", [], ISOLATED, tmp_path / "planner.log"),
             start_node("plant_node", [], ISOLATED, tmp_path / "plant.log")]
    load = [sys.executable, "-m", "robust_planner.ros.load", "--nodes", "1", "--json"]
    try:
        def planned():  # the planner is up and has heard the plant: one call planned
            out = subprocess.run(load + ["--timeout", "30"], env=ros_env(ISOLATED), capture_output=True, text=True,
                                 timeout=120)
            return '"ok": 1' in out.stdout

        assert wait_for(planned, 180), (tmp_path / "planner.log").read_text()

        def start():
            return subprocess.Popen(load + ["--wait-go", "--timeout", "120"], env=ros_env(ISOLATED),
                                    stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)

        procs = _start_ready(start, 40)
        try:
            for p in procs:  # all released at once
                p.stdin.write("go\n")
                p.stdin.flush()
            outs = [_communicate(p, 180.0) for p in procs]
        finally:
            for p in procs:
                if p.poll() is None:
                    p.kill()
    finally:
        stop_all(nodes)
    results = [json.loads(next(x for x in reversed(out.splitlines()) if x.startswith("{"))) for out, _ in outs]
    counts = {k: sum(r["counts"][k] for r in results) for k in ("ok", "busy", "refused", "unanswered")}
    odd = [a["message"] for r in results for a in r["answers"] if a["kind"] in ("refused", "unanswered")]
    assert counts["unanswered"] == 0 and counts["refused"] == 0, (counts, odd[:5], _tail(tmp_path / "planner.log"))
    assert counts["ok"] + counts["busy"] == 40 and counts["ok"] >= 17, counts
    failed = [(p.returncode, err[-1500:]) for p, (_, err) in zip(procs, outs) if p.returncode != 0]
    assert not failed, failed


@pytest.fixture
def slow_planner(tmp_path):
    """A planner with ``queue_depth`` 2, planning from ``start_positions``, set to the slow request."""
    log = tmp_path / "slow.log"
    proc = start_node("planner_node", ["-r", "__node:=slow_planner", "-p", "queue_depth:=2",
                                       "-p", "start_from:=parameter", "-p", "start_positions:=[0.5]"], DOMAIN, log)
    client = PlannerClient("/slow_planner")
    client.log, client.proc = log, proc
    assert client._params.wait_for_service(timeout_sec=60.0), log.read_text()
    ok, why = client.set_parameters(SLOW)
    assert ok, why
    yield client
    client.close()
    assert stop_all([proc]) == [0], log.read_text()
    assert "Traceback" not in log.read_text()


def test_queue_contract_depth_plus_one_planned_in_turn_the_next_busy_at_once(slow_planner):
    depth = 2
    result = burst(nodes=depth + 2, calls=1, timeout=120.0, target=Target("/slow_planner/plan", qos=SERVICE_QOS))
    assert result.success, result.message
    c = result.counts
    assert (c["ok"], c["busy"], c["refused"]) == (depth + 1, 1, 0), result.message
    planned = sorted(a.latency for a in result.answers if a.kind == "ok")
    (busy,) = [a for a in result.answers if a.kind == "busy"]
    assert busy.message.startswith(_busy_text(depth)), busy.message
    assert busy.latency < planned[0], f"busy after {busy.latency:.2f} s, the first plan after {planned[0]:.2f} s"
    # in turn: answered in the order they were solved (plan ids "<session>-<n>" count the node's plans)
    numbers = [int(a.message.split()[1].rsplit("-", 1)[1]) for a in sorted(
        (a for a in result.answers if a.kind == "ok"), key=lambda a: a.latency)]
    assert numbers == list(range(numbers[0], numbers[0] + depth + 1)), numbers


def test_a_solve_process_killed_mid_solve_answers_that_request_and_serves_the_next(slow_planner):
    fut = slow_planner._plan.call_async(Trigger.Request())
    pid = slow_planner.proc.pid
    assert wait_for(lambda: running_child(pid) or fut.done(), 60.0)
    victim = running_child(pid)
    assert not fut.done() and victim, fut.result().message if fut.done() else "the solve ended meanwhile"
    os.kill(victim, signal.SIGKILL)
    assert wait_for(fut.done, 30.0), "the request was not answered after its solve process died"
    res = fut.result()
    assert not res.success and "the solve process died (SIGKILL)" in res.message, res.message
    assert slow_planner.set_parameters({"robust_parameters": "", "duration": "2.0", "effort_limit": 0.0})[0]
    ok, message = slow_planner.plan(60.0)
    assert ok, message


def test_a_client_that_disappears_mid_call_costs_nothing(slow_planner):
    cmd = [sys.executable, "-m", "robust_planner.ros.load", "--nodes", "2", "--service", "/slow_planner/plan"]
    caller = subprocess.Popen(cmd, env=ros_env(DOMAIN), stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    log = slow_planner.log
    assert wait_for(lambda: running_child(slow_planner.proc.pid) or caller.poll() is not None, 60.0)
    assert caller.poll() is None, caller.stdout.read()
    caller.kill()  # SIGKILL mid-call: no goodbye to DDS
    caller.wait()
    ok, message = slow_planner.plan(120.0)  # served after the orphaned requests, which are solved and dropped
    assert ok, message
    served = log.read_text().count("~/plan: plan ")
    assert served == 3, f"{served} plans logged, expected the 2 orphaned and this one"


def test_a_burst_of_goals_the_latest_wins(cell):
    got: list[JointTrajectory] = []
    cell.node.create_subscription(JointTrajectory, "/planner_node/joint_trajectory", got.append, LATCHED)
    assert cell.set_parameters({**SLOW, "goal_positions": [0.5]})[0]
    goals = cell.node.create_publisher(JointState, "/planner_node/goal", 10)
    assert wait_for(lambda: goals.get_subscription_count() >= 1, 30.0)
    fut = cell._plan.call_async(Trigger.Request())  # slow; the goals are planned with the fast settings below
    assert wait_for(lambda: running_child(cell.procs[0].pid) or fut.done(), 60.0)
    assert cell.set_parameters({"robust_parameters": "", "duration": "2.0", "effort_limit": 0.0,
                                "goal_positions": [0.0]})[0]
    targets = [0.01 * (i + 1) for i in range(30)]
    for q in targets:
        goals.publish(JointState(name=["motor"], position=[q]))
    assert not fut.done(), "the plan ended before the goals were all sent: the burst did not meet a busy planner"
    assert wait_for(fut.done, 120.0)
    assert fut.result().success, fut.result().message
    log = cell.logs / "planner.log"
    assert wait_for(lambda: "~/goal: " in log.read_text(), 60.0), log.read_text()[-2000:]
    # the goal plan is published after the ~/plan one; nothing after it (a plan to 0 would follow if queued)
    assert wait_for(lambda: got and got[-1].points[-1].positions[0] == pytest.approx(targets[-1], abs=1e-6), 30.0), \
        [m.points[-1].positions[0] for m in got]
    ok, message = cell.plan(60.0)  # a barrier: the topic delivers in order
    assert ok, message
    assert wait_for(lambda: got[-1].points[-1].positions[0] == pytest.approx(0.0, abs=1e-9), 30.0)
    ends = [round(m.points[-1].positions[0], 6) for m in got]
    assert ends.count(round(targets[-1], 6)) == 1 and not set(ends) & {round(q, 6) for q in targets[:-1]}, ends
    assert log.read_text().count("~/goal: ") == 1
    cell.node.destroy_publisher(goals)


def test_parameter_sets_from_forty_nodes_all_answered(cell):
    periods = [0.001 + 0.0001 * i for i in range(40)]

    def request(i):
        return SetParametersAtomically.Request(parameters=[parameter_msg("sample_period", periods[i])])

    result = burst(nodes=40, timeout=60.0, target=Target("/planner_node/set_parameters_atomically",
                                                         SetParametersAtomically, request, SERVICE_QOS))
    assert result.success and result.counts["ok"] == 40, result.message
    value = _get(cell, "sample_period")
    assert value.double_value in periods  # one of the sets was applied last
    assert cell.set_parameters({"sample_period": 0.004})[0]
    assert _get(cell, "sample_period").double_value == pytest.approx(0.004)


def _get(client, name) -> ParameterValue:
    return call_service(client, GetParameters, "/planner_node/get_parameters", GetParameters.Request(names=[name])
                        ).values[0]


def test_plant_resets_from_forty_nodes_all_answered(cell):
    result = burst(nodes=40, timeout=60.0, target=Target("/plant_node/reset", qos=SERVICE_QOS))
    assert result.success, result.message
    assert result.counts["ok"] + result.counts["refused"] == 40, result.message


def test_lifecycle_services_under_a_burst_all_answered(tmp_path):
    from lifecycle_msgs.msg import Transition, TransitionEvent
    from lifecycle_msgs.srv import ChangeState, GetAvailableStates, GetState

    log = tmp_path / "lifecycle.log"
    proc = start_node("planner_lifecycle_node", ["-r", "__node:=managed_planner"], DOMAIN, log)
    client = PlannerClient("/managed_planner")
    events: list = []
    client.node.create_subscription(TransitionEvent, "/managed_planner/transition_event", events.append, 10)
    try:
        result = burst(nodes=40, timeout=60.0, target=Target("/managed_planner/get_state", GetState, qos=SERVICE_QOS))
        assert result.success and result.counts["ok"] == 40, result.message
        result = burst(nodes=40, timeout=60.0, target=Target("/managed_planner/get_available_states", GetAvailableStates,
                                                             qos=SERVICE_QOS))
        assert result.success and result.counts["ok"] == 40, result.message
        # forty configure requests at once: one succeeds, the rest are answered false (not from inactive)
        result = burst(nodes=40, timeout=120.0, target=Target(
            "/managed_planner/change_state", ChangeState, qos=SERVICE_QOS,
            request=lambda i: ChangeState.Request(transition=Transition(id=Transition.TRANSITION_CONFIGURE))))
        assert result.success, result.message
        assert (result.counts["ok"], result.counts["refused"]) == (1, 39), result.message
        assert wait_for(lambda: any(e.goal_state.label == "inactive" for e in events), 30.0), events
        steps = [(e.start_state.label, e.goal_state.label) for e in events]
        assert steps == [("unconfigured", "configuring"), ("configuring", "inactive")], steps
        assert _state_of(client) == "inactive"  # the node lived through 39 transitions it could not take
    finally:
        client.close()
        codes = stop_all([proc])
    assert codes == [0], log.read_text()
    assert "Traceback" not in log.read_text()


def _state_of(client):
    from lifecycle_msgs.srv import GetState

    return call_service(client, GetState, "/managed_planner/get_state", GetState.Request()).current_state.label


def _plan_once_measured(client):
    """Call ``~/plan`` until it plans: refused while the planner has no fresh measurement (its subscription
    may match the plant later than the test's own does). The successful answer."""
    answers = []
    assert wait_for(lambda: answers.append(client.plan(60.0)) or answers[-1][0], 60.0), answers[-1]
    assert "from the measured state" in answers[-1][1], answers[-1]
    return answers[-1][1]


def test_the_plant_killed_mid_move_leaves_the_planner_serving_from_the_restarted_state(tmp_path):
    logs = tmp_path
    # a cell of its own beside the module's: its own names for the trajectory and the joint states
    planner = start_node("planner_node", ["-r", "__node:=fault_planner", "-p", "joint_states_topic:=/fault/joint_states",
                                          "-r", "/fault_planner/joint_trajectory:=/fault/joint_trajectory"],
                         DOMAIN, logs / "planner.log")
    plant_args = ["-r", "__node:=fault_plant", "-r", "/joint_states:=/fault/joint_states",
                  "-r", "/planner_node/joint_trajectory:=/fault/joint_trajectory"]
    plant = start_node("plant_node", plant_args, DOMAIN, logs / "plant.log")
    client = PlannerClient("/fault_planner")
    got: list[JointTrajectory] = []
    client.node.create_subscription(JointTrajectory, "/fault/joint_trajectory", got.append, LATCHED)
    states: list[JointState] = []
    client.node.create_subscription(JointState, "/fault/joint_states", states.append, 10)
    try:
        assert client._params.wait_for_service(timeout_sec=60.0), (logs / "planner.log").read_text()
        assert client.set_parameters({"duration": "3.0"})[0]
        _plan_once_measured(client)
        # mid-move: the motor has left 0.1 and not reached 0
        assert wait_for(lambda: states and 0.02 < states[-1].position[0] < 0.08, 30.0), states[-1].position
        plant.kill()  # SIGKILL mid-move
        plant.wait()
        n = len(states)
        # answered all along: planned from the last measurement while it is fresh, then refused as stale
        assert wait_for(lambda: client.plan(30.0)[1].startswith("plan refused:"), 30.0)
        plant = start_node("plant_node", [*plant_args, "-p", "start_positions:=[0.3]"], DOMAIN, logs / "plant2.log")
        assert wait_for(lambda: len(states) > n + 1, 60.0)  # the restarted plant publishes (the first died)
        # the restarted plant executes the latched last plan (as a controller that joins late would), so it
        # may be moving: the new plan starts from one of its samples (positions and velocities measured)
        assert client.set_parameters({"goal_positions": [0.2]})[0]
        k = len(got)
        _plan_once_measured(client)
        assert wait_for(lambda: len(got) > k, 30.0)
        p0, v0 = got[-1].points[0].positions[0], got[-1].points[0].velocities[0]
        assert any(abs(m.position[0] - p0) < 1e-9 and abs(m.velocity[0] - v0) < 1e-9 for m in states[n:]), \
            (p0, v0, [m.position[0] for m in states[-5:]])
        assert got[-1].points[-1].positions[0] == pytest.approx(0.2, abs=1e-9)
    finally:
        client.close()
        codes = stop_all([planner, plant])
    assert codes == [0, 0], (logs / "planner.log").read_text()[-3000:]


def test_a_serving_nodes_services_answer_and_resend(tmp_path):
    """Every service of a ServingNode, rclpy's parameter services included, is one that resends a dropped
    response, and answers over DDS as before."""
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor

    from robust_planner.ros.delivery import ServingNode, _Patient

    context = Context()
    rclpy.init(context=context)
    try:
        server = ServingNode("serving_test", context=context)
        server.create_service(Trigger, "~/ping", lambda req, resp: setattr(resp, "success", True) or resp)
        kinds = {s.srv_name.lstrip("/"): isinstance(s, _Patient) for s in server.services}
        assert {"~/ping", "serving_test/get_parameters", "serving_test/get_type_description"} <= set(kinds)
        assert all(kinds.values()), kinds
        caller = rclpy.create_node("serving_caller", context=context)
        ex = SingleThreadedExecutor(context=context)
        ex.add_node(server)
        ex.add_node(caller)
        spinner = threading.Thread(target=ex.spin, daemon=True)
        spinner.start()
        try:
            for srv_type, name, req in ((Trigger, "/serving_test/ping", Trigger.Request()),
                                        (GetParameters, "/serving_test/get_parameters",
                                         GetParameters.Request(names=["use_sim_time"]))):
                c = caller.create_client(srv_type, name)
                assert c.wait_for_service(timeout_sec=30.0), name
                fut = c.call_async(req)
                assert wait_for(fut.done, 30.0), name
                assert fut.result() is not None, name
            assert fut.result().values[0].bool_value is False
        finally:
            ex.shutdown(timeout_sec=2.0)
            spinner.join(5.0)
            caller.destroy_node()
            server.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)
