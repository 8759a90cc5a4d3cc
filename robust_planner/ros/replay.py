"""``robust-planner replay BAG``: republish a bag onto the graph with its original timing and QoS.

Each recorded topic gets a publisher with its recorded offered QoS (so a
replayed ``joint_trajectory`` is reliable and transient local, as live) and
its messages are published as their exact CDR bytes, at
``start + (log_time - first_log_time) / rate`` on the wall clock. Options:
rate factor, start offset into the bag, loop, topic selection, remapping,
and ``/clock`` (bag time) for sim-time consumers.
"""
from __future__ import annotations

import gc
import signal
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from . import isolate_dds

isolate_dds()

import rclpy  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402

from ..bag.reader import BagReader  # noqa: E402
from ..errors import BagError  # noqa: E402
from .qos import qos_from_dict  # noqa: E402
from .recorder_node import message_class  # noqa: E402

__all__ = ["ReplayOptions", "replay", "parse_remaps"]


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
    delay : float
        Seconds to wait after creating the publishers (discovery) before the first message.
    """

    rate: float = 1.0
    start_offset: float = 0.0
    loop: bool = False
    topics: list[str] | None = None
    remap: dict[str, str] = field(default_factory=dict)
    clock_hz: float = 0.0
    delay: float = 1.0


_TOPIC = __import__("re").compile(r"/?[A-Za-z_~][A-Za-z0-9_]*(/[A-Za-z_][A-Za-z0-9_]*)*")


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


def replay(bag: str | Path, opts: ReplayOptions) -> int:
    """Replay ``bag``; returns the number of messages published. Blocks until done (or SIGINT/SIGTERM)."""
    reader = BagReader(bag)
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
    rclpy.init(args=[])
    stop = [False]

    def on_signal(*_: object) -> None:
        stop[0] = True

    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGINT, on_signal)
    node = rclpy.create_node("replay", start_parameter_services=False)
    published = 0
    try:
        pubs = {}
        for t in topics:
            info = reader.topics[t]
            qos = qos_from_dict(info.qos[0] if info.qos else None)
            pubs[t] = node.create_publisher(message_class(info.type), opts.remap.get(t, t), qos)
        # reliable: matches rclpy's best-effort TimeSource subscription and reliable ones alike
        clock_pub = node.create_publisher(Clock, "/clock", QoSProfile(
            depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)) \
            if opts.clock_hz else None
        _sleep_until(time.monotonic() + opts.delay, stop)
        # a full garbage collection of this process's heap takes tens of ms: keep it out of the timed loop
        gc.collect()
        gc.freeze()
        gc.disable()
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
        time.sleep(0.2)  # let reliable writers hand the last samples over
    finally:
        gc.enable()
        node.destroy_node()
        rclpy.try_shutdown()
    print(f"replayed {published} messages from {reader.path} at rate {opts.rate:g}", file=sys.stderr)
    return published
