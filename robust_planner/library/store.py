"""A library folder: per-entry files written all or nothing, and an index always consistent with them.

Layout of ``DIR``::

    index.json                 one row per entry of the SPEC that is done (planned or failed)
    summary.md                 the same as a table a person reads
    entries/<key>.plan.json    PLAN.json of a planned entry (``robust-planner evaluate`` reads it)
    entries/<key>.csv          its CSV table (msg_docs/plan_files.md, CSV profile)
    entries/<key>.json         the entry's result: written last, so its presence means the entry is done

An entry's files are committed together (:class:`~robust_planner.util.outputs.Outputs`), its result file
last; index.json and summary.md are then rewritten (each atomically) from the result files. A run killed at
any moment leaves every finished entry whole and the index listing only finished entries; the next run
reads the result files, so nothing finished is planned again and nothing is lost.
"""
from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any, Iterable

from ..errors import PlanFileError
from ..util.outputs import Outputs, clean_json
from .entry import FIGURES, FORMAT

__all__ = ["LibraryStore"]


class LibraryStore:
    """The folder ``root`` of a library (created on the first commit)."""

    def __init__(self, root: str | Path) -> None:
        self.root = Path(root)
        self.entries = self.root / "entries"

    def check(self) -> None:
        """Refuse, before any work, a folder that cannot hold the library (PlanFileError, one line)."""
        for p in (self.root, self.entries):
            if p.exists() and not p.is_dir():
                raise PlanFileError(f"{p}: exists and is not a folder")
        here = self.root if self.root.exists() else (self.root.parent if str(self.root.parent) else Path("."))
        if not here.is_dir():
            raise PlanFileError(f"{self.root}: folder {here} does not exist")
        if not os.access(here, os.W_OK | os.X_OK):
            raise PlanFileError(f"{self.root}: cannot write in {here} (permission denied)")

    def results(self) -> dict[str, dict[str, Any]]:
        """Every finished entry's result by key (a result file that cannot be read counts as not done)."""
        out = {}
        for path in sorted(self.entries.glob("*.json")) if self.entries.is_dir() else []:
            if path.name.endswith(".plan.json"):
                continue
            try:
                row = json.loads(path.read_text(encoding="utf-8"))
            except (OSError, ValueError):
                continue
            if isinstance(row, dict) and row.get("format") == FORMAT and row.get("key") == path.stem \
                    and all((self.root / row[f]).is_file() for f in ("plan", "csv") if row.get(f)):
                out[path.stem] = row
        return out

    def commit(self, result: dict[str, Any], run: dict[str, Any]) -> dict[str, Any]:
        """Write one worker result (:func:`~robust_planner.library.entry.plan_entry`): its files, then its
        result file; the result row."""
        key = result["key"]
        row: dict[str, Any] = {"format": FORMAT, "key": key, "success": bool(result["success"]),
                               "status": int(result["status"]), "message": str(result["message"])[:2000],
                               **{f: clean_json(result.get(f)) for f in FIGURES}, "plan": None, "csv": None,
                               "run": {**run, "seconds": round(float(result.get("seconds", math.nan)), 6)}}
        self.root.mkdir(exist_ok=True)
        self.entries.mkdir(exist_ok=True)
        out = Outputs()
        if result.get("plan") is not None and result["success"]:
            row["plan"] = f"entries/{key}.plan.json"
            out.json(self.root / row["plan"], result["plan"])
        if result.get("csv"):
            row["csv"] = f"entries/{key}.csv"
            out.text(self.root / row["csv"], result["csv"])
        out.json(self.entries / f"{key}.json", row)  # last: its presence marks the entry done
        out.commit()
        return row

    def write_index(self, rows: Iterable[dict[str, Any]], spec: str, pending: int) -> None:
        """index.json and summary.md from the spec's rows (``rows``: one per finished entry, spec order)."""
        rows = [{k: v for k, v in r.items() if k not in ("format", "run")} for r in rows]
        counts = {"planned": sum(r["success"] for r in rows), "failed": sum(not r["success"] for r in rows),
                  "pending": pending}
        self.root.mkdir(exist_ok=True)
        out = Outputs()
        out.json(self.root / "index.json", {"format": FORMAT, "spec": spec, "counts": counts, "entries": rows})
        out.text(self.root / "summary.md", summary_text(rows, spec, counts))
        out.commit()


def _fmt(v: Any, spec: str = ".4g") -> str:
    return "–" if v is None else format(v, spec)


def summary_text(rows: list[dict[str, Any]], spec: str, counts: dict[str, int]) -> str:
    """summary.md: one line per entry (name, status, tf, peak effort, worst residual energy, cost)."""
    lines = [f"# Motion library of {spec}", "",
             f"{counts['planned']} planned, {counts['failed']} failed, {counts['pending']} not yet planned.", "",
             "| entry | status | tf (s) | peak effort | worst residual energy (J) | cost | note |",
             "|---|---|---|---|---|---|---|"]
    for r in rows:
        note = "" if r["success"] else r["message"].replace("|", "/").splitlines()[0][:160] if r["message"] else ""
        lines.append(f"| {r['name']} | {'planned' if r['success'] else 'failed'} | {_fmt(r['tf'], '.4f')} | "
                     f"{_fmt(r['peak_effort'])} | {_fmt(r['worst_energy'], '.3e')} | {_fmt(r['cost'])} | {note} |")
    return "\n".join(lines) + "\n"
