"""Bag test helpers shared by the unit and integration tiers: independent readers and validators, test bags."""
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from robust_planner.bag import cdr
from robust_planner.bag.writer import BagOptions, BagWriter, default_qos

rosbags_highlevel = pytest.importorskip("rosbags.highlevel")
from mcap.reader import make_reader  # noqa: E402
from mcap_ros2.decoder import DecoderFactory  # noqa: E402
from rosbags.typesys import Stores, get_typestore  # noqa: E402

TS = get_typestore(Stores.ROS2_JAZZY)
DOCTOR = Path(sys.executable).with_name("pymcap-cli")
JS = "sensor_msgs/msg/JointState"


def doctor(path: Path) -> dict:
    """pymcap-cli doctor's summary of ``path`` (an independent MCAP validator)."""
    out = subprocess.run([str(DOCTOR), "doctor", "--format", "jsonl", str(path)], capture_output=True, text=True,
                         timeout=120)
    lines = [json.loads(x) for x in out.stdout.splitlines() if x.startswith("{")]
    summary = next(x for x in lines if x["type"] == "summary")
    assert out.returncode == 0 and summary["errors"] == 0 and summary["warnings"] == 0, out.stdout
    return summary


def mcap_ros2_read(path: Path, topics=None) -> list:
    """(channel, message record, decoded ROS message) by the mcap_ros2 decoder."""
    with open(path, "rb") as fh:
        return [(c, m, d) for _, c, m, d in make_reader(fh, decoder_factories=[DecoderFactory()])
                .iter_decoded_messages(topics=topics)]


def rosbags_read(folder: Path) -> list[tuple[str, int, object]]:
    with rosbags_highlevel.AnyReader([folder]) as r:
        return [(c.topic, t, r.deserialize(raw, c.msgtype)) for c, t, raw in r.messages()]


def js_bytes(i: int, stale: bool = True) -> bytes:
    """A JointState serialized by rosbags, with 7 stale bytes appended as rclpy does when ``stale``."""
    Msg = TS.types[JS]
    H, T = TS.types["std_msgs/msg/Header"], TS.types["builtin_interfaces/msg/Time"]
    m = Msg(header=H(stamp=T(sec=i, nanosec=7), frame_id="f" * (i % 3)), name=["motor", "link"],
            position=np.array([float(i), 0.5]), velocity=np.array([0.0, -1.0]), effort=np.array([], float))
    return bytes(TS.serialize_cdr(m, JS)) + (b"\xaa" * 7 if stale else b"")


def write_bag(folder: Path, n: int = 200, **kw) -> BagWriter:
    w = BagWriter(folder, BagOptions(**kw))
    w.add_topic("/joint_states", JS, [default_qos()])
    w.add_topic("/clock", "rosgraph_msgs/msg/Clock", [default_qos("best_effort")])
    clock = TS.types["rosgraph_msgs/msg/Clock"](clock=TS.types["builtin_interfaces/msg/Time"](sec=0, nanosec=0))
    for i in range(n):
        t = 1_700_000_000_000_000_000 + i * 10_000_000
        w.write("/joint_states", cdr.exact(js_bytes(i), JS), t, t - 1000, i)
        if i % 10 == 0:
            clock.clock.sec = i
            w.write("/clock", bytes(TS.serialize_cdr(clock, "rosgraph_msgs/msg/Clock")), t + 1)
    w.close()
    return w


def _chunk_offsets(path: Path) -> list[int]:
    """Byte offsets of the chunk records of an MCAP file (an independent scan with mcap's StreamReader)."""
    from mcap.records import Chunk
    from mcap.stream_reader import StreamReader

    offsets = []
    with open(path, "rb") as fh:
        records = StreamReader(fh, emit_chunks=True).records
        while True:
            at = fh.tell()
            try:
                rec = next(records)
            except StopIteration:
                return offsets
            if isinstance(rec, Chunk):
                offsets.append(at)


def _corrupt(folder: Path, chunk: int, how: str) -> int:
    """Alter chunk ``chunk`` of the bag's first file; returns its offset."""
    f = sorted(folder.glob("*.mcap"))[0]
    data = bytearray(f.read_bytes())
    at = _chunk_offsets(f)[chunk]
    if how == "zeros":  # 256 bytes overwritten inside the compressed data
        data[at + 200:at + 456] = bytes(256)
    else:  # one bit flipped: zstd may still decompress it, the CRC must catch it
        data[at + 300] ^= 0x10
    f.write_bytes(bytes(data))
    return at


def _truncate(src: Path, dst: Path, fraction: float) -> None:
    data = src.read_bytes()
    dst.write_bytes(data[: int(len(data) * fraction)])
