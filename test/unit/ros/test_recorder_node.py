"""The recorder's message classes by type name (the rclpy classes it subscribes with), without DDS."""
import pytest

from robust_planner.ros.recorder_node import message_class


@pytest.mark.parametrize("typename", ["sensor_msgs/msg/JointState", "trajectory_msgs/msg/JointTrajectory",
                                      "diagnostic_msgs/msg/DiagnosticArray", "rosgraph_msgs/msg/Clock"])
def test_a_type_name_gives_its_message_class(typename):
    cls = message_class(typename)
    assert cls.__name__ == typename.rsplit("/", 1)[1] and cls.__module__.startswith(typename.split("/")[0])


@pytest.mark.parametrize("typename, exc", [("sensor_msgs/msg/NoSuchMessage", AttributeError),
                                           ("no_such_pkg/msg/X", ImportError), ("JointState", ImportError),
                                           ("std_srvs/srv/Trigger", ImportError)])
def test_an_unknown_type_fails_as_the_recorder_expects(typename, exc):
    """The recorder logs an ImportError or AttributeError and records the other topics."""
    with pytest.raises(exc):
        message_class(typename)
