"""The controller contract: our JointTrajectory as joint_trajectory_controller (the stand-in in jtc.py) sees it."""
import os

import numpy as np
import pytest

import jtc
from conftest import FJ_GOAL, FJ_START, wait_for
pytest.importorskip("trajectory_msgs")

from builtin_interfaces.msg import Duration, Time  # noqa: E402
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint  # noqa: E402

from robust_planner.dynamics.profile import sample  # noqa: E402
from robust_planner.ros.messages import samples_to_trajectory  # noqa: E402
from robust_planner.methods.planning import AUTO, plan, PlanRequest  # noqa: E402

JOINTS = ["motor"]
POSITION, EFFORT = {"position"}, {"effort"}


def _msg(points, names=("motor",), stamp=0.0):
    m = JointTrajectory(joint_names=list(names))
    m.header.stamp = Time(sec=int(stamp), nanosec=int(round((stamp % 1) * 1e9)))
    for t, p, v, a, e in points:
        m.points.append(JointTrajectoryPoint(positions=p, velocities=v, accelerations=a, effort=e,
                                             time_from_start=Duration(sec=int(t), nanosec=int(round((t % 1) * 1e9)))))
    return m


GOOD = [(0.0, [0.0], [0.0], [0.0], []), (1.0, [1.0], [0.0], [0.0], [])]


@pytest.mark.parametrize("msg, interfaces, now, match", [
    (_msg(GOOD, names=()), POSITION, None, "empty joint names"),
    (_msg([], names=("motor",)), POSITION, None, "empty trajectory"),
    (_msg(GOOD, names=("link",)), POSITION, None, "link is not a controller joint"),
    (_msg(GOOD, names=("motor", "link")), POSITION, None, "don't match the controller joints"),
    (_msg([GOOD[0], (1.0, [1.0], [0.3], [0.0], [])]), POSITION, None, "last velocity of motor is not zero"),
    (_msg([GOOD[0], (0.0, [1.0], [0.0], [0.0], [])]), POSITION, None, "not strictly increasing"),
    (_msg([GOOD[0], (1.0, [], [0.0], [0.0], [])]), POSITION, None, "0 positions for 1 joints"),
    (_msg([GOOD[0], (1.0, [1.0], [0.0, 0.0], [0.0], [])]), POSITION, None, "2 velocities for 1 joints"),
    (_msg([(0.0, [0.0], [0.0], [0.0], [1.0]), (1.0, [1.0], [0.0], [0.0], [0.0])]), POSITION, None,
     "only supported for the 'effort' command interface"),
    (_msg(GOOD, stamp=5.0), POSITION, 10.0, "ends in the past"),
])
def test_checker_rejects_what_jtc_rejects(msg, interfaces, now, match):
    errors = jtc.validate(msg, JOINTS, interfaces, now)
    assert any(match in e for e in errors), errors


def test_checker_accepts_a_plain_trajectory_and_effort_with_an_effort_interface():
    assert jtc.validate(_msg(GOOD), JOINTS, POSITION) == []
    with_effort = _msg([(0.0, [0.0], [0.0], [0.0], [1.0]), (1.0, [1.0], [0.0], [0.0], [0.0])])
    assert jtc.validate(with_effort, JOINTS, EFFORT) == []


@pytest.mark.parametrize("fields, exact", [("pva", True), ("pv", False), ("p", False)])
def test_sampling_reproduces_a_quintic_exactly_with_all_fields(fields, exact):
    c = np.array([0.1, -0.4, 0.7, 0.2, -0.3, 0.05])  # q(t) = sum c_i t^i, oracle
    q = lambda t: np.polyval(c[::-1], t)  # noqa: E731
    dq, ddq = np.polyder(c[::-1]), np.polyder(c[::-1], 2)
    ts = [0.0, 0.5, 1.2]
    msg = _msg([(t, [q(t)], [np.polyval(dq, t)] if "v" in fields else [],
                 [np.polyval(ddq, t)] if "a" in fields else [], []) for t in ts])
    grid = np.linspace(0, 1.2, 37)
    miss = np.array([abs(jtc.sample(msg, t)[0][0] - q(t)) for t in grid])
    at_points = [abs(jtc.sample(msg, t)[0][0] - q(t)) for t in ts]
    assert max(at_points) < 1e-12  # every interpolation passes through the points
    if exact:
        assert miss.max() < 1e-12  # quintic with positions, velocities, accelerations: the polynomial itself
    else:
        assert miss.max() > 1e-4  # linear or cubic: a quintic is not reproduced between the points
    assert jtc.sample(msg, 5.0)[0][0] == pytest.approx(q(1.2))  # held after the end


def _plans(fj):
    return {
        "nominal": plan(PlanRequest(fj, FJ_START, FJ_GOAL, 2.0)),
        "robust": plan(PlanRequest(fj, FJ_START, FJ_GOAL, 3.75, ("k",))),
        "constrained": plan(PlanRequest(fj, FJ_START, FJ_GOAL, 3.75, ("k",), 2.5)),
        "duration auto": plan(PlanRequest(fj, FJ_START, FJ_GOAL, AUTO, effort_limit=2.5)),
    }


@pytest.fixture(scope="module")
def plans(fj):
    return _plans(fj)


def check_against_plan(msg, res, interfaces):
    """JTC verdict, the largest interpolation error of the motor angle at 1 ms, and the held end state."""
    errors = jtc.validate(msg, JOINTS, interfaces)
    t = np.arange(0.0, res.duration, 1e-3)
    got = np.array([jtc.sample(msg, tk)[0][0] for tk in t])
    err = float(np.max(np.abs(got - res.states(t)[:, 0])))
    pos, vel, acc, eff = jtc.sample(msg, res.duration + 10.0)
    return errors, err, (pos[0], vel[0], acc[0], eff[0])


@pytest.mark.parametrize("name", ["nominal", "robust", "constrained", "duration auto"])
@pytest.mark.parametrize("effort, interfaces", [(False, POSITION), (True, EFFORT)])
def test_published_trajectories_pass_jtc_and_interpolate_the_plan(plans, name, effort, interfaces):
    res = plans[name]
    assert res.success, res.message
    msg = samples_to_trajectory(sample(res.profile(), 0.004, ["motor", "link"], exact_end=True), [0], effort)
    errors, err, held = check_against_plan(msg, res, interfaces)
    assert errors == []
    assert err < 1e-6, f"{name}: JTC's quintic spline misses the plan by {err:.2e} rad"
    assert held == (0.0, 0.0, 0.0, 0.0)  # after the end JTC holds exactly the rest state
    if effort:  # the same message is refused by a position-interface JTC
        assert any("effort" in e for e in jtc.validate(msg, JOINTS, POSITION))


@pytest.mark.integration
def test_the_nodes_trajectories_meet_the_contract(tmp_path, plans):
    """planner_node's own trajectories, in both interface configurations, through the checker."""
    rclpy = pytest.importorskip("rclpy")  # noqa: F841
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    from robust_planner.files.resources import config_file
    from robust_planner.ros.client import PlannerClient
    from robust_planner.ros.launcher import start_node, stop_all

    node = start_node("planner_node", ["--params-file", str(config_file("flexible_joint.yaml")),
                                       "-p", "start_from:=parameter"], int(os.environ["ROS_DOMAIN_ID"]),
                      tmp_path / "planner.log")
    client = PlannerClient()
    got: list = []
    qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    client.node.create_subscription(JointTrajectory, "/planner_node/joint_trajectory", got.append, qos)
    settings = {"nominal": {"robust_parameters": "", "duration": "2.0", "effort_limit": 0.0},
                "robust": {"robust_parameters": "k", "duration": "3.75", "effort_limit": 0.0},
                "constrained": {"robust_parameters": "k", "duration": "3.75", "effort_limit": 2.5},
                "duration auto": {"robust_parameters": "", "duration": "auto", "effort_limit": 2.5}}
    try:
        assert client._params.wait_for_service(timeout_sec=60.0), (tmp_path / "planner.log").read_text()
        for effort, interfaces in ((False, POSITION), (True, EFFORT)):
            for name, params in settings.items():
                ok, reason = client.set_parameters({**params, "publish_effort": effort})
                assert ok, reason
                n = len(got)
                ok, message = client.plan(timeout=120.0)
                assert ok, message
                assert wait_for(lambda: len(got) > n, 30.0)
                msg = got[-1]
                assert msg.header.frame_id.startswith("plan:")
                errors, err, held = check_against_plan(msg, plans[name], interfaces)
                assert errors == [], (name, errors)
                assert err < 1e-6 and held == (0.0, 0.0, 0.0, 0.0), (name, err, held)
    finally:
        client.close()
        codes = stop_all([node])
    assert codes == [0]
