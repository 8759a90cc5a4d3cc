"""``recorder_node``: record topics into a rosbag2-layout MCAP bag. See ``msg_docs/recorder_node.md``.

Subscribes, as their publishers appear, to the topics of ``topics`` (with a
QoS compatible with every offered profile: reliable and transient local
where the publishers are), and writes every message it receives, with its
exact CDR bytes, its receive time as log time (on the node's clock: wall
time, or with ``use_sim_time`` the ``/clock`` time, as ``ros2 bag record
--use-sim-time`` does) and the publisher's source time as publish time, through :class:`robust_planner.bag.writer.BagWriter`.
SIGINT or SIGTERM finalise the bag (summary, indexes, metadata.yaml).
"""
from __future__ import annotations

import importlib
import time
from pathlib import Path
from typing import Any



from .delivery import ServingNode
from ..bag.cdr import exact
from ..bag.writer import BagOptions, BagWriter
from ..errors import BagError, PlannerError
from ..files.parameters import DEFAULT_BAG, DEFAULT_TOPICS, RECORDER
from .common import declare_table, log_environment, run_node, table_values
from .qos import qos_to_dict, subscription_qos

__all__ = ["RecorderNode", "DEFAULT_TOPICS", "main", "message_class"]



def message_class(typename: str) -> Any:
    """The rclpy message class of ``pkg/msg/Type``; ImportError (or AttributeError) when there is none."""
    parts = typename.split("/")
    if len(parts) != 3 or parts[1] != "msg":
        raise ImportError(f"not a message type name (pkg/msg/Type): {typename!r}")
    return getattr(importlib.import_module(f"{parts[0]}.msg"), parts[2])


class RecorderNode(ServingNode):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__("recorder_node", **kwargs)
        log_environment(self, "recorder")
        declare_table(self, RECORDER)
        v = table_values(self, RECORDER, "recorder_node")
        gp = self.get_parameter
        bad = [t for t in v["topics"] if not t.startswith("/")]
        if bad or not v["topics"]:
            raise SystemExit(f"recorder_node: invalid parameters: topics must be absolute topic names, got "
                             f"{v['topics'][:5]}")
        out = v["output"] or time.strftime(DEFAULT_BAG)
        try:
            Path(out).parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise SystemExit(f"recorder_node: {out}: cannot create its folder: {exc.strerror or exc}") from None
        flush = v["flush_period"]
        tick = min(0.1, flush / 10)
        try:
            self.writer = BagWriter(out, BagOptions(overwrite=v["overwrite"], max_bytes=v["max_bag_size"] or None,
                                                    max_duration=v["max_bag_duration"] or None,
                                                    chunk_size=v["chunk_size"], flush_period=flush or None,
                                                    flush_tick=tick if flush else 0.0))
        except PlannerError as exc:
            raise SystemExit(f"recorder_node: {exc}") from None
        self.wanted = list(dict.fromkeys(gp("topics").value))
        self._sim_time = bool(gp("use_sim_time").value)
        self.received: dict[str, int] = {}
        # messages lost in transit, from gaps in each publisher's publication sequence numbers: counted on a
        # topic with one publisher; a number that goes back (a second or restarted publisher) ends the count
        self.missed: dict[str, int] = {}
        self._last_seq: dict[str, int] = {}
        self._subs: dict[str, Any] = {}
        self._timer = self.create_timer(v["discovery_period"], self._discover)
        self._flush_timer = self.create_timer(tick, lambda: self._guard(self.writer.flush_due)) if flush else None
        self._discover()
        self.get_logger().info(f"recording {', '.join(self.wanted)} to {self.writer.folder}")

    def _discover(self) -> None:
        for topic in self.wanted:
            if topic in self._subs:
                continue
            pubs = self.get_publishers_info_by_topic(topic)
            if not pubs:
                continue
            typename = pubs[0].topic_type
            try:
                cls = message_class(typename)
                self.writer.add_topic(topic, typename, [qos_to_dict(p.qos_profile) for p in pubs],
                                      str(getattr(pubs[0], "topic_type_hash", "") or ""))
            except (PlannerError, ImportError, AttributeError) as exc:
                self.get_logger().error(f"cannot record {topic} ({typename}): {exc}")
                self._subs[topic] = None
                continue
            self.received[topic] = 0
            if len(pubs) == 1:
                self.missed[topic] = 0

            def callback(data: bytes, info: dict, topic: str = topic, typename: str = typename) -> None:
                now = self.get_clock().now().nanoseconds if self._sim_time else time.time_ns()
                src = info.get("source_timestamp") if isinstance(info, dict) else None
                # publish time: the publisher's source time, on the wall clock; on sim time that clock differs
                # from the log times', so the receive time stands in (MCAP wants publish_time <= log_time)
                publish = now if (self._sim_time or not src) else int(src)
                seq = int(info.get("publication_sequence_number", 0) or 0) % 2**32 if isinstance(info, dict) else 0
                self._guard(self.writer.write, topic, exact(data, typename), now, publish, seq)
                self.received[topic] += 1  # counted once written: a signal mid-callback cannot skew the count
                self._count_gap(topic, seq)

            self._subs[topic] = self.create_subscription(
                # raw=True hands the callback (bytes, message info); rclpy's annotation knows only (msg)
                cls, topic, callback, subscription_qos([p.qos_profile for p in pubs]), raw=True)  # type: ignore[arg-type]
            self.get_logger().info(f"subscribed {topic} [{typename}]")

    def _count_gap(self, topic: str, seq: int) -> None:
        """Add the numbers skipped before ``seq`` to ``missed[topic]`` (see ``__init__``)."""
        last = self._last_seq.get(topic)
        self._last_seq[topic] = seq
        if topic not in self.missed or last is None or seq == 0:
            return
        if seq <= last:  # another writer: its numbers are its own
            del self.missed[topic]
        else:
            self.missed[topic] += seq - last - 1

    def transit_summary(self) -> str:
        """``none missed in transit`` or ``missed in transit: TOPIC N, ...``, and the topics not checked."""
        gaps = {t: n for t, n in self.missed.items() if n}
        text = ("missed in transit: " + ", ".join(f"{t} {n}" for t, n in gaps.items()) if gaps
                else "none missed in transit")
        unchecked = [t for t in self.received if t not in self.missed]
        return text + (f" (not checked, several publishers: {', '.join(unchecked)})" if unchecked else "")

    def _guard(self, write: Any, *args: Any) -> None:
        """Run a write; a failed one (disk full ...) has finished the bag: stop the node with one line."""
        try:
            write(*args)
        except BagError as exc:
            raise SystemExit(f"recorder_node: {exc}") from None

    def destroy_node(self) -> None:
        """Finalise the bag first: whatever stops the node, the file is complete."""
        self._timer.cancel()
        if self._flush_timer is not None:
            self._flush_timer.cancel()
        self.writer.close()
        total = sum(self.received.values())
        kept = self.writer.message_count  # less than received only after a failed write
        lost = f" (of {total} received: {total - kept} lost to the failed write)" if kept != total else ""
        # the context may already be shut down (SIGTERM): print, rosout is gone
        print(f"[recorder_node] recorded {kept} messages in {self.writer.folder}{lost}: " + ", ".join(
            f"{t} {self.writer.topics[t].count if t in self.writer.topics else n}" for t, n in self.received.items())
            + f"; {self.transit_summary()}", flush=True)
        super().destroy_node()


def main(argv: list[str] | None = None) -> None:
    run_node(RecorderNode, argv)


if __name__ == "__main__":
    main()
