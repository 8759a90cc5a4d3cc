"""The offline report of a bag, on a bag written here (no ROS): moves found, paired and measured.

Oracle for the residual energy: the flexible joint's energy written out by hand from the model's
documentation, E = (J1 w1^2 + J2 w2^2) / 2 + k (dq^2 / 2 + dq^4 / 4), dq = q1 - q2, on the recorded states.
"""
import math

import numpy as np
import pytest

from bagtools import TS
from robust_planner.bag import cdr
from robust_planner.bag.writer import BagWriter, default_qos
from robust_planner.errors import BagError
from robust_planner.analysis.report import analyse, find_moves, format_table
from robust_planner.bag.keys import KEY_PLAN_ID, KEY_STARTED_AT, PLAN_STATUS, RESIDUAL_STATUS

T0 = 1_800_000_000_000_000_000
TF, K, A = 2.0, 1.3, 0.01


def _msg(typename, /, **kw):
    return TS.types[typename](**kw)


def _ser(msg, name):
    return cdr.exact(bytes(TS.serialize_cdr(msg, name)), name)


def _time(s):
    return _msg("builtin_interfaces/msg/Time", sec=int(s), nanosec=int(round((s % 1) * 1e9)))


def _header(s, frame=""):
    return _msg("std_msgs/msg/Header", stamp=_time(s), frame_id=frame)


def _diag(name, values):
    kvs = [_msg("diagnostic_msgs/msg/KeyValue", key=k, value=v) for k, v in values.items()]
    st = _msg("diagnostic_msgs/msg/DiagnosticStatus", level=0, name=name, message="", hardware_id="", values=kvs)
    return _msg("diagnostic_msgs/msg/DiagnosticArray", header=_header(0), status=[st])


def _write(folder, with_trajectory=True, trajectory_late=False):
    w = BagWriter(folder)
    JT, JS, DA = "trajectory_msgs/msg/JointTrajectory", "sensor_msgs/msg/JointState", "diagnostic_msgs/msg/DiagnosticArray"
    w.add_topic("/planner_node/joint_trajectory", JT, [default_qos(durability="transient_local", depth=1)])
    w.add_topic("/joint_states", JS, [default_qos()])
    w.add_topic("/diagnostics", DA, [default_qos()])
    w.write("/diagnostics", _ser(_diag(PLAN_STATUS, {KEY_PLAN_ID: "s-1", "model": "flexible_joint",
                                                    "robust_parameters": "k"}), DA), T0)
    if with_trajectory:
        pts = [_msg("trajectory_msgs/msg/JointTrajectoryPoint", positions=np.array([0.1 * (1 - t / TF)]),
                    velocities=np.array([0.0]), accelerations=np.array([0.0]), effort=np.array([0.5]),
                    time_from_start=_msg("builtin_interfaces/msg/Duration", sec=int(t), nanosec=int((t % 1) * 1e9)))
               for t in np.linspace(0, TF, 5)]
        # a loaded recorder may log the (latched) trajectory after samples of the move itself
        w.write("/planner_node/joint_trajectory", _ser(_msg(JT, header=_header(0, "plan:s-1"), joint_names=["motor"],
                                                            points=pts), JT), T0 + (3_000_000_000 if trajectory_late else 1000))
    omega = math.sqrt(K)  # the link swings about the held motor
    for i in range(601):  # 6 s at 100 Hz: the move (2 s), then the settle window
        s = i * 0.01
        q2 = A * math.cos(omega * (s - TF)) if s >= TF else 0.1 * (1 - s / TF)
        w2 = -A * omega * math.sin(omega * (s - TF)) if s >= TF else 0.0
        q1 = 0.0 if s >= TF else q2
        js = _msg(JS, header=_header(100.0 + s), name=["motor", "link"], position=np.array([q1, q2]),
                  velocity=np.array([0.0, w2]), effort=np.array([0.0, 0.0]))
        w.write("/joint_states", _ser(js, JS), T0 + 2000 + i * 10_000_000)
    w.write("/diagnostics", _ser(_diag(RESIDUAL_STATUS, {KEY_PLAN_ID: "s-1", KEY_STARTED_AT: "100.0",
                                                        "model_parameters.k": str(K), "residual_energy": "1e-4"}), DA),
            T0 + 7_000_000_000)
    w.close()
    return folder


def test_a_move_is_found_paired_by_plan_id_and_measured(tmp_path):
    moves = analyse(find_moves(_write(tmp_path / "b")), settle=3.0)
    assert len(moves) == 1
    mv = moves[0]
    assert mv.plan_type == "robust k" and mv.plan_id == "s-1" and mv.params["k"] == K and mv.start == 100.0
    r = mv.result
    assert r["peak_effort"] == pytest.approx(0.5)
    assert r["peak_to_peak"]["link"] == pytest.approx(2 * A, rel=1e-3) and r["peak_to_peak"]["motor"] == 0.0
    t = np.arange(int(TF * 100), int((TF + 3.0) * 100) + 1) * 0.01 - TF
    dq = -A * np.cos(np.sqrt(K) * t)
    w2 = -A * np.sqrt(K) * np.sin(np.sqrt(K) * t)
    oracle = np.median(0.5 * w2**2 + K * (dq**2 / 2 + dq**4 / 4))
    assert r["residual_energy"] == pytest.approx(oracle, rel=1e-6)
    assert "robust k" in format_table(moves)


def test_a_bag_without_moves_says_so(tmp_path):
    with pytest.raises(BagError, match="no joint_trajectory topic in the bag"):
        w = BagWriter(tmp_path / "empty")
        w.add_topic("/joint_states", "sensor_msgs/msg/JointState", [default_qos()])
        w.close()
        find_moves(tmp_path / "empty")


def test_a_trajectory_logged_after_the_move_samples_is_measured_on_the_plant_clock(tmp_path):
    """The samples of a move are chosen by their stamps against the plant's started_at, not by log time."""
    early = analyse(find_moves(_write(tmp_path / "a")), settle=3.0)[0].result
    late = analyse(find_moves(_write(tmp_path / "b", trajectory_late=True)), settle=3.0)[0].result
    assert late["peak_to_peak"] == pytest.approx(early["peak_to_peak"]) and late["window_s"] == pytest.approx(3.0)
    assert late["residual_energy"] == pytest.approx(early["residual_energy"], rel=1e-12)
