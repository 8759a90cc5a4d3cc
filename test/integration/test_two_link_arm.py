"""The vertical two-link elastic arm (test/models/two_link_vertical.yaml: a user's model file whose inertia
depends on the configuration, with gravity) through the nodes, started with the params file as `ros2 run` starts
them: the planner plans from the plant's measured rest, the plant executes the efforts in torque mode and holds
the arm at the goal on the holding torques. Oracles of the test's own: the rest under gravity, k (q - th) =
G(th), solved with gravity torques written here, and the recorded /joint_states."""
import math
from pathlib import Path

import numpy as np
import pytest

from conftest import wait_for

pytestmark = pytest.mark.integration

rclpy = pytest.importorskip("rclpy")
interfaces = pytest.importorskip("robust_planner_interfaces", reason="robust-planner build-interfaces not run")

from sensor_msgs.msg import JointState  # noqa: E402

from typed_helpers import Reports, cell_nodes, close_cell, move  # noqa: E402

VERTICAL = Path(__file__).resolve().parents[1] / "models" / "two_link_vertical.yaml"
P = dict(B1=0.5, B2=0.5, k1=100.0, k2=100.0, m1=2.0, m2=1.0, l1=0.5, l2=0.5, mp=0.5, g=9.81)  # the file's


def _gravity(th):
    """Gravity's torques on the links (hanging at 0): the gradient of V = -g (m1 l1/2 cos th1 + m2 (l1 cos th1
    + l2/2 cos(th1 + th2)) + mp (l1 cos th1 + l2 cos(th1 + th2)))."""
    a, b = th
    s1, s12 = math.sin(a), math.sin(a + b)
    g, m1, m2, mp, l1, l2 = P["g"], P["m1"], P["m2"], P["mp"], P["l1"], P["l2"]
    outer = g * (m2 * l2 / 2 + mp * l2) * s12
    return np.array([g * (m1 * l1 / 2 + m2 * l1 + mp * l1) * s1 + outer, outer])


def _rest(q):
    """(links' angles, motors' holding torques) at rest with the motors at q: k (q - th) = G(th)."""
    from scipy.optimize import fsolve

    k = np.array([P["k1"], P["k2"]])
    th = fsolve(lambda a: k * (np.asarray(q) - a) - _gravity(a), np.asarray(q, float), xtol=1e-12)
    return th, k * (np.asarray(q) - th)


@pytest.mark.parametrize("mode", ["torque", "position"])
def test_the_vertical_arm_moves_and_is_held_at_its_deflected_rest(tmp_path, mode):
    """Torque mode: the planned efforts open loop. Position mode: the motor loop tracks the planned motor angles
    with the efforts as feedforward (publish_effort), and the holding effort keeps it at the goal without a
    steady-state error of the loop."""
    args = ["--params-file", str(VERTICAL)]
    client = cell_nodes(tmp_path, args, args + ["-p", "settle_time:=1.0", "-p", f"mode:={mode}"])
    reports = Reports(client)
    states = []
    client.node.create_subscription(JointState, "/joint_states", lambda m: states.append(
        (dict(zip(m.name, m.position)), dict(zip(m.name, m.velocity)))), 1000)
    try:
        # the plant starts at rest under gravity: motors at 0, links hanging straight (no deflection at 0)
        assert wait_for(lambda: bool(states), 60)
        status, r, feedback = move(client, settle=1.0)
        assert r is not None and r.success, (status, r and r.message, (tmp_path / "planner.log").read_text()[-3000:])
        assert feedback and r.duration == pytest.approx(3.0)
        th, hold = _rest((0.5, 0.3))
        assert abs(th[0] - 0.5) > 1e-2  # gravity deflects the springs at the goal
        # the measured residual after the move, as the plant reports it, is that of a rest at the deflected goal
        assert r.residual_energy < 1e-4 and max(r.residual_peak_to_peak) < 1e-3, (r.residual_energy,
                                                                                 list(r.residual_peak_to_peak))
        assert wait_for(lambda: r.plan_id in reports.by_plan, 30)
        assert float(reports.by_plan[r.plan_id]["residual_energy"]) < 1e-4
        # and it holds: the last second of /joint_states sits at the oracle's rest (motors, deflected links)
        n = len(states)
        assert wait_for(lambda: len(states) > n + 100, 30)
        pos, vel = states[-1]
        np.testing.assert_allclose([pos["motor1"], pos["motor2"]], [0.5, 0.3], atol=1e-3)
        np.testing.assert_allclose([pos["link1"], pos["link2"]], th, atol=1e-3)
        assert max(abs(v) for v in vel.values()) < 1e-2
        # a typed goal that names the motors only: the links rest where gravity puts them at the new angles
        status, r, _ = move(client, {"motor1": 0.2, "motor2": -0.1}, settle=1.0)
        assert r is not None and r.success, (status, r and r.message)
        th, _ = _rest((0.2, -0.1))
        n = len(states)
        assert wait_for(lambda: len(states) > n + 100, 30)
        pos, _ = states[-1]
        np.testing.assert_allclose([pos["motor1"], pos["motor2"], pos["link1"], pos["link2"]], [0.2, -0.1, *th],
                                   atol=1e-3)
    finally:
        close_cell(client)
