"""rosbag2-layout MCAP writer: what rosbag2's MCAP storage plugin writes on Jazzy, without ROS.

A bag is a folder ``NAME/`` holding ``NAME_0.mcap`` (``NAME_1.mcap``, ... after
a split) and ``metadata.yaml``. Each MCAP file has

* profile ``ros2``; one schema per type, encoding ``ros2msg``, with the full
  dependency text (:func:`~robust_planner.bag.msgdef.full_text`);
* one channel per topic, message encoding ``cdr``, with the channel
  metadata ``offered_qos_profiles`` (YAML) and ``topic_type_hash``;
* messages with their exact CDR bytes, log time = receive time (ns since
  the epoch), publish time = the publisher's source time where known;
* zstd chunks (bounded memory: a chunk is flushed to disk when it reaches
  ``chunk_size``), message indexes, a summary with statistics, and the
  ``rosbag2`` metadata record (``serialized_metadata``).

``metadata.yaml`` (version 9) is written when the bag is closed, and again
at each split, atomically.

A full disk, or any other failed write, stops the bag cleanly: the writer keeps a reserve file
(``.NAME.reserve``, :data:`RESERVE` bytes or more, growing with the summary it must cover) in the
folder; on the failure it removes the reserve, cuts the current file back to its last complete
chunk and finishes it in place (:func:`~robust_planner.bag.seal.seal`), writes metadata.yaml, and
raises :class:`BagError` saying so. Every message of a complete chunk stays readable.
"""
from __future__ import annotations

import math
import os
import shutil
import threading
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, BinaryIO, Callable, Sequence

import yaml
from mcap.writer import CompressionType, IndexType, Writer

from .. import __version__
from ..errors import BagError
from .msgdef import full_text, normalize
from ..errors import PlanFileError
from ..util.outputs import Outputs
from .seal import seal

__all__ = ["INDEXES", "BagOptions", "BagWriter", "TopicInfo", "default_qos", "metadata_dict", "write_metadata"]

METADATA_VERSION = 9
DEFAULT_CHUNK = 256 * 1024
_SUMMARY_MARGIN = 4096  # statistics, offsets and the rosbag2 metadata record of a first file's summary
_MESSAGE_OVERHEAD = 31 + 16  # MCAP message record (opcode, length, channel, sequence, two times) + its index entry
RESERVE = 256 * 1024
"""(bytes) The least space kept free (as a reserve file) for finishing a bag after a failed write."""

#: Chunk, message and metadata indexes; no attachment index group (we write no attachments, and an
#: empty group's summary offset is flagged by MCAP validators).
INDEXES = IndexType.CHUNK | IndexType.MESSAGE | IndexType.METADATA


def default_qos(reliability: str = "reliable", durability: str = "volatile", depth: int = 10) -> dict[str, Any]:
    """A QoS profile in rosbag2's version-9 YAML form."""
    inf = {"sec": 2147483647, "nsec": 4294967295}
    return {"history": "keep_last", "depth": depth, "reliability": reliability, "durability": durability,
            "deadline": dict(inf), "lifespan": dict(inf), "liveliness": "automatic",
            "liveliness_lease_duration": dict(inf), "avoid_ros_namespace_conventions": False}


@dataclass
class TopicInfo:
    """A recorded topic.

    Attributes
    ----------
    name, type : str
        Topic name and ``pkg/msg/Type``.
    qos : list of dict
        Offered QoS profiles (rosbag2 version-9 form, see :func:`default_qos`).
    type_hash : str
        ``RIHS01_...`` type description hash, "" if unknown.
    count : int
        Messages written.
    """

    name: str
    type: str
    qos: list[dict[str, Any]] = field(default_factory=list)
    type_hash: str = ""
    count: int = 0


class _Flushing:
    """A file whose every write (a finished chunk, or a summary record) is flushed to the OS at once.

    Messages collect in the writer's in-memory chunk; only complete records
    reach the file, so a recorder killed at any instant leaves a file that
    is readable up to its last complete chunk.
    """

    def __init__(self, fh: BinaryIO) -> None:
        self._fh = fh

    def write(self, data: bytes) -> int:
        n = self._fh.write(data)
        self._fh.flush()
        return n

    def tell(self) -> int:
        return self._fh.tell()

    def flush(self) -> None:
        self._fh.flush()

    def close(self) -> None:
        self._fh.close()


@dataclass
class _File:
    path: Path
    stream: _Flushing
    writer: Writer
    channels: dict[str, int]
    start: int | None = None
    end: int = 0
    count: int = 0
    pending: int = 0  # bytes of messages in the open (unwritten) chunk, uncompressed: a bound on its size
    opened: float = 0.0  # clock time of the open chunk's first message
    chunks: int = 0  # chunks written so far (each adds a chunk index to the summary)
    good: int = 0  # bytes of whole records (header, chunks with their message indexes) on disk
    before: dict[str, int] = field(default_factory=dict)  # per-topic counts of the earlier files


def metadata_dict(topics: Sequence[TopicInfo], files: Sequence[dict[str, Any]],
                  recording_id: str = "") -> dict[str, Any]:
    """The ``rosbag2_bagfile_information`` mapping of metadata.yaml.

    ``files``: ``{"path", "start", "end", "count"}`` per MCAP file, times in ns. ``recording_id`` (in
    ``custom_data``) ties the files to this recording: every MCAP file of it names it in its header.
    """
    starts = [f["start"] for f in files if f["start"] is not None]
    start = min(starts) if starts else 0
    end = max([f["end"] for f in files] + [start])
    return {
        "version": METADATA_VERSION,
        "storage_identifier": "mcap",
        "duration": {"nanoseconds": end - start},
        "starting_time": {"nanoseconds_since_epoch": start},
        "message_count": sum(f["count"] for f in files),
        "topics_with_message_count": [
            {"topic_metadata": {"name": t.name, "type": t.type, "serialization_format": "cdr",
                                "offered_qos_profiles": t.qos, "type_description_hash": t.type_hash},
             "message_count": t.count}
            for t in topics],
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": [f["path"] for f in files],
        "files": [{"path": f["path"],
                   "starting_time": {"nanoseconds_since_epoch": f["start"] or 0},
                   "duration": {"nanoseconds": max(0, f["end"] - (f["start"] or 0))},
                   "message_count": f["count"]} for f in files],
        "custom_data": {"recorded_by": f"robust_planner {__version__}",
                        **({"recording_id": recording_id} if recording_id else {})},
        "ros_distro": "jazzy",
    }


RECORDING_TAG = "recording="


def library_text(recording_id: str) -> str:
    """The MCAP header's ``library`` of a file of recording ``recording_id``."""
    return f"robust_planner {__version__}; {RECORDING_TAG}{recording_id}"


def recording_of(library: str) -> str:
    """The recording id an MCAP header's ``library`` names ("" when none: another writer's file)."""
    _, sep, rest = library.partition(RECORDING_TAG)
    return rest.split(";")[0].strip() if sep else ""


def write_metadata(folder: Path, info: dict[str, Any]) -> None:
    """Write ``folder/metadata.yaml`` atomically (through :class:`~robust_planner.util.outputs.Outputs`)."""

    out = Outputs()
    out.text(folder / "metadata.yaml", yaml.safe_dump({"rosbag2_bagfile_information": info}, sort_keys=False))
    try:
        out.commit()
    except PlanFileError as exc:
        raise BagError(str(exc)) from None


@dataclass(frozen=True)
class BagOptions:
    """How a :class:`BagWriter` writes.

    Attributes
    ----------
    overwrite : bool
        Replace a bag folder that is not empty (else it is refused).
    max_bytes : int or None
        Split to a new MCAP file past this size (B, >= 1024); None: one file.
    max_duration : float or None
        Split past this span of message times (s); None: no split by time.
    chunk_size : int
        (B) Uncompressed size at which a chunk is written.
    flush_period : float or None
        (s) Write the open chunk when its first message is this old, so that a killed recorder loses at most
        this much; None: only by size.
    flush_tick : float
        (s) The caller's polling period of :meth:`BagWriter.tick`, in [0, flush_period): the chunk is written
        that much early, so that it is never older than ``flush_period``.
    """

    overwrite: bool = False
    max_bytes: int | None = None
    max_duration: float | None = None
    chunk_size: int = DEFAULT_CHUNK
    flush_period: float | None = None
    flush_tick: float = 0.0


class BagWriter:
    """Write a rosbag2 MCAP bag.

    Parameters
    ----------
    path : str or Path
        The bag folder; its parent must exist. An existing bag is refused
        unless ``overwrite`` (then its bag files are removed first).
    max_bytes : int, optional
        Split to a new file before the current one could exceed this many bytes: what is on disk,
        the open chunk counted uncompressed, the next message and an estimate of the summary. A file
        stays within ``max_bytes`` plus at most one chunk (``chunk_size``), the bound rosbag2
        documents; a single message larger than that gets a file of its own.
    max_duration : float, optional
        Split once the current file spans this many seconds of log time.
    chunk_size : int
        Bytes of messages per zstd chunk.
    flush_period : float, optional
        (s) Write the open chunk before it is this old (:meth:`flush_due`, and at each write), so that a
        killed recorder loses at most this much; None: chunks are written by size only.
    flush_tick : float
        (s) How often :meth:`flush_due` is called: a chunk is written once it is ``flush_period -
        flush_tick`` old, so that no message waits in memory longer than ``flush_period``.
    clock : callable
        Monotonic time in s (replaceable in tests).

    Thread safe: :meth:`write` may be called from several threads.
    """

    def __init__(self, path: str | Path, options: BagOptions | None = None,
                 clock: Callable[[], float] = time.monotonic) -> None:
        opts = options or BagOptions()
        overwrite, max_bytes, max_duration = opts.overwrite, opts.max_bytes, opts.max_duration
        chunk_size, flush_period, flush_tick = opts.chunk_size, opts.flush_period, opts.flush_tick
        if flush_period is not None and not (math.isfinite(flush_period) and flush_period > 0):
            raise BagError(f"flush period must be > 0 s, got {flush_period!r}")
        if flush_period is not None and not 0.0 <= flush_tick < flush_period:
            raise BagError(f"flush tick must be in [0, flush period), got {flush_tick!r}")
        self.flush_period, self._clock = flush_period, clock
        self._flush_age = None if flush_period is None else flush_period - flush_tick
        self.folder = Path(path)
        if max_bytes is not None and max_bytes < 1024:
            raise BagError(f"split size must be >= 1024 bytes, got {max_bytes}")
        if max_duration is not None and not max_duration > 0:
            raise BagError(f"split duration must be > 0 s, got {max_duration}")
        if not self.folder.parent.is_dir():
            raise BagError(f"{self.folder}: folder {self.folder.parent} does not exist")
        if self.folder.exists():
            if not self.folder.is_dir():
                raise BagError(f"{self.folder} exists and is not a bag folder")
            if any(self.folder.iterdir()):
                if not overwrite:
                    raise BagError(f"{self.folder} already exists; refusing to overwrite it (use --overwrite)")
                shutil.rmtree(self.folder)
        try:
            self.folder.mkdir(exist_ok=True)
        except OSError as exc:
            raise BagError(f"{self.folder}: cannot create the bag folder: {exc.strerror}") from None
        self.max_bytes, self.max_duration = max_bytes, max_duration
        self.recording_id = uuid.uuid4().hex
        self.chunk_size = chunk_size
        self.topics: dict[str, TopicInfo] = {}
        self._done: list[dict[str, Any]] = []
        self._file: _File | None = None
        self._lock = threading.Lock()
        self._closed = False
        self._summary_bytes = 0  # the last finished file's summary, less its chunk indexes, plus a margin
        self._schema_bytes = 0  # schema and channel records, which every file's summary repeats
        self._reserve = self.folder / f".{self.folder.name}.reserve"
        self._reserved = 0
        try:
            try:
                self._grow_reserve(RESERVE)
            except OSError as exc:
                raise BagError(f"{self._reserve}: cannot keep {RESERVE} bytes free for finishing the bag: "
                               f"{exc.strerror or exc}") from None
            try:
                self._open_file()
            except OSError as exc:
                raise BagError(f"{self.folder}: cannot create the first bag file: {exc.strerror or exc}") from None
        except BagError:
            self._drop_reserve()
            if not any(self.folder.iterdir()):
                self.folder.rmdir()
            raise

    # --- the reserve for finishing after a failed write -------------------------
    def _grow_reserve(self, size: int) -> None:
        if size <= self._reserved:
            return
        fd = os.open(self._reserve, os.O_WRONLY | os.O_CREAT, 0o600)  # OSError: a failed write, as any other
        try:
            os.posix_fallocate(fd, 0, size)
        finally:
            os.close(fd)
        self._reserved = size

    def _drop_reserve(self) -> None:
        self._reserve.unlink(missing_ok=True)
        self._reserved = 0

    def _fail(self, exc: OSError) -> BagError:
        """A write failed: finish the bag up to the last complete chunk (see the module doc)."""

        self._closed = True
        self._drop_reserve()
        f = self._file
        self._file = None
        reason = exc.strerror or str(exc)
        if f is None:
            self._finish_metadata()
            return BagError(f"{self.folder}: write failed ({reason}); the bag is finished up to the failure")
        try:
            f.stream.close()
        except OSError:
            pass  # the buffered tail is past f.good anyway

        def metadata(per_topic: dict[str, int], start: int, end: int) -> dict[str, str]:
            for t in self.topics.values():
                t.count = f.before.get(t.name, 0) + per_topic.get(t.name, 0)
            n = sum(per_topic.values())
            self._done.append({"path": f.path.name, "start": start if n else None, "end": end, "count": n})
            return {"serialized_metadata": yaml.safe_dump(metadata_dict(list(self.topics.values()), self._done, self.recording_id),
                                                          sort_keys=False)}

        try:
            seal(f.path, f.good, metadata)
            self._finish_metadata()
        except BagError as again:
            return BagError(f"{f.path}: write failed ({reason}), and finishing it failed too ({again}); "
                            f"run `robust-planner bag recover {self.folder}`")
        return BagError(f"{f.path}: write failed ({reason}); stopped, the bag is finished up to its last "
                        f"complete chunk ({self.message_count} messages)")

    def _finish_metadata(self) -> None:
        write_metadata(self.folder, metadata_dict(list(self.topics.values()), self._done, self.recording_id))

    # --- files ---------------------------------------------------------------
    def _open_file(self) -> None:
        index = len(self._done)
        path = self.folder / f"{self.folder.name}_{index}.mcap"
        stream = _Flushing(open(path, "xb"))  # OSError: the caller says what it means
        # _Flushing is file-like (write, tell, flush): mcap's annotation names only concrete IO types
        writer = Writer(stream, chunk_size=self.chunk_size, compression=CompressionType.ZSTD,  # type: ignore[arg-type]
                        index_types=INDEXES)
        writer.start(profile="ros2", library=library_text(self.recording_id))
        self._file = _File(path, stream, writer, {}, good=stream.tell(),
                           before={t.name: t.count for t in self.topics.values()})
        for t in self.topics.values():
            self._register(t)

    def _register(self, t: TopicInfo) -> None:
        assert self._file is not None
        w = self._file.writer
        schema = w.register_schema(name=t.type, encoding="ros2msg", data=full_text(t.type).encode())
        self._file.channels[t.name] = w.register_channel(
            topic=t.name, message_encoding="cdr", schema_id=schema,
            metadata={"offered_qos_profiles": yaml.safe_dump(t.qos, sort_keys=False) if t.qos else "",
                      "topic_type_hash": t.type_hash})

    def _close_file(self) -> None:
        f = self._file
        assert f is not None
        entry = {"path": f.path.name, "start": f.start, "end": f.end, "count": f.count}
        info = metadata_dict(list(self.topics.values()), self._done + [entry], self.recording_id)
        data_end = f.stream.tell()
        f.writer.add_metadata("rosbag2", {"serialized_metadata": yaml.safe_dump(info, sort_keys=False)})
        f.writer.finish()
        chunks = f.chunks + (1 if f.pending else 0)
        self._summary_bytes = f.stream.tell() - data_end - (64 + 10 * len(self.topics)) * chunks + 1024
        f.stream.close()
        self._done.append(entry)
        self._file = None
        write_metadata(self.folder, info)

    # --- public --------------------------------------------------------------
    def add_topic(self, name: str, typename: str, qos: Sequence[dict[str, Any]] = (), type_hash: str = "") -> None:
        """Declare a topic (once); its schema is checked to be installed."""
        with self._lock:
            if name in self.topics:
                return
            t = TopicInfo(name, normalize(typename), list(qos), type_hash)
            self._schema_bytes += len(full_text(t.type)) + 2 * len(t.type) + 3 * len(name) + 512
            self.topics[name] = t
            self._register(t)

    def write(self, topic: str, data: bytes, log_time: int, publish_time: int | None = None,
              sequence: int = 0) -> None:
        """Append one message (exact CDR bytes; times in ns since the epoch)."""
        with self._lock:
            if self._closed:
                raise BagError(f"{self.folder}: the bag is closed")
            if topic not in self.topics:
                raise BagError(f"topic {topic!r} was not added to {self.folder}")
            try:
                self._write(topic, data, log_time, publish_time, sequence)
            except BagError:
                raise
            except OSError as exc:
                raise self._fail(exc) from None

    def _write(self, topic: str, data: bytes, log_time: int, publish_time: int | None, sequence: int) -> None:
        f = self._file
        assert f is not None
        size = len(data) + _MESSAGE_OVERHEAD
        # split before the file could pass max_bytes: what is on disk, plus the open chunk, plus this message
        # the summary repeats the schemas and channels and adds statistics, metadata and one index per
        # chunk: the last file's (measured at its close) or, for the first file, an estimate
        per_chunk = 64 + 10 * len(self.topics)
        base = self._summary_bytes if self._summary_bytes else self._schema_bytes + _SUMMARY_MARGIN
        summary = base + per_chunk * (f.chunks + 1)
        if f.count and ((self.max_bytes and f.stream.tell() + f.pending + size + summary > self.max_bytes) or
                        (self.max_duration and f.start is not None and
                         log_time - f.start >= self.max_duration * 1e9)):
            self._close_file()
            self._open_file()
            f = self._file
            assert f is not None
        before = f.stream.tell()
        f.writer.add_message(f.channels[topic], log_time, data,
                             log_time if publish_time is None else publish_time, sequence)
        if f.stream.tell() != before:  # the open chunk was written
            f.pending, f.chunks = 0, f.chunks + 1
            self._chunk_written(f)
        else:
            if not f.pending:
                f.opened = self._clock()
            f.pending += size
        self._flush_if_due(f)
        f.start = log_time if f.start is None else min(f.start, log_time)
        f.end = max(f.end, log_time)
        f.count += 1
        self.topics[topic].count += 1

    def _flush_if_due(self, f: _File) -> None:
        if self._flush_age is not None and f.pending and self._clock() - f.opened >= self._flush_age:
            f.writer.flush()  # the open chunk, compressed, with its message index: readable after a SIGKILL
            f.pending, f.chunks = 0, f.chunks + 1
            self._chunk_written(f)

    def _chunk_written(self, f: _File) -> None:
        """A chunk and its message indexes are on disk: a boundary to cut back to, and a bigger summary."""
        f.good = f.stream.tell()
        self._grow_reserve(2 * (RESERVE // 2 + self._schema_bytes + 128 * (f.chunks + 1)))

    def flush_due(self) -> None:
        """Write the open chunk if it is older than ``flush_period`` (call it from a timer)."""
        with self._lock:
            if not self._closed and self._file is not None:
                try:
                    self._flush_if_due(self._file)
                except BagError:
                    raise
                except OSError as exc:
                    raise self._fail(exc) from None

    @property
    def message_count(self) -> int:
        return sum(t.count for t in self.topics.values())

    @property
    def files(self) -> list[Path]:
        return [self.folder / d["path"] for d in self._done] + ([self._file.path] if self._file else [])

    def close(self) -> None:
        """Finish the current file (chunk, indexes, summary) and write metadata.yaml. Idempotent."""
        with self._lock:
            if self._closed:
                return
            self._drop_reserve()  # its space is for this summary
            try:
                self._close_file()
            except BagError:
                raise
            except OSError as exc:
                raise self._fail(exc) from None
            finally:
                self._closed = True

    def __enter__(self) -> "BagWriter":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
