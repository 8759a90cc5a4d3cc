"""``robust-planner library SPEC.yaml --out DIR``: every move of a cell, planned in parallel, resumable."""
from __future__ import annotations

import argparse
import os
import sys
from typing import Any

from ..errors import PlanInputError

__all__ = ["add_parser", "run"]

MAX_WORKERS = 1024


def add_parser(sub: Any) -> None:
    from .common import add_budget_options

    p = sub.add_parser("library", help="plan a motion library (stations x variants x limits) into a folder")
    add_budget_options(p)
    p.add_argument("spec", help="SPEC.yaml: config, stations, moves, variants, limits, request "
                                "(msg_docs/library.md)")
    p.add_argument("--out", required=True, help="the library folder (created; a second run plans only what "
                                                "is not there yet)")
    p.add_argument("--workers", type=int, help="local worker processes (default: the machine's cores)")
    p.add_argument("--address", help="run the entries as tasks on this Ray cluster (HOST:PORT, as `ray start "
                                     "--head` prints it, or auto) instead of the local pool")
    p.add_argument("--dry-run", action="store_true", help="check SPEC and list what would be planned; plan nothing")


def _bar(p: Any) -> None:
    left = "" if p.eta is None else f", {int(p.eta) // 60}:{int(p.eta) % 60:02d} left"
    line = f"library: {p.done}/{p.total} done, {p.failed} failed{left}"
    if sys.stderr.isatty():
        print("\r" + line.ljust(60), end="" if p.done < p.total else "\n", file=sys.stderr, flush=True)
    else:
        print(line, file=sys.stderr, flush=True)


def run(args: argparse.Namespace) -> int:
    from ..library.entry import entry_key
    from ..library.run import run_library
    from ..library.spec import load_spec
    from ..library.store import LibraryStore

    if args.workers is not None and not 1 <= args.workers <= MAX_WORKERS:
        raise PlanInputError(f"--workers must be in [1, {MAX_WORKERS}], got {args.workers}")
    if args.address is not None and args.workers is not None:
        raise PlanInputError("--workers and --address exclude each other: a Ray cluster has its own workers")
    if args.address is not None and not args.address.strip():
        raise PlanInputError("--address must be HOST:PORT or auto, got an empty string")
    spec = load_spec(args.spec)
    store = LibraryStore(args.out)
    store.check()
    if args.dry_run:
        done = store.results()
        keys = [entry_key(e.config) for e in spec.entries]
        todo = sum(1 for k in set(keys) if k not in done)
        print(f"{len(spec.entries)} entries ({len(set(keys))} distinct), {len(set(keys)) - todo} done, {todo} to plan")
        return 0
    result = run_library(spec, args.out, args.workers, args.address, _bar)
    print(f"library {os.fspath(args.out)}: {result.total} entries, {result.planned} planned now, {result.reused} "
          f"already there, {result.failed} failed ({result.where}, {result.seconds:.1f} s)")
    for m in result.messages[:20]:
        print(f"  failed: {m}", file=sys.stderr)
    return 0 if result.success else 1
