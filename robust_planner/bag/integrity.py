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

from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

from mcap.records import Chunk, Header, McapRecord, MessageIndex
from mcap.stream_reader import StreamReader, breakup_chunk

from ..errors import BagError

__all__ = ["CorruptChunk", "FileWalk", "walk", "verify", "chunk_records"]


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
    clean : bool
        False when the file ended inside a record (cut short) or the record stream broke.
    """

    def __init__(self, path: Path) -> None:
        self.path = path
        self.header: Header | None = None
        self.corrupt: list[CorruptChunk] = []
        self.clean = True

    def __iter__(self) -> Iterator[McapRecord]:
        pending: tuple[int, Chunk, int] | None = None  # (offset, chunk, index) awaiting its message indexes
        lost = 0
        n_chunks = 0
        try:
            fh = open(self.path, "rb")
        except OSError as exc:
            raise BagError(f"{self.path}: cannot read: {exc.strerror or exc}") from None
        with fh:
            reader = StreamReader(fh, skip_magic=False, emit_chunks=True, record_size_limit=1 << 31)
            records = reader.records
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
                if isinstance(rec, MessageIndex) and pending is not None:
                    lost += len(rec.records)
                    continue
                if pending is not None:
                    self._corrupt(pending, lost)
                    pending = None
                if isinstance(rec, Header):
                    self.header = rec
                if isinstance(rec, Chunk):
                    try:
                        inner = chunk_records(rec)
                    except ValueError as exc:
                        pending, lost = (offset, rec, n_chunks), 0
                        self._reason = str(exc)
                        n_chunks += 1
                        continue
                    n_chunks += 1
                    yield from inner
                    continue
                yield rec
            if pending is not None:
                self._corrupt(pending, lost)

    def _corrupt(self, pending: tuple[int, Chunk, int], lost: int) -> None:
        offset, _, index = pending
        self.corrupt.append(CorruptChunk(str(self.path), index, offset, lost, self._reason))


def walk(path: str | Path) -> FileWalk:
    """A :class:`FileWalk` over ``path``."""
    return FileWalk(Path(path))


def verify(path: str | Path) -> list[CorruptChunk]:
    """The corrupt chunks of the MCAP file ``path`` (empty when every chunk is sound)."""
    w = walk(path)
    for _ in w:
        pass
    return w.corrupt
