"""Exception hierarchy of robust_planner.

Every error the package raises on purpose derives from :class:`PlannerError`,
and also from the built-in exception that best describes it, so callers can
catch either (the pattern of python-control's ``ControlArgument(TypeError)``).
"""
from __future__ import annotations

__all__ = [
    "PlannerError",
    "ModelError",
    "ConfigError",
    "PlanInputError",
    "InfeasibleError",
    "PlanFileError",
    "BagError",
]


class PlannerError(Exception):
    """Base class of every error raised on purpose by robust_planner."""


class ModelError(PlannerError, ValueError):
    """A plant model is unknown, malformed, or unsuitable for the method."""


class ConfigError(PlannerError, ValueError):
    """A configuration file or option is missing, malformed or out of range.

    The message names the file (when there is one) and the offending key.
    """


class PlanInputError(PlannerError, ValueError):
    """A planning request is invalid: bad shape, non-finite value, tf <= 0 ..."""


class InfeasibleError(PlannerError, RuntimeError):
    """No plan satisfies the request (for example the effort limit is too small)."""


class PlanFileError(PlannerError, OSError):
    """A plan or evaluation file cannot be read or written; names the path."""


class BagError(PlannerError, OSError):
    """A bag cannot be read, written or recovered (the message names the path)."""
