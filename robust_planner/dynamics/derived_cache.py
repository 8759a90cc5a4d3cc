"""The derived-code cache: compiled canonical systems kept on disk, keyed by the model's content.

Deriving the Pontryagin system of a model symbolically (:mod:`robust_planner.dynamics.pmp`) costs from a
fraction of a second (the flexible joint) to tens of seconds (a crane with sensitivities); the result
is Python source (:mod:`robust_planner.dynamics.codegen`). This module keeps that source in one JSON file per
``(model content, robustness terms, constrained)`` so that a fresh process plans a model it has
planned before without any symbolic work.

Key: the SHA-256 of the model's dynamics (``srepr`` of ``f``, its states, inputs, parameters and
effort inputs and input weights), the terms, the constrained flag and :data:`GENERATOR_VERSION`, the version of the
code the generators write (raised with every change to what :func:`robust_planner.dynamics.pmp.generate` emits, so
that a changed generator never reuses old code; editing a comment in the generators changes nothing). Folder: ``$ROBUST_PLANNER_CACHE_DIR``, else
``$XDG_CACHE_HOME/robust_planner/dynamics/derived``, else ``~/.cache/robust_planner/dynamics/derived``; an empty
``ROBUST_PLANNER_CACHE_DIR`` turns the cache off.

Entries for the built-in models' usual requests ship with the package (``robust_planner/dynamics/derived/``,
read-only; :mod:`robust_planner.dynamics.shipped` lists them and rebuilds them with
``python -m robust_planner.dynamics.shipped``, and a unit test fails when they are stale or when the generators
emit other code under the same :data:`GENERATOR_VERSION`), so that even the very first plan of a built-in on a new
machine does no symbolic work.

It is an optimisation only: a folder that cannot be made or written, a full disk, a damaged or foreign
entry are ignored (the system is derived again). The folder is made private (mode 0700) and an entry
is used only when it belongs to this user and no one else may write it, since it holds code that is run.
"""
from __future__ import annotations

import hashlib
import json
import os
import stat
import tempfile
from pathlib import Path
from typing import Mapping, Sequence

import sympy as sp

from ..models.base import Model

__all__ = ["cache_dir", "key", "load", "store", "store_file", "trusted", "FORMAT", "GENERATOR_VERSION", "SHIPPED"]

FORMAT = "robust_planner.derived/1"
"""The layout of an entry's JSON file."""
GENERATOR_VERSION = 4
"""The version of the generated code: raise it whenever :mod:`~robust_planner.dynamics.pmp`,
:mod:`~robust_planner.dynamics.sensitivity` or :mod:`~robust_planner.dynamics.codegen` emit different source for
the same model (``test_derived_cache`` regenerates shipped entries and fails when they differ under this number)."""
SHIPPED = Path(__file__).resolve().parent / "derived"
"""The entries that ship with the package."""


def cache_dir() -> Path | None:
    """The cache folder, or None when the cache is off."""
    env = os.environ.get("ROBUST_PLANNER_CACHE_DIR")
    if env is not None:
        return Path(env) if env.strip() else None
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "robust_planner" / "derived"


def key(model: Model, robust: Sequence[str], constrained: bool) -> str:
    """The content key of one derived system (hex SHA-256)."""
    h = hashlib.sha256()
    for part in (FORMAT, str(GENERATOR_VERSION), sp.srepr(model.f), sp.srepr(model.states), sp.srepr(model.inputs),
                 sp.srepr(model.params), _efforts(model), repr(tuple(robust)), repr(bool(constrained))):
        h.update(part.encode())
        h.update(b"\0")
    return h.hexdigest()


def _efforts(model: Model) -> str:
    """The effort inputs and weights in the key (one name and unit weights: the name, as before; several effort
    inputs: their saturation takes one bound each, ``c = [gamma_0 .. gamma_ne, nu]``)."""
    text = ",".join(model.effort_inputs)
    if len(model.effort_inputs) > 1:
        text += "|gamma per input"
    if any(r != 1.0 for r in model.weights):
        text += "|" + repr(model.weights)
    return text


def load(digest: str) -> dict[str, str] | None:
    """The sources stored under ``digest`` (function name -> source), from the user's cache or the shipped one."""
    folder = cache_dir()
    for path, own in ((folder / f"{digest}.json", True) if folder is not None else (None, True),
                      (SHIPPED / f"{digest}.json", False)):
        if path is None:
            continue
        sources = _read(path, digest, own)
        if sources is not None:
            return sources
    return None


def trusted(path: Path, own: bool = True) -> bool:
    """Whether ``path`` is a file that may be run: no one else may write it and, when ``own``, it is this
    user's (the shipped entries belong to whoever installed the package)."""
    try:
        st = path.stat()
    except OSError:
        return False
    return stat.S_ISREG(st.st_mode) and not (own and st.st_uid != os.getuid()) and not (
        st.st_mode & (stat.S_IWGRP | stat.S_IWOTH))


def _read(path: Path, digest: str, own: bool) -> dict[str, str] | None:
    if not trusted(path, own):
        return None
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(data, dict) or data.get("format") != FORMAT or data.get("key") != digest:
        return None
    sources = data.get("sources")
    if not isinstance(sources, dict) or not all(isinstance(v, str) for v in sources.values()):
        return None
    return dict(sources)


def store(digest: str, sources: Mapping[str, str], model_name: str) -> None:
    """Write the entry atomically (a temporary file renamed); any failure is ignored."""
    folder = cache_dir()
    if folder is not None:
        text = json.dumps({"format": FORMAT, "key": digest, "model": model_name, "sources": dict(sources)})
        _store_bytes(folder / f"{digest}.json", text.encode("utf-8"))


def store_file(path: Path, source: Path) -> bool:
    """Copy ``source`` to ``path`` in the cache folder atomically (a compiled kernel); False on any failure."""
    try:
        data = source.read_bytes()
    except OSError:
        return False
    return _store_bytes(path, data)


def _store_bytes(path: Path, data: bytes) -> bool:
    """Write ``data`` to ``path`` (in a private folder, made if missing) through a temporary file renamed."""
    folder = path.parent
    tmp = None
    try:
        folder.mkdir(parents=True, exist_ok=True, mode=0o700)
        if folder.stat().st_uid == os.getuid():
            os.chmod(folder, 0o700)
        fd, tmp = tempfile.mkstemp(dir=folder, prefix=".tmp-", suffix=path.suffix)
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        os.replace(tmp, path)
        tmp = None
        return True
    except OSError:
        return False
    finally:
        if tmp is not None:
            try:
                os.unlink(tmp)
            except OSError:
                pass
