"""The ROS message conversions (robust_planner/ros/messages.py) without DDS: samples to JointTrajectory and
back, for one actuated joint and for two."""
import numpy as np
import pytest

pytest.importorskip("trajectory_msgs")

from robust_planner.dynamics.profile import Samples  # noqa: E402
from robust_planner.ros.messages import samples_to_trajectory, trajectory_to_move  # noqa: E402


def _samples():
    t = np.array([0.0, 0.5, 1.0])
    pos = np.array([[0.0, 0.0, 0.0], [0.2, -0.1, 0.01], [0.4, -0.2, 0.0]])
    eff = np.array([[1.0, -2.0, 0.0], [0.5, -1.0, 0.0], [0.0, 0.0, 0.0]])
    return Samples(t, ["x", "y", "swing"], pos, pos * 2, pos * 3, eff[:, 0], eff)


def test_two_actuated_joints_carry_their_own_effort_and_come_back_as_columns():
    msg = samples_to_trajectory(_samples(), [0, 1], True)
    assert list(msg.joint_names) == ["x", "y"]
    assert [list(p.effort) for p in msg.points] == [[1.0, -2.0], [0.5, -1.0], [0.0, 0.0]]
    move = trajectory_to_move(msg, ["x", "y"])
    np.testing.assert_array_equal(move.position, [[0.0, 0.0], [0.2, -0.1], [0.4, -0.2]])
    np.testing.assert_array_equal(move.effort, [[1.0, -2.0], [0.5, -1.0], [0.0, 0.0]])
    one = trajectory_to_move(msg, "y")
    np.testing.assert_array_equal(one.position, [0.0, -0.1, -0.2])  # one joint: 1-D samples, as before
    np.testing.assert_array_equal(one.effort, [-2.0, -1.0, 0.0])


@pytest.mark.parametrize("joints, effort, match", [
    (["x", "z"], True, "trajectory has no joint 'z'"),
    ("swing", True, "trajectory has no joint 'swing'"),
])
def test_a_missing_joint_is_named(joints, effort, match):
    msg = samples_to_trajectory(_samples(), [0, 1], effort)
    with pytest.raises(ValueError, match=match):
        trajectory_to_move(msg, joints)


def test_a_trajectory_without_effort_has_none():
    move = trajectory_to_move(samples_to_trajectory(_samples(), [0, 1], False), ["x", "y"])
    assert move.effort is None and move.velocity.shape == (3, 2)
