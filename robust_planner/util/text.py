"""Bounded text for error messages."""
from __future__ import annotations

import reprlib
from typing import Any

__all__ = ["short", "MAX_MESSAGE"]

MAX_MESSAGE = 400
"""Longest error line the command line prints (characters)."""


def short(value: Any) -> str:
    """A bounded repr: a YAML alias bomb or a huge array is never printed (or even built) whole."""
    r = reprlib.Repr()
    r.maxlevel, r.maxlist, r.maxtuple, r.maxdict, r.maxstring, r.maxother = 3, 6, 6, 6, 60, 60
    return r.repr(value)
