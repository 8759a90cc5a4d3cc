"""Input files: read only from regular files, within a size cap.

Every file the package reads on a user's behalf (a config, a plan, a model file, the files of a bag folder)
is first checked here by its ``stat`` (no ``open``): a FIFO would block the reader for ever, a device such
as ``/dev/zero`` would be read without end, and a huge file would fill the memory. Each is refused with one
line naming the path and what it is.
"""
from __future__ import annotations

import os
import stat
from pathlib import Path

from ..errors import PlannerError

__all__ = ["MAX_TEXT_BYTES", "MAX_BAG_FILE_BYTES", "regular_file", "read_text", "kind_of"]

MAX_TEXT_BYTES = 64 * 2**20
"""(B) The largest config, plan or model file read."""
MAX_BAG_FILE_BYTES = 2**40
"""(B) The largest MCAP file of a bag read (1 TiB)."""


def kind_of(mode: int) -> str:
    """What a non-regular file is, in words (``a FIFO``, ``a character device`` ...)."""
    for test, name in ((stat.S_ISDIR, "a folder"), (stat.S_ISFIFO, "a FIFO (named pipe)"),
                       (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
                       (stat.S_ISSOCK, "a socket")):
        if test(mode):
            return name
    return "not a regular file"


def regular_file(path: str | Path, what: str, error: type[PlannerError], cap: int = MAX_TEXT_BYTES) -> Path:
    """``path`` checked as a regular file of at most ``cap`` bytes (links are followed).

    Raises ``error`` (one line: the path, what was expected, what it is) when it is missing, is a folder,
    FIFO, device or socket, or is larger than ``cap``.
    """
    p = Path(path)
    try:
        st = os.stat(p)
    except OSError as exc:
        raise error(f"{p}: cannot read {what}: {exc.strerror or exc}") from None
    if not stat.S_ISREG(st.st_mode):
        raise error(f"{p}: {what} must be a regular file, but this is {kind_of(st.st_mode)}")
    if st.st_size > cap:
        raise error(f"{p}: {what} is {st.st_size / 2**20:.0f} MiB, more than the {cap / 2**20:.0f} MiB read at most")
    return p


def read_text(path: str | Path, what: str, error: type[PlannerError], cap: int = MAX_TEXT_BYTES) -> str:
    """The UTF-8 text of the regular file ``path`` (:func:`regular_file`); ``error`` for a non-UTF-8 file."""
    p = regular_file(path, what, error, cap)
    try:
        with open(p, "rb") as fh:
            data = fh.read(cap + 1)
    except OSError as exc:
        raise error(f"{p}: cannot read {what}: {exc.strerror or exc}") from None
    if len(data) > cap:  # it grew since the stat
        raise error(f"{p}: {what} is more than the {cap / 2**20:.0f} MiB read at most")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise error(f"{p}: not a UTF-8 text file (byte {exc.start} is not UTF-8), so not a {what}") from None
