"""Bounded text for error messages."""
from __future__ import annotations

import reprlib
from typing import Any

__all__ = ["short", "MAX_MESSAGE", "yaml_number", "yaml_fault"]

MAX_MESSAGE = 400
"""Longest error line the command line prints (characters)."""


def short(value: Any) -> str:
    """A bounded repr: a YAML alias bomb or a huge array is never printed (or even built) whole."""
    r = reprlib.Repr()
    r.maxlevel, r.maxlist, r.maxtuple, r.maxdict, r.maxstring, r.maxother = 3, 6, 6, 6, 60, 60
    return r.repr(value)


def yaml_number(value: Any) -> float | None:
    """``value`` as a float when it is a number as rcl reads a params file, else None.

    PyYAML follows YAML 1.1, where ``1e-3`` (no dot) is a string; rcl's parser reads it as a double, and so
    do the project's files: an int or float (not a bool), or a string Python's ``float`` parses. Finiteness
    is the caller's check.
    """
    if isinstance(value, bool):
        return None
    if isinstance(value, (int, float)):
        return float(value)
    if isinstance(value, str):
        try:
            return float(value)
        except ValueError:
            return None
    return None


def yaml_fault(exc: BaseException) -> str:
    """``malformed YAML at line L: problem`` for an error of ``yaml.safe_load`` (or the ValueError Python
    raises for an integer of thousands of digits, which has no line)."""
    mark = getattr(exc, "problem_mark", None)
    at = f" at line {mark.line + 1}" if mark else ""
    return f"malformed YAML{at}: {getattr(exc, 'problem', None) or exc}"
