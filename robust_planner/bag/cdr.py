"""Plain-CDR (XCDR1) decoding of ROS 2 messages from their ``.msg`` definitions, without ROS.

A serialized ROS 2 message is a 4-byte encapsulation header (``00 01`` for
little endian, ``00 00`` for big endian, two option bytes), then the fields
in order; every primitive is aligned to its own size (1, 2, 4 or 8 bytes)
counted from the end of the header, strings are a ``uint32`` length
(including the terminating NUL) and the bytes, sequences a ``uint32``
count and the elements. The payload ends at the last field: anything after
it (rclpy's ``serialize_message`` returns a few stale bytes past the end,
and leaves stale bytes in the padding) is not part of the message; :func:`exact`
returns the canonical bytes.
"""
from __future__ import annotations

import struct
from typing import Any

from ..errors import BagError
from .msgdef import PRIMITIVE_SIZES, fields

__all__ = ["decode", "cdr_size", "exact"]

_FMT = {"bool": "?", "byte": "B", "char": "B", "int8": "b", "uint8": "B", "int16": "h", "uint16": "H",
        "int32": "i", "uint32": "I", "int64": "q", "uint64": "Q", "float32": "f", "float64": "d"}


class _Cursor:
    def __init__(self, data: bytes | memoryview) -> None:
        if len(data) < 4 or bytes(data[:2]) not in (b"\x00\x00", b"\x00\x01"):
            raise BagError("not a CDR payload: bad encapsulation header")
        self.buf = memoryview(data)[4:]
        self.end = "<" if data[1] == 1 else ">"
        self.pos = 0
        self.padding: list[tuple[int, int]] = []

    def take(self, size: int, count: int = 1) -> memoryview:
        if count and size > 1 and self.pos % size:
            pad = -self.pos % size
            self.padding.append((self.pos, pad))
            self.pos += pad
        stop = self.pos + size * count
        if stop > len(self.buf):
            raise BagError(f"CDR payload truncated: needs {stop + 4} bytes, has {len(self.buf) + 4}")
        view = self.buf[self.pos:stop]
        self.pos = stop
        return view

    def uint32(self) -> int:
        return struct.unpack(self.end + "I", self.take(4))[0]


def _value(cur: _Cursor, typ: str, count: int | None, build: bool) -> Any:
    if count is None:
        n = 1
    elif count < 0:
        n = cur.uint32()
    else:
        n = count
    if typ in PRIMITIVE_SIZES:
        size = PRIMITIVE_SIZES[typ]
        raw = cur.take(size, n)
        if not build:
            return None
        vals = list(struct.unpack(f"{cur.end}{n}{_FMT[typ]}", raw)) if n else []
        return vals[0] if count is None else vals
    if typ in ("string", "wstring"):
        out = []
        for _ in range(n):
            length = cur.uint32()
            width = 1 if typ == "string" else 4
            raw = cur.take(1, length * width)
            if build:
                text = bytes(raw).decode("utf-8" if width == 1 else "utf-32-le" if cur.end == "<" else "utf-32-be")
                out.append(text.rstrip("\x00"))
        if not build:
            return None
        return out[0] if count is None else out
    items = [_message(cur, typ, build) for _ in range(n)]
    return (items[0] if count is None else items) if build else None


def _message(cur: _Cursor, typename: str, build: bool) -> Any:
    fs = fields(typename)
    if not fs:  # an empty message carries one placeholder byte
        cur.take(1)
        return {} if build else None
    out = {f.name: _value(cur, f.type, f.array, build) for f in fs}
    return out if build else None


def decode(data: bytes | memoryview, typename: str) -> dict[str, Any]:
    """The message as nested dicts and lists (field name -> value).

    Raises :class:`BagError` for a payload that is too short for the type.
    """
    return _message(_Cursor(data), typename, True)


def cdr_size(data: bytes | memoryview, typename: str) -> int:
    """Exact length in bytes (header included) of the ``typename`` message at the start of ``data``."""
    cur = _Cursor(data)
    _message(cur, typename, False)
    return cur.pos + 4


def exact(data: bytes | memoryview, typename: str) -> bytes:
    """``data`` cut to its exact CDR length, alignment padding zeroed.

    rclpy's serializer leaves stale bytes past the payload and in the
    alignment padding; the result is the canonical encoding, byte for byte
    what any conforming CDR writer produces for the same message.
    """
    cur = _Cursor(data)
    _message(cur, typename, False)
    out = bytearray(memoryview(data)[: cur.pos + 4])
    out[2:4] = b"\x00\x00"  # encapsulation options unused
    for start, size in cur.padding:
        out[4 + start: 4 + start + size] = bytes(size)
    return bytes(out)
