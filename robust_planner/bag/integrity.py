"""Chunk integrity of MCAP files: every chunk decompressed and checked against its CRC.

An MCAP chunk stores ``uncompressed_crc``, the CRC-32 of its decompressed records. A chunk whose
bytes were altered either fails to decompress, fails its CRC, or holds records that do not parse;
in all three cases none of its messages can be trusted, and the whole chunk counts as corrupt. The
message indexes that follow a chunk in the file say how many messages it held, so the loss is
known even when the chunk cannot be read.

:func:`walk` reads a file from the start, record by record (so it works on a file cut short, with
no summary), and yields every record of the file with the records of each sound chunk in place of
the chunk. :func:`verify` lists the corrupt chunks of a file.
"""
from __future__ import annotations

import io
import mmap
import os
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Iterator

from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.records import (Attachment, AttachmentIndex, Channel, Chunk, ChunkIndex, DataEnd, Footer, Header,
                          McapRecord, Message, MessageIndex, Metadata, MetadataIndex, Schema, Statistics,
                          SummaryOffset)
from mcap.stream_reader import breakup_chunk

from ..errors import BagError

__all__ = ["MAGIC", "CorruptChunk", "Gap", "FileWalk", "walk", "walked", "verify", "chunk_records"]

MAGIC = b"\x89MCAP0\r\n"
"""The bytes every MCAP file starts (and ends) with."""


@dataclass(frozen=True)
class CorruptChunk:
    """One chunk that cannot be trusted.

    Attributes
    ----------
    file : str
        The MCAP file.
    index : int
        Its position among the file's chunks, from 0.
    offset : int
        Byte offset of the chunk record in the file.
    messages : int
        Messages it held, from its message indexes (0 when they are missing too).
    reason : str
        What failed: decompression, the CRC, or the records inside.
    """

    file: str
    index: int
    offset: int
    messages: int
    reason: str

    def describe(self) -> str:
        return (f"{self.file}: chunk {self.index} at byte {self.offset} is corrupt ({self.reason}; "
                f"{self.messages} messages)")


def chunk_records(chunk: Chunk) -> list[McapRecord]:
    """The records inside ``chunk``, decompressed and CRC-checked; ValueError saying what failed."""
    try:
        records = breakup_chunk(chunk, validate_crc=True)
    except Exception as exc:  # noqa: BLE001 - zstd, lz4, CRC and record parsing each raise their own
        text = str(exc)
        if "crc" in text.lower():
            raise ValueError(f"CRC mismatch: stored {chunk.uncompressed_crc:#010x}") from None
        raise ValueError(f"cannot decompress or parse it: {type(exc).__name__}") from None
    return records  # (a chunk written without a CRC, uncompressed_crc 0, is checked by its parse only)


@dataclass(frozen=True)
class Gap:
    """Bytes of a file that hold no readable record (a damaged header, a broken record, a zero-filled tail).

    Attributes
    ----------
    file : str
    start, end : int
        The byte range ``[start, end)``.
    zeros : bool
        True when every byte of it is zero (space a crashed writer reserved but never filled).
    """

    file: str
    start: int
    end: int
    zeros: bool

    def describe(self) -> str:
        what = "zero-filled" if self.zeros else "unreadable"
        return f"{self.file}: bytes {self.start}..{self.end} are {what} ({self.end - self.start} bytes)"


_OPCODES = {int(o) for o in Opcode}
_RECORDS: dict[int, Any] = {
    Opcode.HEADER: Header.read, Opcode.FOOTER: Footer.read, Opcode.SCHEMA: Schema.read,
    Opcode.CHANNEL: Channel.read, Opcode.CHUNK: Chunk.read, Opcode.MESSAGE_INDEX: MessageIndex.read,
    Opcode.CHUNK_INDEX: ChunkIndex.read, Opcode.DATA_END: DataEnd.read, Opcode.ATTACHMENT: Attachment.read,
    Opcode.ATTACHMENT_INDEX: AttachmentIndex.read, Opcode.METADATA: Metadata.read,
    Opcode.METADATA_INDEX: MetadataIndex.read, Opcode.STATISTICS: Statistics.read,
    Opcode.SUMMARY_OFFSET: SummaryOffset.read,
}


def _record_at(data: Any, pos: int, size: int) -> tuple[McapRecord | None, int]:
    """The record that starts at byte ``pos`` and where it ends; ``(None, pos)`` when none parses there
    (an unknown opcode such as the 0 of a zero-filled region, a length past the end, a broken field)."""
    if pos + 9 > size or data[pos] not in _OPCODES:
        return None, pos
    opcode = data[pos]
    length = int.from_bytes(data[pos + 1:pos + 9], "little")
    end = pos + 9 + length
    if end > size:
        return None, pos
    stream = ReadDataStream(io.BytesIO(data[pos + 9:end]))
    try:
        rec = Message.read(stream, length) if opcode == Opcode.MESSAGE else _RECORDS[opcode](stream)
    except Exception:  # noqa: BLE001 - a damaged record fails in any of several ways
        return None, pos
    if stream.count != length:  # a length field that does not fit its record (a damaged byte in it)
        return None, pos
    return rec, end


def _next_chunk(data: Any, start: int, size: int) -> int | None:
    """The offset of the next sound chunk (it parses and passes its CRC) at or after ``start``, or None.

    Candidates are found with ``find`` (C speed: a zero-filled region is crossed at disk speed); most are
    ruled out by their length field before any parse.
    """
    pos = start
    while True:
        pos = data.find(b"\x06", pos, size)
        if pos < 0:
            return None
        length = int.from_bytes(data[pos + 1:pos + 9], "little") if pos + 9 <= size else size
        if pos + 9 + length <= size:
            rec, _ = _record_at(data, pos, size)
            if isinstance(rec, Chunk):
                try:
                    chunk_records(rec)
                    return pos
                except ValueError:
                    pass
        pos += 1


def _all_zero(data: Any, start: int, end: int) -> bool:
    step = 1 << 24
    return all(not data[i:min(i + step, end)].strip(b"\0") for i in range(start, end, step))


class FileWalk:
    """One pass over an MCAP file; iterate it for its records, then read the attributes.

    The file is read record by record from its start. Where no record parses (a damaged header, a broken
    record, the zero-filled tail of a crashed writer), the walk resynchronises on the next sound chunk
    (:func:`_next_chunk`) and goes on from there, so every chunk that passes its CRC is read wherever it is.

    Attributes (valid once the iteration ended)
    -------------------------------------------
    header : Header or None
    corrupt : list of CorruptChunk
    gaps : list of Gap
        Byte ranges with no readable record (skipped).
    indexes : list of ChunkIndex
        One per sound chunk: its offset and length, and those of its message indexes (what a summary holds).
    end : int
        (bytes) Where the last complete record ends.
    clean : bool
        False when the file ended inside a record (cut short) or the record stream broke.
    finished : bool
        The file ends with its footer (it was closed properly).
    footer_fault : str
        Why the footer cannot be trusted ("" when it can): a summary offset that is not where the summary is.
    """

    def __init__(self, path: Path) -> None:
        self.path = path
        self.header: Header | None = None
        self.corrupt: list[CorruptChunk] = []
        self.gaps: list[Gap] = []
        self.indexes: list[ChunkIndex] = []
        self.end = 0
        self.clean = True
        self.finished = False
        self.size = 0
        self.footer_fault = ""

    def faults(self) -> list[str]:
        """The file's faults, one line each: the one verdict of ``bag info`` and ``bag recover``."""
        out = [c.describe() for c in self.corrupt]
        out += [g.describe() + (" (the tail a crashed writer left)" if g.zeros and g.end >= self.size
                                else "; skipped up to the next sound chunk") for g in self.gaps]
        if self.header is None and self.size:
            out.append(f"{self.path}: its header record is damaged (written anew by recover)")
        if not self.finished and not self.gaps:
            out.append(f"{self.path}: not finished (no footer): cut short, or its writer was killed")
        if self.footer_fault:
            out.append(self.footer_fault)
        return out

    def __iter__(self) -> Iterator[McapRecord]:
        try:
            with open(self.path, "rb") as fh:
                size = self.size = os.fstat(fh.fileno()).st_size
                if size == 0:
                    self.clean = False
                    return
                with mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ) as data:
                    yield from self._records(data, size)
        except OSError as exc:
            raise BagError(f"{self.path}: cannot read: {exc.strerror or exc}") from None

    def _skip(self, data: Any, pos: int, size: int) -> int | None:
        """No record parses at ``pos``: note the gap up to the next sound chunk; None when there is none."""
        self.clean = False
        nxt = _next_chunk(data, pos + 1, size)
        stop = size if nxt is None else nxt
        self.gaps.append(Gap(str(self.path), pos, stop, _all_zero(data, pos, stop)))
        return nxt

    def _records(self, data: Any, size: int) -> Iterator[McapRecord]:
        bad: CorruptChunk | None = None  # a corrupt chunk, its messages counted from the message indexes after it
        sound: ChunkIndex | None = None  # a sound chunk's index, its message indexes still to come
        n_chunks = 0
        summary_at = 0
        pos: int | None = len(MAGIC) if data[:len(MAGIC)] == MAGIC else self._skip(data, 0, size)
        while pos is not None and pos < size:
            rec, after = _record_at(data, pos, size)
            if rec is None:
                pos = self._skip(data, pos, size)
                continue
            offset, pos = pos, after
            self.end = after
            if isinstance(rec, MessageIndex) and (bad is not None or sound is not None):
                if bad is not None:
                    bad = replace(bad, messages=bad.messages + len(rec.records))
                elif sound is not None:
                    sound.message_index_offsets[rec.channel_id] = offset
                    sound.message_index_length = after - min(sound.message_index_offsets.values())
                continue
            if bad is not None:
                self.corrupt.append(bad)
            bad, sound = None, None
            if isinstance(rec, Header):
                self.header = rec
            if isinstance(rec, DataEnd):
                summary_at = after
            if isinstance(rec, Footer):
                self.finished = data[after:after + len(MAGIC)] == MAGIC
                if rec.summary_start not in (0, summary_at) or not 0 <= rec.summary_offset_start < offset:
                    self.footer_fault = (f"{self.path}: its footer is damaged (it points to a summary at byte "
                                         f"{rec.summary_start}; the summary starts at byte {summary_at})")
                break
            if not isinstance(rec, Chunk):
                yield rec
                continue
            try:
                inner = chunk_records(rec)
            except ValueError as exc:
                bad = CorruptChunk(str(self.path), n_chunks, offset, 0, str(exc))
            else:
                sound = ChunkIndex(
                    message_start_time=rec.message_start_time, message_end_time=rec.message_end_time,
                    chunk_start_offset=offset, chunk_length=after - offset, message_index_offsets={},
                    message_index_length=0, compression=rec.compression, compressed_size=len(rec.data),
                    uncompressed_size=rec.uncompressed_size)
                self.indexes.append(sound)
                yield from inner
            n_chunks += 1
        if bad is not None:
            self.corrupt.append(bad)
        if pos is None or not self.finished:  # a gap to the end, or no footer: cut short
            self.clean = False


def walk(path: str | Path) -> FileWalk:
    """A :class:`FileWalk` over ``path``."""
    return FileWalk(Path(path))


def verify(path: str | Path) -> list[CorruptChunk]:
    """The corrupt chunks of the MCAP file ``path`` (empty when every chunk is sound)."""
    return walked(path).corrupt


def walked(path: str | Path) -> FileWalk:
    """A :class:`FileWalk` over ``path``, walked to its end (its attributes and :meth:`FileWalk.faults` set)."""
    w = walk(path)
    for _ in w:
        pass
    return w
