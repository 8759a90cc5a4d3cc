"""Helpers of the typed-interface tests (test_typed.py, test_typed_move.py): a planner and a plant, the plant's
reports as the test hears them, a Move goal sent and awaited."""
import math
import os

from diagnostic_msgs.msg import DiagnosticArray
from robust_planner_interfaces.action import Move
from sensor_msgs.msg import JointState

from robust_planner.bag.keys import KEY_PLAN_ID, RESIDUAL_STATUS
from robust_planner.ros.client import PlannerClient
from robust_planner.ros.launcher import start_node, stop_all

DOMAIN = int(os.environ["ROS_DOMAIN_ID"])
NAN = math.nan


class Reports:
    """The plant's residual reports on a diagnostics topic, heard by the test's own subscription."""

    def __init__(self, client, topic="/diagnostics"):
        self.by_plan = {}
        client.node.create_subscription(DiagnosticArray, topic, self._on, 100)

    def _on(self, msg):
        for st in msg.status:
            if st.name == RESIDUAL_STATUS:
                values = {kv.key: kv.value for kv in st.values}
                self.by_plan[values.get(KEY_PLAN_ID, "")] = values


def cell_nodes(logs, planner_args=(), plant_args=()):
    procs = [start_node("planner_node", list(planner_args), DOMAIN, logs / "planner.log"),
             start_node("plant_node", ["-p", "settle_time:=1.0", *plant_args], DOMAIN, logs / "plant.log")]
    client = PlannerClient()
    client.logs, client.procs = logs, procs
    if not client._params.wait_for_service(timeout_sec=60.0):
        client.close()
        stop_all(procs)  # none left running on the session's domain
        raise AssertionError((logs / "planner.log").read_text())
    return client


def close_cell(client):
    client.close()
    codes = stop_all(client.procs)
    assert codes == [0, 0], f"nodes did not stop cleanly on SIGTERM: {codes}"
    for name in ("planner.log", "plant.log"):
        assert "Traceback" not in (client.logs / name).read_text(), name


def move(client, goal=None, duration=NAN, robust="", effort=NAN, settle=1.0, cancel_after=None):
    g = Move.Goal(duration=duration, robust_parameters=robust, effort_limit=effort, settle_time=settle)
    if goal is not None:
        g.goal = JointState(name=list(goal), position=[float(v) for v in goal.values()])
    feedback = []
    status, result = client.move(g, 120.0, feedback.append, cancel_after)
    return status, result, feedback


def plan_and_settle(client, timeout=60.0):
    """``~/plan`` to the configured goal, then wait for the plant's report of that move: the plant at rest."""
    from conftest import wait_for

    log = client.logs / "plant.log"
    done = log.read_text().count(" done (")
    ok, message = client.plan_when_measured(timeout)  # refused until the planner has heard the plant
    assert ok, message
    assert wait_for(lambda: log.read_text().count(" done (") > done, timeout), log.read_text()
