"""Read rosbag2 MCAP bags (this project's, or rosbag2's own) without ROS.

:class:`BagReader` opens a bag folder (``metadata.yaml`` and ``*.mcap``) or a
single ``.mcap`` file, lists its topics with their types and offered QoS, and
iterates its messages in log-time order across split files.
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Iterator

import yaml
from mcap.exceptions import McapError
from mcap.reader import make_reader
from zstandard import ZstdError

from ..errors import BagError
from ..util.inputs import MAX_BAG_FILE_BYTES, read_text, regular_file
from .cdr import decode
from .integrity import MAGIC, CorruptChunk, verify
from .writer import TopicInfo, recording_of

__all__ = ["header_timeline", "BagReader", "BagMessage", "bag_files", "bag_metadata", "corrupt_message"]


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


def bag_files(path: Path, merge: bool = False, damaged_metadata_ok: bool = False) -> list[Path]:
    """The MCAP files of a bag folder in split order (``NAME_0``, ``NAME_1``, ..., ``NAME_10``), or ``[path]``
    for a single file; :class:`BagError` for a missing path or a folder without one.

    A folder's ``metadata.yaml``, when there is one, says which files are the bag's: a file it does not
    list (another recording's, copied in), or one of another recording (its header names another recording
    id), is refused, and so is a listed file that is missing, unless ``merge`` (then every ``.mcap`` file
    present is read). ``damaged_metadata_ok`` (recover, which writes it anew): a metadata.yaml that does not
    parse is passed over.
    """
    if not path.exists():
        raise BagError(f"{path}: no such bag")
    if not path.is_dir():
        return [regular_file(path, "a bag file", BagError, MAX_BAG_FILE_BYTES)]
    files = sorted(path.glob("*.mcap"), key=lambda p: (len(p.name), p.name))
    if not files:
        raise BagError(f"{path}: not a bag folder (no .mcap file in it)")
    for f in files:  # a FIFO or a device would block or never end: refused before any is opened
        regular_file(f, "a bag file", BagError, MAX_BAG_FILE_BYTES)
    info = bag_metadata(path, damaged_metadata_ok)
    if info is not None and not merge:
        listed = [str(p) for p in info.get("relative_file_paths") or [f.get("path") for f in info.get("files", [])]]
        missing = [name for name in listed if not (path / name).is_file()]
        if missing:
            raise BagError(f"{path}: metadata.yaml lists {', '.join(missing)}, which "
                           f"{'is' if len(missing) == 1 else 'are'} missing (--merge reads the files present)")
        want = _recording_id(info)
        library = {f: _library(f) for f in files}  # each file's header, read once
        # a file not listed yet but of this recording: the split open when the recorder was killed
        extra = [f.name for f in files if f.name not in listed and not (want and recording_of(library[f]) == want)]
        if extra:
            raise BagError(f"{path}/{extra[0]}: not one of this bag's files (metadata.yaml lists "
                           f"{', '.join(listed)}): another recording's? --merge reads it too")
        for f in files:
            _check_recording(info, f, library[f])
    return files


def bag_metadata(folder: Path, damaged_ok: bool = False) -> dict[str, Any] | None:
    """The ``rosbag2_bagfile_information`` of ``folder/metadata.yaml``; None when there is none (a recorder
    killed before it wrote one). :class:`BagError` for a metadata.yaml that is not a readable mapping
    (``damaged_ok``: None then; a FIFO or device is refused all the same)."""
    meta = folder / "metadata.yaml"
    if not os.path.lexists(meta):
        return None
    text = read_text(meta, "the bag's metadata.yaml", BagError)
    try:
        doc = yaml.safe_load(text)
    except (yaml.YAMLError, ValueError):
        doc = None
    info = doc.get("rosbag2_bagfile_information") if isinstance(doc, dict) else None
    if not isinstance(info, dict):
        if damaged_ok:
            return None
        raise BagError(f"{meta}: not a rosbag2 metadata file (no rosbag2_bagfile_information mapping); "
                       "`robust-planner bag recover` writes it anew")
    return info


def _check_against_metadata(folder: Path, info: dict[str, Any], file: Path, summary: Any) -> None:
    """One file's summary against ``metadata.yaml``: message count, time range, topics (its recording id is
    checked by :func:`bag_files`)."""
    entry = next((f for f in info.get("files", []) if isinstance(f, dict) and f.get("path") == file.name), None)
    stats = summary.statistics
    why = ""
    topics = {t.get("topic_metadata", {}).get("name") for t in info.get("topics_with_message_count", [])
              if isinstance(t, dict)}
    if entry is not None and stats is not None and int(entry.get("message_count", -1)) != stats.message_count:
        why = f"it holds {stats.message_count} messages, metadata.yaml says {entry.get('message_count')}"
    elif entry is not None and stats is not None and stats.message_count:
        start = int((entry.get("starting_time") or {}).get("nanoseconds_since_epoch", 0))
        end = start + int((entry.get("duration") or {}).get("nanoseconds", 0))
        if stats.message_start_time < start or stats.message_end_time > end:
            why = "its messages lie outside the time range metadata.yaml gives it"
    if not why and topics and not {ch.topic for ch in summary.channels.values()} <= topics:
        why = "it has topics metadata.yaml does not list"
    if why:
        raise BagError(f"{file}: not this bag's file: {why} (another recording's copied in? --merge reads it "
                       "anyway)")


def _check_recording(info: dict[str, Any], file: Path, library: str) -> None:
    """A file whose header names another recording id than metadata.yaml's is refused, naming it."""
    want = _recording_id(info)
    have = recording_of(library)
    if want and have and have != want:
        raise BagError(f"{file}: not this bag's file: it is of recording {have}, the bag of recording {want} "
                       "(another recording's copied in? --merge reads it anyway)")


def _recording_id(info: dict[str, Any]) -> str:
    custom = info.get("custom_data")
    return str(custom.get("recording_id", "") or "") if isinstance(custom, dict) else ""


def _library(path: Path) -> str:
    """The ``library`` of the file's MCAP header ("" when it cannot be read)."""
    try:
        with open(path, "rb") as fh:
            return make_reader(fh).get_header().library
    except Exception:  # noqa: BLE001 - a damaged header: no recording id to compare
        return ""


def _qos(text: str) -> list[dict[str, Any]]:
    try:
        value = yaml.safe_load(text) if text else []
    except (yaml.YAMLError, ValueError):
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

    def __init__(self, path: str | Path, merge: bool = False) -> None:
        self.path = Path(path)
        files = bag_files(self.path, merge)
        self.files = files
        info = bag_metadata(self.path) if self.path.is_dir() and not merge else None
        self.topics: dict[str, TopicInfo] = {}
        self._summaries = []
        for f in files:
            summary = self._summary(f)
            self._summaries.append(summary)
            if info is not None:
                _check_against_metadata(self.path, info, f, summary)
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
