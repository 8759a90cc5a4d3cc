"""Message definitions: the dependency text rosbag2 stores, and the refusals."""
import pytest
from robust_planner.bag import msgdef
from robust_planner.errors import BagError


# --- message definitions and CDR ----------------------------------------------------------------
@pytest.mark.parametrize("typename, deps", [
    ("sensor_msgs/msg/JointState", ["std_msgs/Header", "builtin_interfaces/Time"]),
    ("trajectory_msgs/msg/JointTrajectory", ["std_msgs/Header", "builtin_interfaces/Time",
                                             "trajectory_msgs/JointTrajectoryPoint", "builtin_interfaces/Duration"]),
    ("rosgraph_msgs/msg/Clock", ["builtin_interfaces/Time"]),
    ("diagnostic_msgs/msg/DiagnosticArray", ["diagnostic_msgs/DiagnosticStatus", "diagnostic_msgs/KeyValue",
                                             "std_msgs/Header", "builtin_interfaces/Time"]),
])
def test_full_text_lists_dependencies_like_rosbag2(typename, deps):
    text = msgdef.full_text(typename)
    assert [ln[5:] for ln in text.splitlines() if ln.startswith("MSG: ")] == deps
    assert text.count("=" * 80 + "\nMSG: ") == len(deps)
    assert text.startswith(msgdef.definition(typename))


@pytest.mark.parametrize("name, match", [
    ("no_slash", "must be pkg/msg/Type"),
    ("nonexistent_pkg/msg/Thing", "no message definition for nonexistent_pkg/msg/Thing"),
])
def test_msgdef_errors(name, match):
    with pytest.raises(BagError, match=match):
        msgdef.full_text(name)
