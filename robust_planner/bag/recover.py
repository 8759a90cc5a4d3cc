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

import os
import shutil
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import yaml
from mcap.records import Channel, Header, Message, Schema
from mcap.writer import CompressionType, Writer

from ..errors import BagError
from ..outputs import current_umask
from .integrity import MAGIC, CorruptChunk, walk
from .reader import BagReader, bag_files
from .writer import DEFAULT_CHUNK, INDEXES, TopicInfo, metadata_dict, write_metadata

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
    """

    output: str = ""
    files: list[str] = field(default_factory=list)
    messages: int = 0
    per_topic: dict[str, int] = field(default_factory=dict)
    corrupt: list[CorruptChunk] = field(default_factory=list)
    lost: int = 0
    cut: list[str] = field(default_factory=list)

    @property
    def complete(self) -> bool:
        """True when nothing was lost: no file was cut short and no chunk was corrupt."""
        return not self.cut and not self.corrupt


def _bag_files(path: Path) -> tuple[Path, list[Path]]:
    files = bag_files(path)
    return (path if path.is_dir() else path.parent), files


def _check_magic(files: list[Path]) -> None:
    for f in files:
        try:
            with open(f, "rb") as fh:
                head = fh.read(len(MAGIC))
        except OSError as exc:
            raise BagError(f"{f}: cannot read: {exc.strerror or exc}") from None
        if head != MAGIC:
            raise BagError(f"{f}: not an MCAP file (no MCAP magic); nothing was written")


def default_output(path: str | Path) -> Path:
    """``<bag>_recovered`` beside the bag folder (or beside the ``.mcap`` file, named by its stem)."""
    p = Path(path)
    name = p.name if p.is_dir() else p.stem
    return p.parent / f"{name}_recovered"


def _rewrite(src: Path, dst: Path, topics: dict[str, TopicInfo], entries: list[dict],
             report: RecoverReport, name: str | None = None) -> None:
    """Write the sound records of ``src`` as a finished file ``dst`` (listed as ``name``, default
    ``dst.name``, in the bag's metadata; see the module doc)."""
    walker = walk(src)
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    new_schema: dict[int, int] = {}
    new_channel: dict[int, int] = {}
    start, end, count = None, 0, 0
    with open(dst, "wb") as out:
        w = Writer(out, chunk_size=DEFAULT_CHUNK, compression=CompressionType.ZSTD, index_types=INDEXES)
        started = False
        for rec in walker:
            if isinstance(rec, Header):
                w.start(profile=rec.profile, library=rec.library)
                started = True
            elif not started:
                raise BagError(f"{src}: not an MCAP file (no header record); nothing was written")
            elif isinstance(rec, Schema) and rec.id not in schemas:
                schemas[rec.id] = rec
                new_schema[rec.id] = w.register_schema(rec.name, rec.encoding, rec.data)
            elif isinstance(rec, Channel) and rec.id not in channels:
                channels[rec.id] = rec
                new_channel[rec.id] = w.register_channel(rec.topic, rec.message_encoding,
                                                         new_schema.get(rec.schema_id, 0), dict(rec.metadata))
                sch = schemas.get(rec.schema_id)
                try:
                    qos = yaml.safe_load(rec.metadata.get("offered_qos_profiles", "") or "[]") or []
                except yaml.YAMLError:
                    qos = []
                topics.setdefault(rec.topic, TopicInfo(rec.topic, sch.name if sch else "",
                                                       qos if isinstance(qos, list) else [],
                                                       rec.metadata.get("topic_type_hash", "")))
            elif isinstance(rec, Message) and rec.channel_id in new_channel:
                w.add_message(new_channel[rec.channel_id], rec.log_time, rec.data, rec.publish_time, rec.sequence)
                topic = channels[rec.channel_id].topic
                topics[topic].count += 1
                report.per_topic[topic] = report.per_topic.get(topic, 0) + 1
                start = rec.log_time if start is None else min(start, rec.log_time)
                end, count = max(end, rec.log_time), count + 1
        if not started:
            raise BagError(f"{src}: not an MCAP file (no header record); nothing was written")
        entries.append({"path": name or dst.name, "start": start, "end": end, "count": count})
        info = metadata_dict(list(topics.values()), entries)
        w.add_metadata("rosbag2", {"serialized_metadata": yaml.safe_dump(info, sort_keys=False)})
        w.finish()
        out.flush()
        os.fsync(out.fileno())
    report.corrupt.extend(walker.corrupt)
    report.lost += sum(c.messages for c in walker.corrupt)
    if not walker.clean:
        report.cut.append(str(src))
    report.messages += count


def recover(path: str | Path, out: str | Path | None = None, in_place: bool = False) -> RecoverReport:
    """Recover the bag at ``path`` (folder or ``.mcap`` file); see the module doc.

    Parameters
    ----------
    path : str or Path
        The damaged bag.
    out : str or Path, optional
        The new bag folder (must not exist); default :func:`default_output`. Not with ``in_place``.
    in_place : bool
        Replace the damaged files themselves (originals kept as ``<file>.damaged``).

    Raises
    ------
    BagError
        No bag, a file that is not MCAP, an output that exists or cannot be written; nothing is
        written then.
    """
    src = Path(path)
    folder, files = _bag_files(src)
    _check_magic(files)
    if in_place and out is not None:
        raise BagError("give either an output folder or in-place recovery, not both")
    report = RecoverReport()
    topics: dict[str, TopicInfo] = {}
    entries: list[dict] = []
    if in_place:
        return _recover_in_place(src, folder, files, topics, entries, report)
    dest = Path(out) if out is not None else default_output(src)
    if dest.exists() or dest.is_symlink():
        raise BagError(f"{dest}: already exists; give another output folder (--out) or remove it")
    parent = dest.parent if str(dest.parent) else Path(".")
    if not parent.is_dir():
        raise BagError(f"{dest}: folder {parent} {'is not a folder' if parent.exists() else 'does not exist'}")
    try:
        tmp = Path(tempfile.mkdtemp(prefix=f".{dest.name}.", dir=parent))
    except OSError as exc:
        raise BagError(f"{dest}: cannot write in {parent}: {exc.strerror or exc}") from None
    try:
        for f in files:
            _rewrite(f, tmp / f.name, topics, entries, report)
        write_metadata(tmp, metadata_dict(list(topics.values()), entries))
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
                      entries: list[dict], report: RecoverReport) -> RecoverReport:
    temps: list[tuple[Path, Path]] = []
    try:
        for f in files:
            tmp = f.with_name(f".{f.name}.recovering")
            temps.append((tmp, f))
            lost_before, cut_before = len(report.corrupt), len(report.cut)
            _rewrite(f, tmp, topics, entries, report, name=f.name)
            if len(report.corrupt) == lost_before and len(report.cut) == cut_before and _complete(f):
                tmp.unlink()  # nothing to repair in this file: keep it as it is
                temps.pop()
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
        write_metadata(folder, metadata_dict(list(topics.values()), entries))
    report.output = str(src)
    report.files = [str(f) for _, f in temps]
    return report


def _complete(f: Path) -> bool:
    """A file that already has its summary (a finished file)."""
    try:
        BagReader._summary(f)
    except BagError:
        return False
    return True
