"""Recover a bag whose recorder was killed: rewrite every complete chunk as a finished, indexed bag.

A recorder stopped by SIGKILL leaves ``NAME_k.mcap`` without its summary,
index and footer (and no metadata.yaml). The file is read record by record
from the start; every record up to the last complete one is kept (a
chunk is either wholly recovered or, when cut, dropped), and written anew
with chunks, message indexes, summary, statistics and the ``rosbag2``
metadata record. The damaged original is kept as ``NAME_k.mcap.truncated``.
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import yaml
from mcap.records import Channel, Header, Message, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer

from ..errors import BagError
from .writer import DEFAULT_CHUNK, INDEXES, TopicInfo, metadata_dict, write_metadata

__all__ = ["RecoverReport", "recover", "scan"]


@dataclass
class RecoverReport:
    """What :func:`recover` found.

    Attributes
    ----------
    files : list of str
        MCAP files rewritten.
    messages : int
        Messages recovered, all files.
    per_topic : dict of str to int
    complete : bool
        True when every file was already complete (nothing was lost).
    """

    files: list[str] = field(default_factory=list)
    messages: int = 0
    per_topic: dict[str, int] = field(default_factory=dict)
    complete: bool = True


def scan(path: Path) -> tuple[Header | None, list[object], bool]:
    """Records of ``path`` up to the last complete one, and whether the file ended cleanly."""
    records: list[object] = []
    header = None
    try:
        with open(path, "rb") as fh:
            for rec in StreamReader(fh, skip_magic=False).records:
                if isinstance(rec, Header):
                    header = rec
                records.append(rec)
        return header, records, True
    except OSError as exc:
        raise BagError(f"{path}: cannot read: {exc.strerror or exc}") from None
    except Exception:  # noqa: BLE001 - a cut file ends in any of several parse errors
        return header, records, False


def _bag_files(path: Path) -> tuple[Path, list[Path]]:
    if not path.exists():
        raise BagError(f"{path}: no such bag")
    if path.is_dir():
        files = sorted(path.glob("*.mcap"), key=lambda p: (len(p.name), p.name))
        if not files:
            raise BagError(f"{path}: not a bag folder (no .mcap file in it)")
        return path, files
    return path.parent, [path]


def recover(path: str | Path) -> RecoverReport:
    """Rewrite the bag at ``path`` (folder or ``.mcap`` file) as a complete bag; see the module doc."""
    folder, files = _bag_files(Path(path))
    report = RecoverReport()
    topics: dict[str, TopicInfo] = {}
    entries = []
    for f in files:
        header, records, clean = scan(f)
        if header is None:
            raise BagError(f"{f}: not an MCAP file (no header record)")
        report.complete &= clean
        tmp = f.with_name(f".{f.name}.recovering")
        schemas: dict[int, Schema] = {}
        channels: dict[int, Channel] = {}
        new_schema: dict[int, int] = {}
        new_channel: dict[int, int] = {}
        start, end, count = None, 0, 0
        try:
            with open(tmp, "wb") as out:
                w = Writer(out, chunk_size=DEFAULT_CHUNK, compression=CompressionType.ZSTD,
                           index_types=INDEXES)
                w.start(profile=header.profile, library=header.library)
                for rec in records:
                    if isinstance(rec, Schema) and rec.id not in schemas:
                        schemas[rec.id] = rec
                        new_schema[rec.id] = w.register_schema(rec.name, rec.encoding, rec.data)
                    elif isinstance(rec, Channel) and rec.id not in channels:
                        channels[rec.id] = rec
                        new_channel[rec.id] = w.register_channel(rec.topic, rec.message_encoding,
                                                                 new_schema.get(rec.schema_id, 0), dict(rec.metadata))
                        sch = schemas.get(rec.schema_id)
                        qos = yaml.safe_load(rec.metadata.get("offered_qos_profiles", "") or "[]") or []
                        topics.setdefault(rec.topic, TopicInfo(rec.topic, sch.name if sch else "", qos,
                                                               rec.metadata.get("topic_type_hash", "")))
                    elif isinstance(rec, Message) and rec.channel_id in new_channel:
                        w.add_message(new_channel[rec.channel_id], rec.log_time, rec.data, rec.publish_time,
                                      rec.sequence)
                        topic = channels[rec.channel_id].topic
                        topics[topic].count += 1
                        report.per_topic[topic] = report.per_topic.get(topic, 0) + 1
                        start = rec.log_time if start is None else min(start, rec.log_time)
                        end, count = max(end, rec.log_time), count + 1
                entries.append({"path": f.name, "start": start, "end": end, "count": count})
                info = metadata_dict(list(topics.values()), entries)
                w.add_metadata("rosbag2", {"serialized_metadata": yaml.safe_dump(info, sort_keys=False)})
                w.finish()
        except OSError as exc:
            tmp.unlink(missing_ok=True)
            raise BagError(f"{tmp}: cannot write the recovered file: {exc.strerror or exc}") from None
        if not clean:
            os.replace(f, f.with_name(f.name + ".truncated"))
        os.replace(tmp, f)
        report.files.append(str(f))
        report.messages += count
    write_metadata(folder, metadata_dict(list(topics.values()), entries))
    return report
