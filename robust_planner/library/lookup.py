"""Answer a planning request from a library folder (what the planner node's ``library`` parameter names).

A request matches an entry when everything that decides the plan but the start and the goal is the same
(the model with its source file's SHA-256, the model parameters, robustness, duration or auto, effort and
joint limits, smoothing: :func:`~.entry.signature`, compared exactly) and its start **state** and goal
positions are the entry's to within ``tolerance`` (joint units, rad or m; and joint units/s for the start's
velocities, so a plant that is not at rest is never answered from the library). The answer is the entry's
plan itself (it starts from the station, within ``tolerance`` of the request's start).

Loading reads index.json and every planned entry's PLAN.json once; a lookup is then a dictionary access and
a comparison of two short vectors per candidate (the entries that share the signature).
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from ..errors import ConfigError, PlanFileError
from ..files.config import PlannerConfig
from ..files.planio import profile_from_dict
from ..util.inputs import read_text
from .entry import FORMAT, signature

__all__ = ["Library", "LibraryHit", "DEFAULT_TOLERANCE"]

DEFAULT_TOLERANCE = 1e-3
"""(joint units, and joint units/s) How far a request's start and goal may be from an entry's."""


@dataclass(frozen=True)
class LibraryHit:
    """An entry that answers a request: its name, key, PLAN.json content and profile."""

    name: str
    key: str
    summary: str
    """The plan's one-line summary, as it was planned."""
    plan: dict[str, Any]
    profile: Any


class Library:
    """A library folder's planned entries, by signature (:meth:`load`)."""

    def __init__(self, root: Path, by_signature: dict[str, list[LibraryHit]], count: int) -> None:
        self.root = root
        self.count = count
        self._by_signature = by_signature

    @classmethod
    def load(cls, root: str | Path, model_file: str | None = None) -> "Library":
        """Read ``root``'s index and plans; :class:`ConfigError` (one line, the path) when it is no library."""
        root = Path(root)
        path = root / "index.json"
        try:
            index = json.loads(read_text(path, "library index", ConfigError))
        except ValueError as exc:
            raise ConfigError(f"{path}: not JSON ({exc})") from None
        if not isinstance(index, dict) or index.get("format") != FORMAT or not isinstance(index.get("entries"), list):
            raise ConfigError(f"{path}: not a robust_planner library index (format {FORMAT!r})")
        by_signature: dict[str, list[LibraryHit]] = {}
        count = 0
        for row in index["entries"]:
            if not (isinstance(row, dict) and row.get("success") and row.get("plan") and row.get("signature")):
                continue
            where = root / str(row["plan"])
            try:
                plan = json.loads(read_text(where, "library plan", ConfigError))
                profile = profile_from_dict(plan, str(where), model_file)
            except (ValueError, PlanFileError) as exc:
                raise ConfigError(f"{where}: {exc}") from None
            by_signature.setdefault(str(row["signature"]), []).append(
                LibraryHit(str(row.get("name", row["key"])), str(row["key"]), str(row.get("message", "")), plan, profile))
            count += 1
        return cls(root, by_signature, count)

    def match(self, cfg: PlannerConfig, start: Sequence[float] | None, tolerance: float) -> LibraryHit | None:
        """The entry answering ``cfg`` from ``start`` (a state, shape (n,); None: ``cfg``'s start positions
        at rest), or None: plan online."""
        candidates = self._by_signature.get(signature(cfg))
        if not candidates:
            return None
        x0 = np.asarray(cfg.start_state if start is None else start, dtype=float)
        goal = np.asarray(cfg.goal_state, dtype=float)
        for hit in candidates:
            if np.all(np.abs(x0 - hit.profile.start) <= tolerance) and np.all(np.abs(goal - hit.profile.goal) <= tolerance):
                return hit
        return None
