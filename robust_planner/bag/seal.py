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
from typing import Any, Callable

from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Channel,
    DataEnd,
    Footer,
    Message,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)

from ..errors import BagError
from .integrity import MAGIC, walk

__all__ = ["seal"]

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
        found = _scan(p, good)
        per_topic = {found["channels"][c].topic: n for c, n in found["counts"].items() if c in found["channels"]}
        meta = metadata(per_topic, found["start"], found["end"]) if metadata is not None else None
        with open(p, "r+b") as fh:
            fh.seek(good)
            fh.write(_tail(found, good, meta))
            fh.flush()
            os.fsync(fh.fileno())
    except BagError:
        raise
    except OSError as exc:
        raise BagError(f"{p}: cannot finish the file: {exc.strerror or exc}") from None
    return per_topic


def _scan(path: Path, end: int) -> dict[str, Any]:
    """Schemas, channels, message counts and times, and the sound chunks' indexes of the file's first ``end`` bytes."""
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    counts: dict[int, int] = {}
    start_t, end_t, count = None, 0, 0
    w = walk(path)
    for r in w:
        if isinstance(r, Schema):
            schemas.setdefault(r.id, r)
        elif isinstance(r, Channel):
            channels.setdefault(r.id, r)
        elif isinstance(r, Message):
            counts[r.channel_id] = counts.get(r.channel_id, 0) + 1
            start_t = r.log_time if start_t is None else min(start_t, r.log_time)
            end_t, count = max(end_t, r.log_time), count + 1
    if w.end != end:  # the writer's boundary is wrong: say so rather than index half a record
        raise BagError(f"{path}: not whole records up to byte {end} (they end at byte {w.end})")
    return {"schemas": schemas, "channels": channels, "counts": counts, "indexes": w.indexes,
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
    return b.end() + MAGIC
