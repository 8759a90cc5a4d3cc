"""Read rosbag2 MCAP bags (this project's, or rosbag2's own) without ROS.

:class:`BagReader` opens a bag folder (``metadata.yaml`` and ``*.mcap``) or a
single ``.mcap`` file, lists its topics with their types and offered QoS, and
iterates its messages in log-time order across split files.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Iterator

import yaml
from mcap.exceptions import McapError
from mcap.reader import make_reader
from zstandard import ZstdError

from ..errors import BagError
from ..inputs import MAX_BAG_FILE_BYTES, regular_file
from .cdr import decode
from .integrity import MAGIC, CorruptChunk, verify
from .writer import TopicInfo

__all__ = ["header_timeline", "BagReader", "BagMessage", "bag_files", "corrupt_message"]


@dataclass
class BagMessage:
    """One recorded message.

    Attributes
    ----------
    topic, type : str
    log_time, publish_time : int
        ns since the epoch (receive time and the publisher's time).
    data : bytes
        CDR payload.
    sequence : int
    """

    topic: str
    type: str
    log_time: int
    publish_time: int
    data: bytes
    sequence: int = 0

    def decode(self) -> dict[str, Any]:
        """The message as nested dicts (see :func:`robust_planner.bag.cdr.decode`)."""
        return decode(self.data, self.type)


def bag_files(path: Path) -> list[Path]:
    """The MCAP files of a bag folder in split order (``NAME_0``, ``NAME_1``, ..., ``NAME_10``), or ``[path]``
    for a single file; :class:`BagError` for a missing path or a folder without one."""
    if not path.exists():
        raise BagError(f"{path}: no such bag")
    if not path.is_dir():
        return [regular_file(path, "a bag file", BagError, MAX_BAG_FILE_BYTES)]
    files = sorted(path.glob("*.mcap"), key=lambda p: (len(p.name), p.name))
    if not files:
        raise BagError(f"{path}: not a bag folder (no .mcap file in it)")
    for f in files:  # a FIFO or a device would block or never end: refused before any is opened
        regular_file(f, "a bag file", BagError, MAX_BAG_FILE_BYTES)
    return files


def _qos(text: str) -> list[dict[str, Any]]:
    try:
        value = yaml.safe_load(text) if text else []
    except yaml.YAMLError:
        return []
    return value if isinstance(value, list) else []


class BagReader:
    """A bag opened for reading.

    Parameters
    ----------
    path : str or Path
        Bag folder, or one ``.mcap`` file.

    Raises
    ------
    BagError
        Missing path, a folder with no bag in it, a file that is not MCAP, or
        one cut short (no summary: ``robust-planner bag recover`` repairs it).
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        files = bag_files(self.path)
        self.files = files
        self.topics: dict[str, TopicInfo] = {}
        self._summaries = []
        for f in files:
            summary = self._summary(f)
            self._summaries.append(summary)
            counts = summary.statistics.channel_message_counts if summary.statistics else {}
            for cid, ch in summary.channels.items():
                schema = summary.schemas.get(ch.schema_id)
                t = self.topics.setdefault(ch.topic, TopicInfo(
                    ch.topic, schema.name if schema else "", _qos(ch.metadata.get("offered_qos_profiles", "")),
                    ch.metadata.get("topic_type_hash", "")))
                t.count += counts.get(cid, 0)

    @staticmethod
    def _summary(path: Path):
        try:
            with open(path, "rb") as fh:
                head = fh.read(len(MAGIC))
                if head != MAGIC:
                    raise BagError(f"{path}: not an MCAP file")
                fh.seek(0)
                summary = make_reader(fh).get_summary()
        except OSError as exc:
            raise BagError(f"{path}: cannot read: {exc.strerror or exc}") from None
        except (McapError, EOFError, ValueError) as exc:
            raise BagError(f"{path}: truncated or damaged MCAP file ({exc}); "
                           f"run `robust-planner bag recover {path.parent if path.parent.is_dir() else path}`") from None
        if summary is None:
            raise BagError(f"{path}: MCAP file has no summary (cut short?); run `robust-planner bag recover`")
        return summary

    @property
    def message_count(self) -> int:
        return sum(t.count for t in self.topics.values())

    @property
    def start_time(self) -> int:
        times = [s.statistics.message_start_time for s in self._summaries if s.statistics and
                 s.statistics.message_count]
        return min(times) if times else 0

    @property
    def end_time(self) -> int:
        times = [s.statistics.message_end_time for s in self._summaries if s.statistics and
                 s.statistics.message_count]
        return max(times) if times else 0

    def verify(self) -> list[CorruptChunk]:
        """Every chunk of every file decompressed and CRC-checked: the corrupt ones (see :mod:`.integrity`)."""
        return [c for f in self.files for c in verify(f)]

    def check(self) -> None:
        """:class:`BagError` naming the first corrupt chunk, and how many there are, when any is."""
        bad = self.verify()
        if bad:
            raise BagError(corrupt_message(self.path, bad))

    def check_topics(self, topics: Iterable[str] | None) -> list[str] | None:
        """``topics`` checked against the bag; :class:`BagError` naming an unknown one."""
        if topics is None:
            return None
        out = list(topics)
        for t in out:
            if t not in self.topics:
                raise BagError(f"unknown topic {t!r} in {self.path} (topics: {', '.join(sorted(self.topics))})")
        return out

    def messages(self, topics: Iterable[str] | None = None) -> Iterator[BagMessage]:
        """Messages of ``topics`` (all when None) in log-time order, file after file."""
        wanted = self.check_topics(topics)
        for f in self.files:
            try:
                with open(f, "rb") as fh:
                    for schema, channel, msg in make_reader(fh, validate_crcs=True).iter_messages(
                            topics=wanted, log_time_order=True):
                        yield BagMessage(channel.topic, schema.name if schema else "", msg.log_time,
                                         msg.publish_time, bytes(msg.data), msg.sequence)
            except OSError as exc:
                raise BagError(f"{f}: cannot read: {exc.strerror or exc}") from None
            except (McapError, EOFError, ValueError, ZstdError) as exc:
                bad = verify(f)
                if bad:
                    raise BagError(corrupt_message(self.path, bad)) from None
                raise BagError(f"{f}: damaged MCAP file ({exc}); run `robust-planner bag recover`") from None


def corrupt_message(bag: Path, bad: list[CorruptChunk]) -> str:
    """One line: the first corrupt chunk, the count, and the way out."""
    more = f" (and {len(bad) - 1} more corrupt chunk(s))" if len(bad) > 1 else ""
    return (f"{bad[0].describe()}{more}; `robust-planner bag recover {bag}` writes a copy without "
            f"the corrupt chunks")


def header_timeline(bag: str | Path, topic: str) -> tuple[Any, Any]:
    """``(stamps, log_times)`` of every message of ``topic`` (one with a ``header``), both in s, shape (K,).

    For a bag recorded on simulated time both are plant time, and their difference is the recorder's lag.
    """
    import numpy as np

    stamps, logs = [], []
    for m in BagReader(bag).messages([topic]):
        h = m.decode()["header"]["stamp"]
        stamps.append(h["sec"] + h["nanosec"] * 1e-9)
        logs.append(m.log_time * 1e-9)
    return np.array(stamps), np.array(logs)
