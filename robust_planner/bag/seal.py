"""Finish, in place, an MCAP file that stops at a record boundary: what a recorder does when a write fails.

When the disk fills up (or another write fails) the writer's own state can no longer be trusted, and
there is no room for a second copy. :func:`seal` cuts the file back to ``good`` (the end of its last
complete chunk and message indexes, a boundary the writer tracked), reads it from the start, and
appends what a finished file has after its data: the ``rosbag2`` metadata record, DataEnd, and a
summary (schemas, channels, statistics, metadata index, chunk indexes, summary offsets), the footer
and the closing magic. The cost is one read of the file and a few bytes per chunk of writing.
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import Callable

from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Message,
    MessageIndex,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)
from mcap.stream_reader import StreamReader

from ..errors import BagError
from .integrity import chunk_records

__all__ = ["seal"]

_MAGIC = b"\x89MCAP0\r\n"


def seal(path: str | Path, good: int,
         metadata: Callable[[dict[str, int], int, int], dict[str, str]] | None = None) -> dict[str, int]:
    """Cut ``path`` to ``good`` bytes and append a summary; returns the messages it holds per topic.

    Parameters
    ----------
    path : str or Path
        An MCAP file whose first ``good`` bytes are whole records (header, chunks, message indexes).
    good : int
        (bytes) Where its last complete record ends.
    metadata : callable, optional
        ``metadata(per_topic_counts, start_ns, end_ns)`` -> the ``rosbag2`` metadata record's content
        (``serialized_metadata``), made once the file's content is known.
    """
    p = Path(path)
    try:
        with open(p, "r+b") as fh:
            fh.truncate(good)
            fh.seek(0)
            found = _scan(fh, good)
            per_topic = {found["channels"][c].topic: n for c, n in found["counts"].items() if c in found["channels"]}
            meta = metadata(per_topic, found["start"], found["end"]) if metadata is not None else None
            fh.seek(good)
            fh.write(_tail(found, good, meta))
            fh.flush()
            os.fsync(fh.fileno())
    except OSError as exc:
        raise BagError(f"{p}: cannot finish the file: {exc.strerror or exc}") from None
    return per_topic


def _scan(fh, end: int) -> dict:
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    counts: dict[int, int] = {}
    indexes: list[ChunkIndex] = []
    start_t, end_t, count = None, 0, 0
    records = StreamReader(fh, emit_chunks=True).records
    while fh.tell() < end:
        at = fh.tell()
        try:
            rec = next(records)
        except StopIteration:
            break
        except Exception as exc:  # noqa: BLE001 - the writer's boundary is wrong: say so
            raise BagError(f"{fh.name}: not whole records up to byte {end} ({type(exc).__name__})") from None
        if isinstance(rec, Chunk):
            inner = chunk_records(rec)
            indexes.append(ChunkIndex(
                message_start_time=rec.message_start_time, message_end_time=rec.message_end_time,
                chunk_start_offset=at, chunk_length=fh.tell() - at, message_index_offsets={},
                message_index_length=0, compression=rec.compression, compressed_size=len(rec.data),
                uncompressed_size=rec.uncompressed_size))
            for r in inner:
                if isinstance(r, Schema):
                    schemas.setdefault(r.id, r)
                elif isinstance(r, Channel):
                    channels.setdefault(r.id, r)
                elif isinstance(r, Message):
                    counts[r.channel_id] = counts.get(r.channel_id, 0) + 1
                    start_t = r.log_time if start_t is None else min(start_t, r.log_time)
                    end_t, count = max(end_t, r.log_time), count + 1
        elif isinstance(rec, MessageIndex) and indexes:
            idx = indexes[-1]
            idx.message_index_offsets[rec.channel_id] = at
            idx.message_index_length = fh.tell() - (min(idx.message_index_offsets.values()))
        elif isinstance(rec, Schema):
            schemas.setdefault(rec.id, rec)
        elif isinstance(rec, Channel):
            channels.setdefault(rec.id, rec)
    return {"schemas": schemas, "channels": channels, "counts": counts, "indexes": indexes,
            "start": start_t or 0, "end": end_t, "count": count}


def _tail(found: dict, good: int, metadata: dict[str, str] | None) -> bytes:
    b = RecordBuilder()
    meta_offset = good + b.count
    if metadata is not None:
        Metadata(name="rosbag2", metadata=metadata).write(b)
    meta_length = good + b.count - meta_offset
    DataEnd(data_section_crc=0).write(b)
    summary_start = good + b.count
    groups: list[SummaryOffset] = []

    def group(opcode: int, items: list) -> None:
        if not items:
            return
        at = good + b.count
        for it in items:
            it.write(b)
        groups.append(SummaryOffset(group_opcode=opcode, group_start=at, group_length=good + b.count - at))

    group(Opcode.SCHEMA, list(found["schemas"].values()))
    group(Opcode.CHANNEL, list(found["channels"].values()))
    group(Opcode.STATISTICS, [Statistics(
        attachment_count=0, channel_count=len(found["channels"]), channel_message_counts=found["counts"],
        chunk_count=len(found["indexes"]), message_count=found["count"], message_end_time=found["end"],
        message_start_time=found["start"], metadata_count=1 if metadata is not None else 0,
        schema_count=len(found["schemas"]))])
    if metadata is not None:
        group(Opcode.METADATA_INDEX, [MetadataIndex(offset=meta_offset, length=meta_length, name="rosbag2")])
    group(Opcode.CHUNK_INDEX, found["indexes"])
    offsets_start = good + b.count
    for g in groups:
        g.write(b)
    Footer(summary_start=summary_start, summary_offset_start=offsets_start, summary_crc=0).write(b)
    return b.end() + _MAGIC
