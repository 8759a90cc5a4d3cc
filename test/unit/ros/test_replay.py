"""replay's option parsing and its publishers' QoS, without DDS (the timing itself: test/integration/test_bag_ros.py)."""
import pytest
from rclpy.qos import DurabilityPolicy, HistoryPolicy, ReliabilityPolicy

from robust_planner.errors import BagError
from robust_planner.ros.replay import parse_remaps, parse_wait_for, publisher_qos


@pytest.mark.parametrize("items, want", [
    (["/a:=/b"], {"/a": "/b"}),
    (["/planner_node/joint_trajectory:=/arm/jt", "x:=y"], {"/planner_node/joint_trajectory": "/arm/jt", "x": "y"}),
    ([], {}),
])
def test_remaps_are_read(items, want):
    assert parse_remaps(items) == want


@pytest.mark.parametrize("item, match", [
    ("/a=/b", "--remap expects FROM:=TO, got '/a=/b'"),
    (":=/b", "--remap expects FROM:=TO"),
    ("/a:=/b c", "'/b c' is not a valid ROS topic name"),
    ("/1a:=/b", "'/1a' is not a valid ROS topic name"),
])
def test_a_bad_remap_is_one_line(item, match):
    with pytest.raises(BagError, match=match):
        parse_remaps([item])


@pytest.mark.parametrize("items, want", [(["/a", "/b=3"], {"/a": 1, "/b": 3}), ([], {})])
def test_wait_for_is_read(items, want):
    assert parse_wait_for(items) == want


@pytest.mark.parametrize("item, match", [("/a=0", r"N must be an integer in \[1, 1000\]"),
                                         ("/a=x", "N must be an integer"), ("a b", "expects TOPIC or TOPIC=N")])
def test_a_bad_wait_for_is_one_line(item, match):
    with pytest.raises(BagError, match=match):
        parse_wait_for([item])


@pytest.mark.parametrize("recorded, history", [
    ({"reliability": "reliable", "durability": "volatile", "depth": 10}, HistoryPolicy.KEEP_ALL),
    ({"reliability": "reliable", "durability": "transient_local", "depth": 1}, HistoryPolicy.KEEP_LAST),
    ({"reliability": "best_effort", "durability": "volatile", "depth": 5}, HistoryPolicy.KEEP_LAST),
])
def test_a_reliable_volatile_topic_is_replayed_keeping_every_sample(recorded, history):
    q = publisher_qos(recorded)
    assert q.history == history
    assert q.reliability == ReliabilityPolicy[recorded["reliability"].upper()]
    assert q.durability == DurabilityPolicy[recorded["durability"].upper()]
