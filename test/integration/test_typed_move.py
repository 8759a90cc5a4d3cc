"""The Move action's cancel and its measured residual, each with a planner and a plant of its own (not beside
test_typed.py's: one planner_node and one plant_node per domain)."""
import pytest

from conftest import wait_for

pytestmark = pytest.mark.integration

rclpy = pytest.importorskip("rclpy")
interfaces = pytest.importorskip("robust_planner_interfaces", reason="robust-planner build-interfaces not run")

from action_msgs.msg import GoalStatus  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from robust_planner.bag.keys import KEY_STARTED_AT  # noqa: E402
from typed_helpers import Reports, cell_nodes, close_cell, move, plan_and_settle  # noqa: E402


def test_cancel_mid_move_stops_the_plant_at_rest_within_its_limits(tmp_path):
    """Acceptance: cancel mid-move leaves the plant at rest within its limits. Torque mode (the plant applies the
    planned effort), effort limit 2.5: the stop is the shortest plan under it from the measured state."""
    client = cell_nodes(tmp_path, ["-p", "effort_limit:=2.5", "-p", "publish_effort:=true"], ["-p", "mode:=torque"])
    reports = Reports(client)
    try:
        plan_and_settle(client)  # to the configured goal, at rest
        status, r, _ = move(client, {"motor": 0.1, "link": 0.1}, 5.0, "k", cancel_after=2.0)
        assert status == GoalStatus.STATUS_CANCELED and not r.success and r.stopped, r.message
        assert r.message.startswith("canceled: stopped by plan ") and "effort=2.5" in r.stop_message
        stop_id = r.message.split()[4].rstrip(";")
        assert wait_for(lambda: stop_id in reports.by_plan, 30)
        stop = reports.by_plan[stop_id]
        assert float(stop["peak_effort"]) <= 2.5 + 1e-6  # within the limit
        # at rest: the residual of the stop is small against the 0.1 rad move it cut short (a bang-bang stop sampled
        # at 4 ms leaves some: 1e-5 to 1e-4 J seen; the nominal 2 s move of the demo leaves 2e-3 J)
        assert float(stop["peak_to_peak.link"]) < 0.01 and float(stop["residual_energy"]) < 5e-4, (stop, r.stop_message)
    finally:
        close_cell(client)


def _energy(q1, q2, w1, w2, J1=1.0, J2=1.0, k=1.0):
    """The flexible joint's energy, written here: kinetic, and the spring k (d + d^3), d = q1 - q2."""
    d = q1 - q2
    return 0.5 * J1 * w1 ** 2 + 0.5 * J2 * w2 ** 2 + k * (d ** 2 / 2 + d ** 4 / 4)


def test_without_a_plant_report_the_residual_is_measured_on_joint_states(tmp_path):
    """The plant's report goes elsewhere (a robot without one): the result measures the residual itself.
    Torque mode, the plant's stiffness 1.3 against the planner's 1.0: the nominal plan leaves a vibration.
    Oracles: the plant's report (heard on the remapped topic) for the peak-to-peak, and for the energy, on the
    planner's model (k = 1.0) as the result defines it, the test's own recording of /joint_states at the
    plant's own start time + tf, with the energy written above."""
    client = cell_nodes(tmp_path, ["-p", "publish_effort:=true"],
                        ["-r", "/diagnostics:=/plant_diagnostics", "-p", "mode:=torque", "-p", "model_parameters.k:=1.3"])
    reports = Reports(client, "/plant_diagnostics")
    states = []
    client.node.create_subscription(JointState, "/joint_states", lambda m: states.append(
        (m.header.stamp.sec + m.header.stamp.nanosec * 1e-9, dict(zip(m.name, m.position)),
         dict(zip(m.name, m.velocity)))), 1000)
    try:
        plan_and_settle(client)
        status, r, _ = move(client, {"motor": 0.2, "link": 0.2}, 3.0)
        assert status == GoalStatus.STATUS_SUCCEEDED and r.success, r.message
        assert r.residual_source == "/joint_states"
        assert wait_for(lambda: r.plan_id in reports.by_plan, 10)
        report = reports.by_plan[r.plan_id]
        plant = [float(report["peak_to_peak.motor"]), float(report["peak_to_peak.link"])]
        assert min(plant) > 1e-3  # a vibration to measure
        assert list(r.residual_peak_to_peak) == pytest.approx(plant, rel=0.05)  # 100 Hz against 1 kHz
        tf = float(report[KEY_STARTED_AT]) + float(report["duration"])
        after = [x for x in states if x[0] >= tf][:3]  # undamped, unforced after tf: the energy stays
        oracle = [_energy(p["motor"] - 0.2, p["link"] - 0.2, v["motor"], v["link"]) for _, p, v in after]
        assert r.residual_energy == pytest.approx(oracle[0], rel=0.05), oracle  # tf against the sample after it
    finally:
        close_cell(client)
