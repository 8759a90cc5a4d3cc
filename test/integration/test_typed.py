"""The typed interfaces over DDS: ``~/plan_motion`` and ``~/move`` of a planner_node, with a plant_node, both
started as ``ros2 run`` starts them (a short settle window on the plant: the only change from the defaults).

Judged by what the clients receive and by the plant's own report on ``/diagnostics``, heard by the test
itself; every wait is on a condition.
"""
import json
import math
import os
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from conftest import call_service, wait_for
from typed_helpers import Reports, cell_nodes, close_cell, move, plan_and_settle

pytestmark = pytest.mark.integration

rclpy = pytest.importorskip("rclpy")
interfaces = pytest.importorskip("robust_planner_interfaces", reason="robust-planner build-interfaces not run")

from action_msgs.msg import GoalStatus  # noqa: E402
from rcl_interfaces.srv import GetParameters  # noqa: E402
from robust_planner_interfaces.action import Move  # noqa: E402
from robust_planner_interfaces.srv import PlanMotion  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from robust_planner.ros.client import PlannerClient  # noqa: E402
from robust_planner.ros.launcher import ros_env, stop_all  # noqa: E402
from robust_planner.ros.load import Target, burst  # noqa: E402
from robust_planner.ros.qos import SERVICE_QOS  # noqa: E402

DOMAIN = int(os.environ["ROS_DOMAIN_ID"])
NAN = math.nan
HERE = Path(__file__).resolve().parent


@pytest.fixture(scope="module")
def cell(tmp_path_factory):
    """planner_node with its defaults and plant_node (settle 1 s); the test hears the plant's reports."""
    client = cell_nodes(tmp_path_factory.mktemp("typed"))
    try:
        client.plant_reports = Reports(client)
        plan_and_settle(client)  # the plant's /joint_states is there; the plant at rest
    except BaseException:  # no nodes left behind on the session's domain (their latched plans reach later tests)
        client.close()
        stop_all(client.procs)
        raise
    yield client
    close_cell(client)


def _request(goal=None, duration=NAN, robust="", effort=NAN, start=None, publish=False):
    req = PlanMotion.Request(duration=duration, robust_parameters=robust, effort_limit=effort, publish=publish)
    if goal is not None:
        req.goal = JointState(name=list(goal), position=[float(v) for v in goal.values()])
    if start is not None:
        req.start = JointState(name=list(start), position=[float(v) for v in start.values()])
    return req


def _params(client, names):
    values = call_service(client, GetParameters, "/planner_node/get_parameters", GetParameters.Request(names=names))
    return [(v.type, v.string_value, list(v.double_array_value), v.double_value) for v in values.values]


NODE_PARAMETERS = ["goal_positions", "duration", "robust_parameters", "effort_limit", "start_positions"]


def test_plan_motion_plans_its_own_request_and_changes_no_parameter(cell):
    before = _params(cell, NODE_PARAMETERS)
    res = cell.plan_motion(_request({"motor": 0.3, "link": 0.3}, 2.5, "k", 0.0), 120.0)
    assert res.success and res.status == PlanMotion.Response.STATUS_PLANNED, res.message
    assert res.duration == pytest.approx(2.5) and res.plan_id and "robust to k" in res.message
    assert res.cost > 0 and res.peak_effort > 0 and res.goal_error < 1e-6 and math.isnan(res.worst_energy)
    assert res.solve_time > 0 and "not published" in res.message
    last = res.trajectory.points[-1]
    assert list(res.trajectory.joint_names) == ["motor"] and last.positions[0] == pytest.approx(0.3, abs=1e-9)
    assert last.time_from_start.sec + last.time_from_start.nanosec * 1e-9 == pytest.approx(2.5, abs=0.005)
    assert _params(cell, NODE_PARAMETERS) == before


def test_two_processes_at_the_same_moment_each_get_their_own_plans(cell):
    """Acceptance: two processes call ~/plan_motion at the same moment, ten times, with different goals and
    durations; every response's trajectory ends at its own goal with its own duration."""
    before = _params(cell, NODE_PARAMETERS)
    cmds = [[sys.executable, str(HERE / "typed_caller.py"), "10", "0.25", "2.0", "3.0"],
            [sys.executable, str(HERE / "typed_caller.py"), "10", "-0.15", "2.5", "1.5"]]
    procs = [subprocess.Popen(c, env=ros_env(DOMAIN), stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True) for c in cmds]
    try:
        for p in procs:
            for line in iter(p.stdout.readline, ""):
                if line.strip() == "ready":
                    break
        for p in procs:
            p.stdin.write("go\n")
            p.stdin.flush()
        outs = [p.communicate(timeout=300) for p in procs]
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
    for (out, err), goal in zip(outs, (0.25, -0.15)):
        answers = [json.loads(line) for line in out.splitlines() if line.startswith("{")]
        assert len(answers) == 10, out + err
        for a in answers:
            assert a["success"], a["message"]
            assert a["end"] == pytest.approx([goal], abs=1e-9)
            assert a["duration"] == pytest.approx(a["asked"]) and a["end_time"] == pytest.approx(a["asked"], abs=0.005)
    assert _params(cell, NODE_PARAMETERS) == before


@pytest.mark.parametrize("kwargs, status, match", [
    ({"goal": {"elbow": 0.1}}, 2, r"plan refused: goal: unknown joint\(s\) 'elbow'"),
    ({"goal": {"motor": NAN, "link": 0.0}}, 2, "position of motor must be finite"),
    ({"goal": {"motor": 1e300, "link": 1e300}}, 2, "must be finite and within"),
    ({"duration": -1.0}, 2, "duration must be >= 0 s"),
    ({"effort": -1.0}, 2, "effort_limit must be >= 0"),
    ({"robust": "nope"}, 2, "nope"),
    ({"start": {"motor": 0.0, "link": 0.0}, "goal": {"motor": 0.3, "link": 0.3}, "duration": 0.3, "effort": 0.5},
     1, "infeasible"),  # below the bound the effort limit sets: solved and refused with the bound
    ({"duration": 0.0}, 2, r"duration 0 \(the shortest under the limits\) needs an effort limit > 0"),
])
def test_bad_requests_are_answered_in_one_line_and_the_node_keeps_serving(cell, kwargs, status, match):
    res = cell.plan_motion(_request(**kwargs), 120.0)
    assert not res.success and res.status == status, res.message
    assert match in res.message or __import__("re").search(match, res.message), res.message
    assert "\n" not in res.message and not res.trajectory.points and math.isnan(res.duration)
    ok = cell.plan_motion(_request(start={"motor": 0.0, "link": 0.0}), 120.0)
    assert ok.success, ok.message


def test_a_burst_of_plan_motion_calls_is_all_answered(cell):
    """Forty client nodes at once: every one answered, planned or busy (msg_docs: the queue of ~/plan)."""
    target = Target("/planner_node/plan_motion", PlanMotion, lambda i: _request(start={"motor": 0.0, "link": 0.0}),
                    SERVICE_QOS)
    result = burst(nodes=40, calls=1, timeout=120.0, target=target)
    c = result.counts
    assert result.success and c["ok"] + c["busy"] == 40 and c["ok"] >= 17, result.message


def test_move_result_is_the_plants_report_of_themove(cell):
    """Acceptance: the action's result matches the plant's /diagnostics for the same move."""
    status, r, feedback = move(cell, {"motor": 0.2, "link": 0.2}, 3.75, "k", 0.0)  # the paper's duration
    assert status == GoalStatus.STATUS_SUCCEEDED and r.success, r.message
    assert r.residual_source == "plant /diagnostics"
    report = cell.plant_reports.by_plan[r.plan_id]  # heard by the test: the same plan id
    assert list(r.joint_names) == ["motor", "link"]
    assert list(r.residual_peak_to_peak) == pytest.approx(
        [float(report["peak_to_peak.motor"]), float(report["peak_to_peak.link"])], rel=1e-6)
    assert r.residual_energy == pytest.approx(float(report["residual_energy"]), rel=1e-6)
    assert r.duration == pytest.approx(3.75) and r.cost > 0 and not r.stopped
    times = [f.time for f in feedback]
    assert len(feedback) >= 20 and times == sorted(times) and times[-1] >= 3.75
    assert all(list(f.joint_names) == ["motor", "link"] and len(f.tracking_error) == 2 for f in feedback)
    assert max(abs(e) for f in feedback for e in f.tracking_error) < 0.05  # position mode follows the plan


def test_a_second_goal_while_one_runs_is_rejected(cell):
    done = {}

    def first():
        done["first"] = move(cell, {"motor": 0.0, "link": 0.0}, 2.0)

    plant_log = cell.logs / "plant.log"
    moves = plant_log.read_text().count("executing move")
    t = threading.Thread(target=first)
    t.start()
    try:
        assert wait_for(lambda: plant_log.read_text().count("executing move") > moves, 30)
        status, result = cell.move(Move.Goal(duration=2.0, effort_limit=NAN, settle_time=1.0), 30.0)
        assert result is None  # rejected
    finally:
        t.join(120)
    assert done["first"][1].success, done["first"][1].message


def test_cli_calls_the_typed_service_and_the_action(cell):
    env = ros_env(DOMAIN)
    exe = [sys.executable, "-m", "robust_planner.cli"]
    pm = subprocess.run(exe + ["call", "plan-motion", "--goal", "motor=0.1", "--goal", "link=0.1", "--duration",
                               "2.5", "--json"], env=env, capture_output=True, text=True, timeout=120)
    assert pm.returncode == 0, pm.stdout + pm.stderr
    answer = json.loads(pm.stdout.splitlines()[-1])
    assert answer["success"] and answer["duration"] == pytest.approx(2.5) and answer["points"] > 600
    mv = subprocess.run(exe + ["call", "move", "--goal", "motor=0", "--goal", "link=0", "--duration", "2",
                               "--settle", "1"], env=env, capture_output=True, text=True, timeout=120)
    assert mv.returncode == 0, mv.stdout + mv.stderr
    assert "residual peak-to-peak motor" in mv.stdout and "(from plant /diagnostics)" in mv.stdout
    bad = subprocess.run(exe + ["call", "plan-motion", "--goal", "elbow=0.1"], env=env, capture_output=True,
                         text=True, timeout=120)
    assert bad.returncode == 2 and "unknown joint(s) 'elbow'" in bad.stderr and len(bad.stderr.splitlines()) == 1


def test_without_the_interface_package_the_node_serves_and_says_so_once(tmp_path):
    """robust_planner_interfaces shadowed by a package that fails to import: ~/plan works, one warning."""
    shadow = tmp_path / "shadow" / "robust_planner_interfaces"
    shadow.mkdir(parents=True)
    (shadow / "__init__.py").write_text("raise ImportError('shadowed by the test')\n")
    env = ros_env(DOMAIN) | {"PYTHONPATH": str(shadow.parent)}
    log = tmp_path / "planner.log"
    with open(log, "w") as fh:
        proc = subprocess.Popen([sys.executable, "-m", "robust_planner.ros.planner_node", "--ros-args", "-r",
                                 "__node:=plain_planner", "-p", "start_from:=parameter"], env=env, stdout=fh,
                                stderr=subprocess.STDOUT, start_new_session=True)
    client = PlannerClient("/plain_planner")
    try:
        assert wait_for(lambda: "ready:" in log.read_text(), 60), log.read_text()
        ok, message = client.plan(60.0)
        assert ok, message
        text = log.read_text()
        assert text.count("typed interfaces off") == 1 and "shadowed by the test" in text, text
    finally:
        client.close()
        codes = stop_all([proc])
    assert codes == [0], log.read_text()

