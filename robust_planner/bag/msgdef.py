"""ROS 2 message definitions (``.msg``) as rosbag2 stores them, read from the installed interfaces.

The schema of an MCAP channel in the ``ros2`` profile is the ``ros2msg`` text
of the type followed by every type it depends on, each behind a delimiter
line, in the order rosbag2's MCAP plugin writes them (depth first, the
dependencies of each type sorted by name, each type once)::

    <text of pkg/msg/Type>
    ================================================================================
    MSG: std_msgs/Header
    <text of std_msgs/Header>
    ...

Only the text of the installed ``share/<pkg>/msg/<Type>.msg`` files is used.
"""
from __future__ import annotations

import os
import re
import sys
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

from ..errors import BagError

__all__ = ["Field", "PRIMITIVE_SIZES", "normalize", "definition", "fields", "full_text"]

#: Size in bytes (and CDR alignment) of each primitive type.
PRIMITIVE_SIZES = {"bool": 1, "byte": 1, "char": 1, "int8": 1, "uint8": 1, "int16": 2, "uint16": 2,
                   "int32": 4, "uint32": 4, "int64": 8, "uint64": 8, "float32": 4, "float64": 8}
STRINGS = ("string", "wstring")
DELIMITER = "=" * 80 + "\n"
_TYPE = re.compile(r"^([A-Za-z][\w/]*)(?:<=\d+)?(?:\[(<=)?(\d*)\])?$")
_NAME = re.compile(r"^([A-Za-z][A-Za-z0-9_]*)/(?:msg/)?([A-Za-z][A-Za-z0-9_]*)$")


@dataclass(frozen=True)
class Field:
    """One field of a message.

    Attributes
    ----------
    name : str
    type : str
        A primitive, ``string``/``wstring``, or a message ``pkg/msg/Type``.
    array : None, int or -1
        None for a scalar, ``n`` for a fixed array ``T[n]``, -1 for a
        sequence ``T[]`` or ``T[<=n]``.
    """

    name: str
    type: str
    array: int | None = None


def normalize(typename: str) -> str:
    """``pkg/Type`` or ``pkg/msg/Type`` -> ``pkg/msg/Type``; :class:`BagError` otherwise."""
    m = _NAME.match(typename)
    if not m:
        raise BagError(f"message type must be pkg/msg/Type, got {typename!r}")
    return f"{m.group(1)}/msg/{m.group(2)}"


def _share_dirs() -> list[Path]:
    dirs = [Path(sys.prefix) / "share"]
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        if prefix:
            dirs.append(Path(prefix) / "share")
    return dirs


@lru_cache(maxsize=None)
def definition(typename: str) -> str:
    """The text of the installed ``.msg`` file of ``typename``."""
    pkg, _, name = normalize(typename).split("/")
    for share in _share_dirs():
        path = share / pkg / "msg" / f"{name}.msg"
        if path.is_file():
            try:
                return path.read_text(encoding="utf-8")
            except OSError as exc:
                raise BagError(f"{path}: cannot read message definition: {exc.strerror}") from None
    raise BagError(f"no message definition for {typename} (looked in {', '.join(map(str, _share_dirs()))})")


@lru_cache(maxsize=None)
def fields(typename: str) -> tuple[Field, ...]:
    """Fields of ``typename`` in order (constants skipped)."""
    pkg = normalize(typename).split("/")[0]
    out = []
    for raw in definition(typename).splitlines():
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        parts = line.split(None, 2)
        if len(parts) < 2:
            raise BagError(f"{typename}: cannot parse line {raw!r}")
        type_tok, rest = parts[0], parts[1:]
        if "=" in rest[0] or (len(rest) > 1 and rest[1].lstrip().startswith("=")):
            continue  # a constant
        m = _TYPE.match(type_tok)
        if not m:
            raise BagError(f"{typename}: cannot parse type {type_tok!r}")
        base = m.group(1)
        if base not in PRIMITIVE_SIZES and base not in STRINGS:
            base = normalize(base if "/" in base else f"{pkg}/{base}")
        array = None
        if "[" in type_tok:
            array = -1 if (m.group(2) or not m.group(3)) else int(m.group(3))
        out.append(Field(rest[0], base, array))
    return tuple(out)


def _dependencies(typename: str) -> list[str]:
    """Message types named in the definition, as written (``pkg/Type``), sorted."""
    deps = set()
    for f in fields(typename):
        if f.type not in PRIMITIVE_SIZES and f.type not in STRINGS:
            p, _, n = f.type.split("/")
            deps.add(f"{p}/{n}")
    return sorted(deps)


@lru_cache(maxsize=None)
def full_text(typename: str) -> str:
    """The ``ros2msg`` schema text: the definition and all its dependencies, rosbag2 style."""
    seen: set[str] = set()

    def append(name: str, depth: int) -> str:
        if depth <= 0:
            raise BagError(f"message definition of {typename} nests too deeply")
        text = definition(name)
        for dep in _dependencies(name):
            if dep not in seen:
                seen.add(dep)
                text += "\n" + DELIMITER + f"MSG: {dep}\n" + append(dep, depth - 1)
        return text

    return append(normalize(typename), 50)
