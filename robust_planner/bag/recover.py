"""Recover a bag: a killed recorder's unfinished files, or a bag with corrupt chunks.

A recorder stopped by SIGKILL leaves ``NAME_k.mcap`` without its summary, index and footer (and no
metadata.yaml); a disk or a copy can damage chunks. Each file is read record by record from the
start (:mod:`.integrity`): every chunk that decompresses and passes its CRC is kept, a corrupt chunk
is dropped (its message count, from its message indexes, is reported as lost), and a file cut short
ends at its last complete record. The kept records are written anew with chunks, message indexes,
summary, statistics and the ``rosbag2`` metadata record, and a metadata.yaml.

The input is never rewritten unless asked: by default the result is a new bag folder
(``<bag>_recovered`` beside the input, or ``out``), made in a temporary folder and moved into place
only when every file was written. With ``in_place=True`` each damaged original is kept as
``<file>.damaged`` and replaced by its recovered copy; every copy is written before any original is
touched. Every file is checked to be MCAP before anything is written.
"""
from __future__ import annotations

import mmap
import os
import shutil
import tempfile
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Iterable

import yaml
from mcap.reader import make_reader
from mcap.records import Channel, Chunk, Header, McapRecord, Message, Schema
from mcap.writer import CompressionType, Writer

from ..errors import BagError
from ..util.outputs import current_umask
from .integrity import MAGIC, CorruptChunk, FileWalk, Gap, _next_chunk, _record_at, chunk_records, walk
from .reader import bag_files
from .writer import DEFAULT_CHUNK, INDEXES, TopicInfo, metadata_dict, recording_of, write_metadata

__all__ = ["RecoverReport", "recover", "default_output"]



@dataclass
class RecoverReport:
    """What :func:`recover` found and wrote.

    Attributes
    ----------
    output : str
        The recovered bag (a folder; the input itself when in place).
    files : list of str
        MCAP files written.
    messages : int
        Messages recovered, all files.
    per_topic : dict of str to int
    corrupt : list of CorruptChunk
        Chunks dropped.
    lost : int
        Messages in the dropped chunks.
    cut : list of str
        Files that ended inside a record (the tail after the last complete record is lost).
    gaps : list of Gap
        Byte ranges with no readable record that were skipped (a damaged header or record, a zero tail).
    repaired : list of str
        Structural repairs made (a header written anew, a file read through its summary).
    faults : list of str
        Every fault found, one line each (:meth:`~.integrity.FileWalk.faults`: what ``bag info`` reports).
    """

    output: str = ""
    files: list[str] = field(default_factory=list)
    messages: int = 0
    per_topic: dict[str, int] = field(default_factory=dict)
    corrupt: list[CorruptChunk] = field(default_factory=list)
    lost: int = 0
    cut: list[str] = field(default_factory=list)
    gaps: list[Gap] = field(default_factory=list)
    repaired: list[str] = field(default_factory=list)
    faults: list[str] = field(default_factory=list)
    recording_id: str = ""

    @property
    def complete(self) -> bool:
        """True when nothing was lost: no file was cut short and no chunk was corrupt."""
        return not self.cut and not self.corrupt


def _bag_files(path: Path, merge: bool = False) -> tuple[Path, list[Path]]:
    files = bag_files(path, merge, damaged_metadata_ok=True)
    return (path if path.is_dir() else path.parent), files


def _check_magic(files: list[Path]) -> None:
    """Refuse a file that is not MCAP: no MCAP magic and no sound chunk anywhere in it (a file whose magic or
    header alone is damaged is repaired)."""
    for f in files:
        try:
            with open(f, "rb") as fh:
                head = fh.read(len(MAGIC))
                if head == MAGIC:
                    continue
                size = os.fstat(fh.fileno()).st_size
                found = size > 0 and _has_chunk(fh, size)
        except OSError as exc:
            raise BagError(f"{f}: cannot read: {exc.strerror or exc}") from None
        if not found:
            raise BagError(f"{f}: not an MCAP file (no MCAP magic, no readable chunk); nothing was written")


def _has_chunk(fh: Any, size: int) -> bool:
    with mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ) as data:
        return _next_chunk(data, 0, size) is not None


def default_output(path: str | Path) -> Path:
    """``<bag>_recovered`` beside the bag folder (or beside the ``.mcap`` file, named by its stem)."""
    p = Path(path)
    name = p.name if p.is_dir() else p.stem
    return p.parent / f"{name}_recovered"


def _summary_records(src: Path) -> tuple[list[McapRecord], int] | None:
    """The records the file's own summary proves: its schemas and channels, then every chunk its chunk
    indexes point at that passes its CRC; with the message count the summary states. None without a
    readable summary."""
    try:
        with open(src, "rb") as fh:
            summary = make_reader(fh).get_summary()
            if summary is None or not summary.chunk_indexes:
                return None
            size = os.fstat(fh.fileno()).st_size
            with mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ) as data:
                records: list[McapRecord] = [*summary.schemas.values(), *summary.channels.values()]
                for index in summary.chunk_indexes:
                    rec, _ = _record_at(data, index.chunk_start_offset, size)
                    if isinstance(rec, Chunk):
                        try:
                            records += chunk_records(rec)
                        except ValueError:
                            continue
    except Exception:  # noqa: BLE001 - a damaged footer or summary: no proof from it
        return None
    stated = summary.statistics.message_count if summary.statistics else 0
    return records, stated


@dataclass
class _Salvage:
    """What one file yields: its records, in order, and what reading them found."""

    records: Iterable[McapRecord]
    walker: FileWalk | None = None  # None: the records came from the summary's chunk indexes


def _write(src: Path, dst: Path, salvage: _Salvage, topics: dict[str, TopicInfo], entries: list[dict],
           name: str) -> dict[str, int]:
    """Write ``salvage``'s records as a finished MCAP file ``dst``; its message count per topic."""
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    new_schema: dict[int, int] = {}
    new_channel: dict[int, int] = {}
    start, end = None, 0
    per_topic: dict[str, int] = {}
    header = None
    with open(dst, "wb") as out:
        w = Writer(out, chunk_size=DEFAULT_CHUNK, compression=CompressionType.ZSTD, index_types=INDEXES)
        started = False
        for rec in salvage.records:
            if not started:  # a damaged header: the profile of every rosbag2 MCAP file
                header = rec if isinstance(rec, Header) else Header(profile="ros2", library="robust_planner recover")
                w.start(profile=header.profile, library=header.library)
                started = True
            if isinstance(rec, Schema) and rec.id not in schemas:
                schemas[rec.id] = rec
                new_schema[rec.id] = w.register_schema(rec.name, rec.encoding, rec.data)
            elif isinstance(rec, Channel) and rec.id not in channels:
                channels[rec.id] = rec
                new_channel[rec.id] = w.register_channel(rec.topic, rec.message_encoding,
                                                         new_schema.get(rec.schema_id, 0), dict(rec.metadata))
                _topic_info(topics, rec, schemas.get(rec.schema_id))
            elif isinstance(rec, Message) and rec.channel_id in new_channel:
                w.add_message(new_channel[rec.channel_id], rec.log_time, rec.data, rec.publish_time, rec.sequence)
                topic = channels[rec.channel_id].topic
                topics[topic].count += 1
                per_topic[topic] = per_topic.get(topic, 0) + 1
                start = rec.log_time if start is None else min(start, rec.log_time)
                end = max(end, rec.log_time)
        if not started:
            raise BagError(f"{src}: no readable record in it (not an MCAP file, or nothing survived); "
                           "nothing was written")
        entries.append({"path": name, "start": start, "end": end, "count": sum(per_topic.values())})
        assert header is not None  # started
        info = metadata_dict(list(topics.values()), entries, recording_of(header.library))
        w.add_metadata("rosbag2", {"serialized_metadata": yaml.safe_dump(info, sort_keys=False)})
        w.finish()
        out.flush()
        os.fsync(out.fileno())
    return per_topic


def _topic_info(topics: dict[str, TopicInfo], rec: Channel, sch: Schema | None) -> None:
    try:
        qos = yaml.safe_load(rec.metadata.get("offered_qos_profiles", "") or "[]") or []
    except (yaml.YAMLError, ValueError):
        qos = []
    topics.setdefault(rec.topic, TopicInfo(rec.topic, sch.name if sch else "", qos if isinstance(qos, list) else [],
                                           rec.metadata.get("topic_type_hash", "")))


def _rewrite(src: Path, dst: Path, topics: dict[str, TopicInfo], entries: list[dict],
             report: RecoverReport, name: str | None = None) -> tuple[int, int, bool]:
    """Write every message that an intact structure of ``src`` proves as a finished file ``dst`` (listed as
    ``name``, default ``dst.name``, in the bag's metadata).

    Returns (messages written, messages the file held as far as it says, whether it was damaged).
    The record stream is read first (resynchronised past damage, :class:`~.integrity.FileWalk`). When the
    file's own summary states more messages than that gave, its chunk indexes are read too, and the copy that
    holds more messages is kept: never fewer than the file's readable chunks hold.
    """
    name = name or dst.name
    walker = walk(src)
    # the topics and entries before this file, for a second copy written from the summary
    alt_topics, alt_entries = {k: replace(v) for k, v in topics.items()}, list(entries)
    per_topic = _write(src, dst, _Salvage(walker, walker), topics, entries, name)
    got = sum(per_topic.values())
    damaged = bool(walker.gaps or walker.corrupt or not walker.finished or walker.footer_fault)
    proof = _summary_records(src) if damaged else None
    if proof is not None and proof[1] > got:
        alt = dst.with_name(dst.name + ".summary")
        alt_per_topic = _write(src, alt, _Salvage(proof[0]), alt_topics, alt_entries, name)
        if sum(alt_per_topic.values()) > got:
            os.replace(alt, dst)
            topics.clear()
            topics.update(alt_topics)
            entries[:] = alt_entries
            per_topic, got = alt_per_topic, sum(alt_per_topic.values())
            report.repaired.append(f"{src}: read through its summary's chunk indexes ({got} messages; the record "
                                   f"stream gave fewer)")
        else:
            alt.unlink(missing_ok=True)
    for topic, n in per_topic.items():
        report.per_topic[topic] = report.per_topic.get(topic, 0) + n
    report.messages += got
    report.gaps.extend(walker.gaps)
    report.corrupt.extend(walker.corrupt)
    report.lost += sum(c.messages for c in walker.corrupt)
    if not walker.finished:  # no footer: cut short (killed), at a record boundary or inside a record
        report.cut.append(str(src))
    if walker.header is None:
        report.repaired.append(f"{src}: its header record was damaged; written anew (profile ros2)")
    report.faults.extend(walker.faults())
    if walker.header is not None and not report.recording_id:
        report.recording_id = recording_of(walker.header.library)
    held = max(proof[1] if proof is not None else 0, got + sum(c.messages for c in walker.corrupt))
    return got, held, damaged


def recover(path: str | Path, out: str | Path | None = None, in_place: bool = False,
            allow_loss: bool = False, merge: bool = False) -> RecoverReport:
    """Recover the bag at ``path`` (folder or ``.mcap`` file); see the module doc.

    Parameters
    ----------
    path : str or Path
        The damaged bag.
    out : str or Path, optional
        The new bag folder (must not exist); default :func:`default_output`. Not with ``in_place``.
    in_place : bool
        Replace the damaged files themselves (originals kept as ``<file>.damaged``).
    allow_loss : bool
        With ``in_place``: replace a file even when its copy holds fewer messages than it did (corrupt
        chunks); otherwise that is refused and nothing is changed.
    merge : bool
        Read every ``.mcap`` file of the folder, also those its metadata.yaml does not list.

    Raises
    ------
    BagError
        No bag, a file that is not MCAP, an output that exists or cannot be written; nothing is
        written then.
    """
    src = Path(path)
    folder, files = _bag_files(src, merge)
    _check_magic(files)
    if in_place and out is not None:
        raise BagError("give either an output folder or in-place recovery, not both")
    if in_place:
        _sweep_stale(folder)
        return _recover_in_place(src, folder, files, {}, [], RecoverReport(), allow_loss)
    return _recover_into(Path(out) if out is not None else default_output(src), files)


def _recover_into(dest: Path, files: list[Path]) -> RecoverReport:
    """Recover ``files`` into the new bag folder ``dest``, made in a temporary folder beside it."""
    report = RecoverReport()
    topics: dict[str, TopicInfo] = {}
    entries: list[dict] = []
    if dest.exists() or dest.is_symlink():
        raise BagError(f"{dest}: already exists; give another output folder (--out) or remove it")
    parent = dest.parent if str(dest.parent) else Path(".")
    if not parent.is_dir():
        raise BagError(f"{dest}: folder {parent} {'is not a folder' if parent.exists() else 'does not exist'}")
    _sweep_stale(parent)
    try:
        tmp = Path(tempfile.mkdtemp(prefix=f".{dest.name}.recovering-{os.getpid()}-", dir=parent))
    except OSError as exc:
        raise BagError(f"{dest}: cannot write in {parent}: {exc.strerror or exc}") from None
    try:
        for f in files:
            _rewrite(f, tmp / f.name, topics, entries, report)
        write_metadata(tmp, metadata_dict(list(topics.values()), entries, report.recording_id))
        os.chmod(tmp, 0o777 & ~current_umask())
        os.rename(tmp, dest)
    except OSError as exc:
        shutil.rmtree(tmp, ignore_errors=True)
        raise BagError(f"{dest}: cannot write the recovered bag: {exc.strerror or exc}") from None
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    report.output = str(dest)
    report.files = [str(dest / f.name) for f in files]
    return report


def _recover_in_place(src: Path, folder: Path, files: list[Path], topics: dict[str, TopicInfo],
                      entries: list[dict], report: RecoverReport, allow_loss: bool = False) -> RecoverReport:
    temps: list[tuple[Path, Path]] = []
    try:
        for f in files:
            tmp = f.with_name(f".{f.name}.recovering-{os.getpid()}")
            temps.append((tmp, f))
            got, held, damaged = _rewrite(f, tmp, topics, entries, report, name=f.name)
            if not damaged:
                tmp.unlink()  # nothing to repair in this file: keep it as it is
                temps.pop()
            elif got < held and not allow_loss:
                raise _Refused(f"{f}: its recovered copy would hold {got} of its {held} messages; --in-place "
                               "keeps the original unless --allow-loss says so (or recover into --out); "
                               "nothing was changed")
    except _Refused:
        for tmp, _ in temps:
            tmp.unlink(missing_ok=True)
        raise
    except OSError as exc:
        for tmp, _ in temps:
            tmp.unlink(missing_ok=True)
        raise BagError(f"{src}: cannot write the recovered files: {exc.strerror or exc}") from None
    except BaseException:
        for tmp, _ in temps:
            tmp.unlink(missing_ok=True)
        raise
    for tmp, f in temps:
        os.replace(f, f.with_name(f.name + ".damaged"))
        os.replace(tmp, f)
    if src.is_dir():
        write_metadata(folder, metadata_dict(list(topics.values()), entries, report.recording_id))
    report.output = str(src)
    report.files = [str(f) for _, f in temps]
    return report


class _Refused(BagError):
    """An in-place recovery that would lose messages, refused (nothing was changed)."""


def _sweep_stale(folder: Path) -> None:
    """Remove what an interrupted recover left in ``folder``: ``.NAME.recovering-PID...`` of a PID that is
    no longer running (a recover killed by SIGKILL; SIGINT and SIGTERM clean up themselves)."""
    for p in folder.glob(".*.recovering-*"):
        pid = p.name.rsplit(".recovering-", 1)[1].split("-", 1)[0]
        if not pid.isdigit() or _alive(int(pid)):
            continue
        if p.is_dir():
            shutil.rmtree(p, ignore_errors=True)
        else:
            p.unlink(missing_ok=True)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True
