"""ROS conventions a deployment expects: lifecycle transitions, namespaces, log levels, and sets that are
rejected as a whole (nodes in this process, or separate processes over DDS on the harness's loopback domain)."""
import os
import re

import pytest

from conftest import call_service, wait_for

pytestmark = pytest.mark.integration

rclpy = pytest.importorskip("rclpy")

from lifecycle_msgs.msg import Transition  # noqa: E402
from lifecycle_msgs.srv import ChangeState, GetState  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from std_srvs.srv import Trigger  # noqa: E402
from trajectory_msgs.msg import JointTrajectory  # noqa: E402

from robust_planner.files.resources import config_file  # noqa: E402
from robust_planner.ros.client import PlannerClient  # noqa: E402
from robust_planner.ros.launcher import start_node, stop_all  # noqa: E402
from robust_planner.ros.planner_node import TRAJECTORY_QOS  # noqa: E402

DOMAIN = int(os.environ["ROS_DOMAIN_ID"])
CONFIG = str(config_file("flexible_joint.yaml"))


@pytest.fixture(scope="module")
def client():
    c = PlannerClient()
    yield c
    c.close()


def _has_node(client, name):
    return (name, "/") in client.node.get_node_names_and_namespaces()


def _state(client, node="/planner_node"):
    return call_service(client, GetState, f"{node}/get_state", GetState.Request()).current_state.label


def _transition(client, transition_id, node="/planner_node"):
    req = ChangeState.Request(transition=Transition(id=transition_id))
    return call_service(client, ChangeState, f"{node}/change_state", req).success


def _typed_plan(client):
    """A ``~/plan_motion`` call (None without the interface package)."""
    try:
        from robust_planner_interfaces.srv import PlanMotion
    except ImportError:
        return None
    return client.plan_motion(PlanMotion.Request(duration=2.5, effort_limit=float("nan")), 60.0)


def test_lifecycle_planner_transitions(tmp_path, client):
    log = tmp_path / "lifecycle.log"
    proc = start_node("planner_lifecycle_node", ["--params-file", CONFIG, "-p", "start_from:=parameter"], DOMAIN, log)
    try:
        assert wait_for(lambda: _has_node(client, "planner_node"), 30)
        assert _state(client) == "unconfigured"
        plan = client.node.create_client(Trigger, "/planner_node/plan")
        assert not plan.wait_for_service(timeout_sec=0.5)  # not serving before activation
        assert _transition(client, Transition.TRANSITION_CONFIGURE)
        assert _state(client) == "inactive"
        assert wait_for(lambda: "model derived and solve process warm" in log.read_text(), 60), log.read_text()
        assert not plan.wait_for_service(timeout_sec=0.5)
        assert _transition(client, Transition.TRANSITION_ACTIVATE)
        assert _state(client) == "active"
        ok, message = client.plan(60.0)
        assert ok and "from the start_positions" in message, message
        typed = _typed_plan(client)  # the typed service is served while active, and only then
        assert typed is None or typed.success, typed.message
        assert _transition(client, Transition.TRANSITION_DEACTIVATE)
        assert _state(client) == "inactive"
        assert wait_for(lambda: not plan.service_is_ready(), 10)
        if typed is not None:
            assert wait_for(lambda: not client._plan_motion.service_is_ready(), 10)
        assert _transition(client, Transition.TRANSITION_CLEANUP)
        assert _state(client) == "unconfigured"
        # configured again, with a changed parameter, and active again
        assert _transition(client, Transition.TRANSITION_CONFIGURE)
        assert _transition(client, Transition.TRANSITION_ACTIVATE)
        ok, message = client.plan(60.0)
        assert ok, message
        assert _transition(client, Transition.TRANSITION_ACTIVE_SHUTDOWN)
        assert _state(client) == "finalized"
    finally:
        codes = stop_all([proc])
    assert codes == [0], log.read_text()
    assert "Traceback" not in log.read_text()


def test_lifecycle_configure_fails_with_the_reason_on_a_bad_model(tmp_path, client):
    log = tmp_path / "lifecycle.log"
    proc = start_node("planner_lifecycle_node", ["-p", "model:=nope", "-r", "__node:=bad_planner"], DOMAIN, log)
    try:
        assert wait_for(lambda: _has_node(client, "bad_planner"), 30)
        assert not _transition(client, Transition.TRANSITION_CONFIGURE, "/bad_planner")
        assert _state(client, "/bad_planner") == "unconfigured"
        assert wait_for(lambda: "configure failed: planner_node: unknown model 'nope'" in log.read_text(), 10), \
            log.read_text()
    finally:
        assert stop_all([proc]) == [0]


def test_two_planners_in_two_namespaces_do_not_collide(tmp_path, client):
    logs = [tmp_path / "left.log", tmp_path / "right.log"]
    procs = [start_node("planner_node", ["--params-file", CONFIG, "-p", "start_from:=parameter",
                                         "-r", f"__ns:=/{side}"], DOMAIN, log)
             for side, log in zip(("left", "right"), logs)]
    got = {"left": [], "right": []}
    subs = [client.node.create_subscription(JointTrajectory, f"/{side}/planner_node/joint_trajectory",
                                            got[side].append, TRAJECTORY_QOS) for side in got]
    left, right = PlannerClient("/left/planner_node"), PlannerClient("/right/planner_node")
    try:
        assert left.set_parameters({"goal_positions": [0.05]}, timeout=30.0)[0]
        ok_l, msg_l = left.plan(60.0)
        ok_r, msg_r = right.plan(60.0)
        assert ok_l and ok_r, (msg_l, msg_r)
        assert wait_for(lambda: len(got["left"]) == 1 and len(got["right"]) == 1, 30), got
        # each namespace's trajectory is its own planner's: left goes to 0.05, right to its default 0
        assert got["left"][0].points[-1].positions[0] == pytest.approx(0.05)
        assert got["right"][0].points[-1].positions[0] == pytest.approx(0.0)
        assert "/left/planner_node on domain" in logs[0].read_text().splitlines()[0]
    finally:
        left.close()
        right.close()
        for sub in subs:
            client.node.destroy_subscription(sub)
        assert stop_all(procs) == [0, 0]


@pytest.mark.parametrize("level, shown, hidden", [
    ("warn", [], ["ready: model", "on domain"]),
    ("info", ["ready: model", "on domain"], []),
])
def test_log_level_is_honoured(tmp_path, client, level, shown, hidden):
    log = tmp_path / "planner.log"
    proc = start_node("planner_node", ["--log-level", level, "-r", "__node:=quiet_planner",
                                       "-p", "start_from:=parameter"], DOMAIN, log)
    try:
        quiet = PlannerClient("/quiet_planner")
        try:
            ok, message = quiet.plan(60.0)
        finally:
            quiet.close()
        assert ok, message
    finally:
        assert stop_all([proc]) == [0]
    text = log.read_text()
    assert all(s in text for s in shown) and not any(s in text for s in hidden), text


# --- rejected sets change nothing (the node's own state, not just the parameter) -------------------------
@pytest.fixture
def context():
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    yield ctx
    rclpy.try_shutdown(context=ctx)


def _rejected(node, **values):
    result = node.set_parameters_atomically([Parameter(k, value=v) for k, v in values.items()])
    return not result.successful, result.reason


def test_planner_rejected_set_changes_neither_parameters_nor_budget(context):
    from robust_planner.ros.planner_node import PlannerNode

    node = PlannerNode(context=context)
    try:
        before = node._config
        rejected, reason = _rejected(node, solve_memory_limit=600, duration=-1.0)
        assert rejected and re.search(r"duration must be finite and > 0", reason), reason
        assert node.get_parameter("solve_memory_limit").value == 4096
        assert node._worker._wanted_mib == 4096  # the next solve process keeps the 4096 MiB budget
        assert node._config is before
        rejected, reason = _rejected(node, effort_limit=2, queue_depth=0)
        assert rejected and node.get_parameter("effort_limit").value == 0.0 and node._config is before
        # an accepted set applies every value, an integer where a double is declared included
        assert node.set_parameters_atomically([Parameter("effort_limit", value=2),
                                               Parameter("solve_memory_limit", value=600)]).successful
        assert node._config.effort_limit == 2.0 and node._worker._wanted_mib == 600
    finally:
        node.destroy_node()


def test_plant_rejected_set_changes_nothing(context):
    from robust_planner.ros.plant_node import PlantNode

    node = PlantNode(context=context, parameter_overrides=[Parameter("mode", value="torque")])
    try:
        sim = node._sim
        rejected, reason = _rejected(node, kp=100.0, mode="bogus")
        assert rejected and "mode must be 'position' or 'torque', got 'bogus'" in reason
        assert (sim.kp, sim.mode) == (400.0, "torque") and node.get_parameter("kp").value == 400.0
        rejected, reason = _rejected(node, settle_time=2, publish_rate=0.5)
        assert rejected and sim.settle == 10.0 and node._publish_rate == 100.0
        assert node.set_parameters_atomically([Parameter("kp", value=100), Parameter("mode", value="position")]).successful
        assert (sim.kp, sim.mode) == (100.0, "position")
    finally:
        node.destroy_node()


def test_recorder_parameters_are_read_only(context, tmp_path):
    from robust_planner.ros.recorder_node import RecorderNode

    node = RecorderNode(context=context, parameter_overrides=[Parameter("output", value=str(tmp_path / "bag"))])
    try:
        rejected, reason = _rejected(node, flush_period=2.0)
        assert rejected and "read-only" in reason
        assert node.get_parameter("flush_period").value == 0.5
    finally:
        node.destroy_node()
    assert (tmp_path / "bag" / "metadata.yaml").is_file()
