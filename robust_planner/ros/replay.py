"""``robust-planner replay BAG``: republish a bag onto the graph with its original timing and QoS.

Each recorded topic gets a publisher with its recorded offered QoS (so a
replayed ``joint_trajectory`` is reliable and transient local, as live) and
its messages are published as their exact CDR bytes, at
``start + (log_time - first_log_time) / rate`` on the wall clock. Options:
rate factor, start offset into the bag, loop, topic selection, remapping,
and ``/clock`` (bag time) for sim-time consumers.

Nothing is lost on the way (for a reliable topic): a reliable, volatile topic is published with
history keep-all, so a burst never overwrites a sample a subscriber has not acknowledged yet (a
recorded keep-last depth is kept for transient-local topics, whose depth is what late joiners get).
Before the first message, replay waits (up to ``wait_timeout``) until the graph it discovers has been
still for :data:`GRAPH_SETTLE` s and each of its publishers has matched every subscriber (of a compatible
QoS) that the graph shows for its topic: a subscriber already running when replay starts gets every
message, with no flag. ``wait_for`` also waits for subscribers that have not started yet (a count per
topic; past ``wait_timeout`` nothing is published). After the last message it waits until every
subscriber has acknowledged every reliable sample (up to ``ack_timeout``) before it destroys its publishers.
"""
from __future__ import annotations

import gc
import signal
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any


import rclpy
from rclpy.duration import Duration
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from ..bag.reader import BagReader
from ..errors import BagError
from .qos import qos_from_dict
from .recorder_node import message_class

__all__ = ["ReplayOptions", "replay", "parse_remaps", "parse_wait_for", "publisher_qos"]


@dataclass
class ReplayOptions:
    """How to replay.

    Attributes
    ----------
    rate : float
        Speed factor (> 0); 2.0 replays twice as fast.
    start_offset : float
        Seconds into the bag to start from (>= 0).
    loop : bool
        Start over at the end, until stopped.
    topics : list of str or None
        Recorded topics to replay (None: all).
    remap : dict of str to str
        Recorded topic -> topic to publish on.
    clock_hz : float
        Publish ``/clock`` with the bag time at this rate (0: no clock).
    delay : float or None
        Seconds to wait after the subscribers are matched before the first message; None: 0.
    wait_for : dict of str to int
        Published topic (after remapping) -> subscribers it must have matched before the first message.
    wait_timeout : float
        Seconds to wait for ``wait_for``; beyond it, :class:`BagError` and nothing is published.
    ack_timeout : float
        Seconds to wait at the end for every reliable sample to be acknowledged (a warning on
        stderr names the topics still waiting then).
    merge : bool
        Read every file of the bag folder, also those its metadata.yaml does not list.
    """

    rate: float = 1.0
    start_offset: float = 0.0
    loop: bool = False
    topics: list[str] | None = None
    remap: dict[str, str] = field(default_factory=dict)
    clock_hz: float = 0.0
    delay: float | None = None
    wait_for: dict[str, int] = field(default_factory=dict)
    wait_timeout: float = 10.0
    ack_timeout: float = 30.0
    merge: bool = False


_TOPIC = __import__("re").compile(r"/?[A-Za-z_~][A-Za-z0-9_]*(/[A-Za-z_][A-Za-z0-9_]*)*")


def parse_wait_for(items: list[str]) -> dict[str, int]:
    """``["/a", "/b=2"]`` -> ``{"/a": 1, "/b": 2}``; :class:`BagError` for a malformed item."""
    out = {}
    for item in items:
        name, sep, count = item.partition("=")
        if not _TOPIC.fullmatch(name):
            raise BagError(f"--wait-for expects TOPIC or TOPIC=N, got {item!r}")
        try:
            n = int(count) if sep else 1
        except ValueError:
            n = -1
        if not 1 <= n <= 1000:
            raise BagError(f"--wait-for {item!r}: N must be an integer in [1, 1000]")
        out[name] = n
    return out


def publisher_qos(recorded: dict | None) -> QoSProfile:
    """The replay publisher's QoS: the recorded offered profile, keep-all when reliable and volatile."""
    qos = qos_from_dict(recorded)
    if qos.reliability == ReliabilityPolicy.RELIABLE and qos.durability == DurabilityPolicy.VOLATILE:
        qos.history = HistoryPolicy.KEEP_ALL
    return qos


def _wait_matched(pubs: dict[str, Any], wait_for: dict[str, int], timeout: float, stop: list[bool]) -> None:
    deadline = time.monotonic() + timeout
    while not stop[0]:
        short = {t: (pubs[t].get_subscription_count(), n) for t, n in wait_for.items()
                 if pubs[t].get_subscription_count() < n}
        if not short:
            return
        if time.monotonic() > deadline:
            raise BagError(f"timed out after {timeout:g} s waiting for subscribers: " + ", ".join(
                f"{t} has {have} of {n}" for t, (have, n) in short.items()) + "; nothing was replayed")
        time.sleep(0.01)


GRAPH_SETTLE = 0.5
"""(s) How long the discovered graph must stay unchanged before replay takes it as complete."""
GRAPH_ALONE = 1.5
"""(s) How long replay looks for the rest of the graph when it has discovered no other node at all."""


def _wait_graph(node: Any, pubs: dict[str, Any], timeout: float, stop: list[bool]) -> list[str]:
    """Wait until every subscriber the graph shows (compatible QoS) is matched and the graph is still.

    Returns the topics with subscribers still unmatched after ``timeout`` s (empty when all matched).
    """
    from rclpy.qos import QoSCompatibility, qos_check_compatible

    t0 = time.monotonic()
    last: Any = None
    since = t0
    while not stop[0]:
        seen, short = [], []
        for topic, pub in pubs.items():
            subs = [s for s in node.get_subscriptions_info_by_topic(topic)
                    if qos_check_compatible(pub.qos_profile, s.qos_profile)[0] != QoSCompatibility.ERROR]
            seen.append((topic, len(subs)))
            if pub.get_subscription_count() < len(subs):
                short.append(topic)
        others = [n for n in node.get_node_names_and_namespaces() if n != (node.get_name(), node.get_namespace())]
        state = (tuple(seen), tuple(sorted(others)))
        now = time.monotonic()
        if state != last:
            last, since = state, now
        if not short and now - since >= GRAPH_SETTLE and (others or now - t0 >= GRAPH_ALONE):
            return []
        if now - t0 > timeout:
            return short
        time.sleep(0.01)
    return []


def _wait_acked(pubs: dict[str, Any], timeout: float) -> list[str]:
    """Wait for every reliable publisher's samples to be acknowledged; the topics still waiting."""
    deadline = time.monotonic() + timeout
    late = []
    for t, pub in pubs.items():
        if pub.qos_profile.reliability != ReliabilityPolicy.RELIABLE:
            continue
        left = max(deadline - time.monotonic(), 0.0)
        if not pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9))):
            late.append(t)
    return late


def parse_remaps(items: list[str]) -> dict[str, str]:
    """``["/a:=/b", ...]`` -> ``{"/a": "/b"}``; :class:`BagError` for a malformed item."""
    out = {}
    for item in items:
        src, sep, dst = item.partition(":=")
        if not sep or not src or not dst:
            raise BagError(f"--remap expects FROM:=TO, got {item!r}")
        for name in (src, dst):
            if not _TOPIC.fullmatch(name):
                raise BagError(f"--remap {item!r}: {name!r} is not a valid ROS topic name")
        out[src] = dst
    return out


def _sleep_until(target: float, stop: list[bool]) -> None:
    """Sleep to ``target`` (monotonic s): coarse sleeps, then a short spin for sub-ms accuracy."""
    while not stop[0]:
        left = target - time.monotonic()
        if left <= 0:
            return
        time.sleep(left - 0.002 if left > 0.003 else 0)


def _checked_topics(reader: BagReader, opts: ReplayOptions) -> list[str]:
    """The recorded topics to replay, every option checked against the bag (BagError before any ROS work)."""
    topics = reader.check_topics(opts.topics) or sorted(reader.topics)
    for src in opts.remap:
        reader.check_topics([src])
    if not opts.rate > 0:
        raise BagError(f"--rate must be > 0, got {opts.rate}")
    if opts.start_offset < 0:
        raise BagError(f"--start-offset must be >= 0 s, got {opts.start_offset}")
    if opts.clock_hz < 0:
        raise BagError(f"--clock must be >= 0 Hz, got {opts.clock_hz}")
    if opts.clock_hz and "/clock" in topics:
        topics.remove("/clock")  # replaced by the replay's own clock
    published_as: dict[str, str] = {}
    for t in topics:  # one type per published topic: two on one name would be refused by the middleware
        target = opts.remap.get(t, t)
        other = published_as.get(target)
        if other is not None and reader.topics[other].type != reader.topics[t].type:
            raise BagError(f"--remap: {t} ({reader.topics[t].type}) would be published on {target}, which already "
                           f"carries {other} ({reader.topics[other].type}); remap it to a topic of its own")
        published_as[target] = t
    if opts.clock_hz:
        if "/clock" in published_as and reader.topics[published_as["/clock"]].type != "rosgraph_msgs/msg/Clock":
            raise BagError(f"--clock publishes /clock, which --remap gives to {published_as['/clock']}; "
                           "remap it to a topic of its own")
        published_as["/clock"] = "/clock"
    for t in opts.wait_for:
        if t not in published_as:
            raise BagError(f"--wait-for {t}: not a topic this replay publishes (it publishes: "
                           f"{', '.join(sorted(published_as))})")
    reader.check()  # a corrupt chunk is refused before anything is published
    return topics


def _publish_timed(reader: BagReader, topics: list[str], pubs: dict[str, Any], clock_pub: Any,
                   opts: ReplayOptions, stop: list[bool]) -> int:
    """Publish at ``start + (log_time - first) / rate`` (absolute targets), with /clock between; the count."""
    published = 0
    first = reader.start_time + int(opts.start_offset * 1e9)
    while not stop[0]:
        wall0 = time.monotonic()
        next_clock = wall0
        for msg in reader.messages(topics):
            if msg.log_time < first:
                continue
            target = wall0 + (msg.log_time - first) / 1e9 / opts.rate
            while clock_pub is not None and next_clock < target and not stop[0]:
                _sleep_until(next_clock, stop)
                bag_ns = first + int((next_clock - wall0) * opts.rate * 1e9)
                c = Clock()
                c.clock.sec, c.clock.nanosec = divmod(bag_ns, 10**9)
                clock_pub.publish(c)
                next_clock += 1.0 / opts.clock_hz
            _sleep_until(target, stop)
            if stop[0]:
                break
            pubs[msg.topic].publish(msg.data)
            published += 1
        if not opts.loop:
            break
    return published


def replay(bag: str | Path, opts: ReplayOptions) -> int:
    """Replay ``bag``; returns the number of messages published. Blocks until done (or SIGINT/SIGTERM)."""
    reader = BagReader(bag, opts.merge)
    topics = _checked_topics(reader, opts)
    delay = opts.delay if opts.delay is not None else 0.0
    rclpy.init(args=[])
    stop = [False]

    def on_signal(*_: object) -> None:
        stop[0] = True

    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGINT, on_signal)
    node = rclpy.create_node("replay", start_parameter_services=False)
    published = 0
    late: list[str] = []
    try:
        pubs = {}
        for t in topics:
            info = reader.topics[t]
            pubs[t] = node.create_publisher(message_class(info.type), opts.remap.get(t, t),
                                            publisher_qos(info.qos[0] if info.qos else None))
        # reliable: matches rclpy's best-effort TimeSource subscription and reliable ones alike
        clock_pub = node.create_publisher(Clock, "/clock", QoSProfile(
            depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)) \
            if opts.clock_hz else None
        by_name = {opts.remap.get(t, t): p for t, p in pubs.items()}
        if clock_pub is not None:
            by_name["/clock"] = clock_pub
        _wait_matched(by_name, opts.wait_for, opts.wait_timeout, stop)
        for t in _wait_graph(node, by_name, opts.wait_timeout, stop):
            print(f"replay: warning: {t}: a subscriber in the graph was not matched within {opts.wait_timeout:g} s; "
                  "replaying anyway", file=sys.stderr)
        _sleep_until(time.monotonic() + delay, stop)
        # a full garbage collection of this process's heap takes tens of ms: keep it out of the timed loop
        gc.collect()
        gc.freeze()
        gc.disable()
        published = _publish_timed(reader, topics, pubs, clock_pub, opts, stop)
        gc.enable()
        late = _wait_acked({opts.remap.get(t, t): p for t, p in pubs.items()},
                           opts.ack_timeout if not stop[0] else min(opts.ack_timeout, 1.0))
        if clock_pub is not None:
            _wait_acked({"/clock": clock_pub}, 0.5)
    finally:
        gc.enable()
        node.destroy_node()
        rclpy.try_shutdown()
    for t in late:
        print(f"replay: warning: {t}: not every sample was acknowledged within {opts.ack_timeout:g} s "
              f"(a subscriber left, or is too slow)", file=sys.stderr)
    print(f"replayed {published} messages from {reader.path} at rate {opts.rate:g}", file=sys.stderr)
    return published
