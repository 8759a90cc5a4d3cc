"""QoS profiles <-> rosbag2's stored QoS dicts, and the recorder's subscription QoS (rclpy objects, no DDS)."""
import pytest
from rclpy.duration import Duration
from rclpy.qos import DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile, ReliabilityPolicy

from robust_planner.ros.qos import SERVICE_DEPTH, SERVICE_QOS, qos_from_dict, qos_to_dict, subscription_qos

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                     liveliness=LivelinessPolicy.AUTOMATIC)
SENSOR = QoSProfile(depth=5, reliability=ReliabilityPolicy.BEST_EFFORT, durability=DurabilityPolicy.VOLATILE,
                    liveliness=LivelinessPolicy.AUTOMATIC)


@pytest.mark.parametrize("profile", [
    LATCHED,
    SENSOR,
    QoSProfile(depth=7, deadline=Duration(seconds=1, nanoseconds=5), lifespan=Duration(seconds=3),
               liveliness=LivelinessPolicy.MANUAL_BY_TOPIC, liveliness_lease_duration=Duration(seconds=2)),
])
def test_a_stored_profile_is_replayed_as_recorded(profile):
    back = qos_from_dict(qos_to_dict(profile))
    for field in ("history", "depth", "reliability", "durability", "deadline", "lifespan", "liveliness",
                  "liveliness_lease_duration"):
        assert getattr(back, field) == getattr(profile, field), field


def test_a_system_default_is_replayed_as_what_it_resolves_to():
    q = qos_from_dict(qos_to_dict(QoSProfile(depth=1)))  # liveliness SYSTEM_DEFAULT
    assert q.liveliness == LivelinessPolicy.AUTOMATIC and q.reliability == ReliabilityPolicy.RELIABLE


def test_the_stored_form_is_rosbag2s():
    d = qos_to_dict(LATCHED)
    assert (d["history"], d["depth"], d["reliability"], d["durability"]) == ("keep_last", 1, "reliable",
                                                                               "transient_local")
    assert d["deadline"] == {"sec": 2147483647, "nsec": 4294967295}  # infinite, as rosbag2 writes it


@pytest.mark.parametrize("stored", [None, {}, {"reliability": "system_default", "durability": "bogus", "depth": 0},
                                    {"history": 3, "deadline": "soon"}])
def test_a_damaged_or_missing_profile_gives_the_defaults(stored):
    q = qos_from_dict(stored)
    assert (q.history, q.reliability, q.durability) == (HistoryPolicy.KEEP_LAST, ReliabilityPolicy.RELIABLE,
                                                        DurabilityPolicy.VOLATILE)
    assert q.depth >= 1 and q.deadline == Duration()


@pytest.mark.parametrize("offered, reliability, durability, history", [
    ([LATCHED], ReliabilityPolicy.RELIABLE, DurabilityPolicy.TRANSIENT_LOCAL, HistoryPolicy.KEEP_ALL),
    ([LATCHED, SENSOR], ReliabilityPolicy.BEST_EFFORT, DurabilityPolicy.VOLATILE, HistoryPolicy.KEEP_LAST),
    ([], ReliabilityPolicy.RELIABLE, DurabilityPolicy.VOLATILE, HistoryPolicy.KEEP_ALL),
])
def test_the_recorder_matches_every_publisher(offered, reliability, durability, history):
    """A reliable stream is kept whole (KEEP_ALL: flow control, no overwrite); a best-effort one keeps 1000."""
    q = subscription_qos(offered)
    assert (q.reliability, q.durability, q.history, q.depth) == (reliability, durability, history, 1000)


def test_the_servers_keep_a_burst_of_requests():
    """Deeper than rclpy's service default (10), reliable, volatile: a burst of callers is queued, not lost."""
    assert SERVICE_DEPTH >= 200
    assert (SERVICE_QOS.history, SERVICE_QOS.depth, SERVICE_QOS.reliability, SERVICE_QOS.durability) == (
        HistoryPolicy.KEEP_LAST, SERVICE_DEPTH, ReliabilityPolicy.RELIABLE, DurabilityPolicy.VOLATILE)
