"""A command's output files, written all or nothing.

Every output is first written to a temporary file beside its target; only when all of them are
written are they moved into place (``os.replace``), each with the mode an existing target had, or the
usual mode for a new file (``0o666`` less the umask). Two outputs on one path, a missing folder or a
folder that cannot be written are refused before any work is done (:meth:`Outputs.check`). A failure
removes every temporary: nothing half-written is left, and no earlier output of the same command stays.
"""
from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from typing import Any, Callable

from ..errors import PlanFileError
from .inputs import kind_of

__all__ = ["Outputs", "clean_json", "json_text", "current_umask"]


def clean_json(v: Any) -> Any:
    """Non-finite floats (anywhere in dicts and lists) become None, JSON's null."""
    import math

    if isinstance(v, float) and not math.isfinite(v):
        return None
    if isinstance(v, dict):
        return {k: clean_json(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        try:  # a row of finite numbers, as is: the long arrays of a plan, without a call per number
            if all(map(math.isfinite, v)):
                return list(v)
        except TypeError:  # not all numbers
            pass
        return [clean_json(x) for x in v]
    return v


def json_text(data: Any) -> str:
    """``data`` as JSON, one member per line (indented by one space a level), each array of numbers (or of rows
    of numbers) on one line: readable, and written by the json module's C encoder (an indented dump of a
    plan's arrays is its pure-Python encoder, a number per line: a fifth of a second for a crane's PLAN.json)."""
    return _json_text(clean_json(data), 0)


def _json_text(v: Any, level: int) -> str:
    pad, inner = " " * level, " " * (level + 1)
    if isinstance(v, dict) and v and all(isinstance(k, str) for k in v):
        items = [f"{inner}{json.dumps(k)}: {_json_text(x, level + 1)}" for k, x in v.items()]
        return "{\n" + ",\n".join(items) + "\n" + pad + "}"
    if isinstance(v, list) and v and not all(_numbers(x) for x in v):
        return "[\n" + ",\n".join(inner + _json_text(x, level + 1) for x in v) + "\n" + pad + "]"
    return json.dumps(v, allow_nan=False)


def _numbers(v: Any) -> bool:
    """A number, null, or a list of them (a row)."""
    if v is None or isinstance(v, (int, float)):
        return True
    return isinstance(v, list) and all(x is None or isinstance(x, (int, float)) for x in v)


def current_umask() -> int:
    """The process's umask (read without changing it for longer than two calls)."""
    mask = os.umask(0)
    os.umask(mask)
    return mask


class Outputs:
    """Collects ``(path, writer)`` pairs and writes them together with :meth:`commit`.

    Parameters
    ----------
    folder : str or Path, optional
        A folder the outputs go into that may not exist yet: created at commit (and removed again
        if the commit fails).
    """

    def __init__(self, folder: str | Path | None = None) -> None:
        self._folder = Path(folder) if folder is not None else None
        self._items: list[tuple[Path, Callable[[Path], None]]] = []

    @classmethod
    def precheck(cls, *paths: str | Path | None, folder: str | Path | None = None) -> None:
        """Refuse, before the work, a set of output paths (None: not asked for) that cannot all be written."""
        out = cls(folder)
        for p in paths:
            if p is not None:
                out.add(p, lambda _tmp: None)
        out.check()

    # --- declaring ------------------------------------------------------------
    def add(self, path: str | Path, write: Callable[[Path], None]) -> None:
        """An output written by ``write(tmp_path)`` (the temporary has the target's suffix)."""
        if not str(path).strip():
            raise PlanFileError("an output path is empty")
        p = Path(path)
        if any(os.path.abspath(q) == os.path.abspath(p) for q, _ in self._items):
            raise PlanFileError(f"{p}: given for two outputs; each output needs its own path")
        self._items.append((p, write))

    def text(self, path: str | Path, text: str) -> None:
        def write(tmp: Path) -> None:
            tmp.write_text(text, encoding="utf-8", newline="")

        self.add(path, write)

    def json(self, path: str | Path, data: Any) -> None:
        self.text(path, json_text(data))

    # --- checking and writing -------------------------------------------------
    def check(self) -> None:
        """Refuse, before any work, outputs that cannot be written (:class:`PlanFileError`, one line)."""
        for p, _ in self._items:
            folder = p.parent if str(p.parent) else Path(".")
            if self._folder is not None and os.path.abspath(folder) == os.path.abspath(self._folder) \
                    and not self._folder.exists():
                folder = self._folder.parent if str(self._folder.parent) else Path(".")
            if p.is_dir():
                raise PlanFileError(f"{p}: is a folder, not a file")
            if p.exists() and not p.is_file():  # a device, FIFO or socket is never replaced by a file

                raise PlanFileError(f"{p}: exists and is {kind_of(p.stat().st_mode)}, not a regular file; "
                                    "refusing to replace it (give a file path)")
            if not folder.is_dir():
                what = "is not a folder" if folder.exists() else "does not exist"
                raise PlanFileError(f"{p}: folder {folder} {what}")
            if not os.access(folder, os.W_OK | os.X_OK):
                raise PlanFileError(f"{p}: cannot write in {folder} (permission denied)")
            if p.exists() and not os.access(p, os.W_OK) and not os.access(folder, os.W_OK):
                raise PlanFileError(f"{p}: cannot be replaced (permission denied)")

    def commit(self) -> None:
        """Write every output to a temporary, then move all into place; on failure remove them all."""
        self.check()
        made = False
        if self._folder is not None and not self._folder.exists():
            try:
                self._folder.mkdir()
                made = True
            except OSError as exc:
                raise PlanFileError(f"{self._folder}: cannot create the folder: {exc.strerror or exc}") from None
        temps: list[tuple[Path, Path]] = []
        current = None
        try:
            for p, write in self._items:
                current = p
                fd, name = tempfile.mkstemp(prefix=f".{p.name}.", suffix=p.suffix, dir=p.parent if str(p.parent) else ".")
                os.close(fd)
                tmp = Path(name)
                temps.append((tmp, p))
                write(tmp)
                with open(tmp, "rb+") as fh:
                    os.fsync(fh.fileno())
            new_mode = 0o666 & ~current_umask()
            for tmp, p in temps:
                current = p
                os.chmod(tmp, (p.stat().st_mode & 0o7777) if p.exists() else new_mode)
            for tmp, p in temps:
                current = p
                os.replace(tmp, p)
        except PlanFileError:
            self._discard(temps, made)
            raise
        except (OSError, ValueError) as exc:
            self._discard(temps, made)
            reason = getattr(exc, "strerror", None) or str(exc)
            raise PlanFileError(f"{current}: cannot write: {reason}") from None
        except BaseException:
            self._discard(temps, made)
            raise

    def _discard(self, temps: list[tuple[Path, Path]], made: bool) -> None:
        for tmp, _ in temps:
            tmp.unlink(missing_ok=True)
        if made and self._folder is not None:
            try:
                self._folder.rmdir()
            except OSError:
                pass
