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

from dataclasses import dataclass, replace
from pathlib import Path
from typing import Iterator

from mcap.records import Chunk, ChunkIndex, Header, McapRecord, MessageIndex
from mcap.stream_reader import StreamReader, breakup_chunk

from ..errors import BagError

__all__ = ["MAGIC", "CorruptChunk", "FileWalk", "walk", "verify", "chunk_records"]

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


class FileWalk:
    """One pass over an MCAP file; iterate it for its records, then read the attributes.

    Attributes (valid once the iteration ended)
    -------------------------------------------
    header : Header or None
    corrupt : list of CorruptChunk
    indexes : list of ChunkIndex
        One per sound chunk: its offset and length, and those of its message indexes (what a summary holds).
    end : int
        (bytes) Where the last complete record ends.
    clean : bool
        False when the file ended inside a record (cut short) or the record stream broke.
    """

    def __init__(self, path: Path) -> None:
        self.path = path
        self.header: Header | None = None
        self.corrupt: list[CorruptChunk] = []
        self.indexes: list[ChunkIndex] = []
        self.end = 0
        self.clean = True

    def __iter__(self) -> Iterator[McapRecord]:
        bad: CorruptChunk | None = None  # a corrupt chunk, its messages counted from the message indexes after it
        sound: ChunkIndex | None = None  # a sound chunk's index, its message indexes still to come
        n_chunks = 0
        try:
            fh = open(self.path, "rb")
        except OSError as exc:
            raise BagError(f"{self.path}: cannot read: {exc.strerror or exc}") from None
        with fh:
            records = StreamReader(fh, skip_magic=False, emit_chunks=True, record_size_limit=1 << 31).records
            while True:
                offset = fh.tell()
                try:
                    rec = next(records)
                except StopIteration:
                    break
                except OSError as exc:
                    raise BagError(f"{self.path}: cannot read: {exc.strerror or exc}") from None
                except Exception:  # noqa: BLE001 - a cut or broken file ends in any of several parse errors
                    self.clean = False
                    break
                after = fh.tell()
                if isinstance(rec, MessageIndex) and (bad is not None or sound is not None):
                    if bad is not None:
                        bad = replace(bad, messages=bad.messages + len(rec.records))
                    elif sound is not None:
                        sound.message_index_offsets[rec.channel_id] = offset
                        sound.message_index_length = after - min(sound.message_index_offsets.values())
                    self.end = after
                    continue
                if bad is not None:
                    self.corrupt.append(bad)
                bad, sound = None, None
                self.end = after
                if isinstance(rec, Header):
                    self.header = rec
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


def walk(path: str | Path) -> FileWalk:
    """A :class:`FileWalk` over ``path``."""
    return FileWalk(Path(path))


def verify(path: str | Path) -> list[CorruptChunk]:
    """The corrupt chunks of the MCAP file ``path`` (empty when every chunk is sound)."""
    w = walk(path)
    for _ in w:
        pass
    return w.corrupt
