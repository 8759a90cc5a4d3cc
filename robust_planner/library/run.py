"""Plan a library's entries: in a local process pool by default, or as tasks on an existing Ray cluster.

:func:`run_library` plans what is not done yet (content-addressed: :func:`~.entry.entry_key`), commits each
result as it arrives (:class:`~.store.LibraryStore`) and keeps the index consistent after every entry. The
local default needs nothing started: ``concurrent.futures.ProcessPoolExecutor`` with ``workers`` processes
(forked from the command, so they start with its imports and derivations). With ``address`` (``HOST:PORT`` as ``ray start --head`` prints it, or
``auto``) the same task function runs as Ray remote tasks (``ray.remote``, ``ray.wait``), one CPU each: no
scheduler of our own. Either way a task is plain data, its model file included, and is planned cold, so the
rows are the same, bit for bit, wherever they ran.
"""
from __future__ import annotations

import logging
import multiprocessing
import os
import time
import uuid
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterator

from ..errors import PlannerError
from .entry import entry_key, plan_entry, signature, task_of
from .spec import LibraryEntry, LibrarySpec
from .store import LibraryStore

__all__ = ["LibraryRun", "Progress", "run_library", "index_row"]


@dataclass
class Progress:
    """Where a run stands: entries done (this run and before), of the total; failures; seconds left."""

    done: int
    total: int
    failed: int
    planned_now: int
    eta: float | None


@dataclass
class LibraryRun:
    """A run's outcome: ``success`` when every entry of the SPEC is planned."""

    success: bool
    planned: int
    """Entries planned by this run."""
    reused: int
    """Entries found done (planned or failed before) and not planned again."""
    failed: int
    """Entries of the SPEC that failed (this run or before)."""
    total: int
    seconds: float
    where: str
    messages: list[str] = field(default_factory=list)


def index_row(entry: LibraryEntry, result: dict[str, Any], sig: str | None = None) -> dict[str, Any]:
    """An index row: the entry's names and request, its signature (``sig``, else computed), then its result
    (:meth:`LibraryStore.commit`)."""
    cfg = entry.config
    request = {"start_positions": list(cfg.start_positions), "goal_positions": list(cfg.goal_positions),
               "model_parameters": dict(cfg.parameters), "duration": "auto" if cfg.duration is None else cfg.duration,
               "robust_parameters": ",".join(cfg.robust_terms), "effort_limit": cfg.effort_limit or 0.0}
    return {"name": entry.name, "start": entry.start, "goal": entry.goal, "variant": entry.variant,
            "limits": entry.limits, "request": request, "signature": sig or signature(cfg), **result}


def _failed(task: dict[str, Any], message: str) -> dict[str, Any]:
    """The result of a task whose worker died (the pool's process, Ray's task)."""
    return {"key": task["key"], "success": False, "status": 1, "seconds": 0.0, "message": message}


def _pool(tasks: list[dict[str, Any]], workers: int) -> Iterator[dict[str, Any]]:
    """Results of ``tasks`` as they finish, from ``workers`` forked processes (each starts with what this
    process has loaded and derived: the model, its compiled code; no thread runs here at the fork)."""
    ctx = multiprocessing.get_context("fork")
    with ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
        pending = {pool.submit(plan_entry, t): t for t in tasks}
        while pending:
            done, _ = wait(pending, return_when=FIRST_COMPLETED)
            for fut in done:
                task = pending.pop(fut)
                try:
                    yield fut.result()
                except Exception as exc:  # noqa: BLE001 - a worker process died (OOM killer, a signal)
                    yield _failed(task, f"worker failed: {type(exc).__name__}: {exc}")


def _ray(tasks: list[dict[str, Any]], address: str) -> Iterator[dict[str, Any]]:
    """Results of ``tasks`` as they finish, as tasks of the Ray cluster at ``address``."""
    try:
        import ray
    except ImportError:
        raise PlannerError("--address needs Ray: pip install 'ray==2.61.0'") from None
    try:
        ray.init(address=address, log_to_driver=False, logging_level=logging.ERROR, configure_logging=False)
    except Exception as exc:  # noqa: BLE001 - Ray's own errors: no cluster there, a version mismatch
        raise PlannerError(f"cannot join the Ray cluster at {address}: {' '.join(str(exc).split())[:300]}") from None
    try:
        remote = ray.remote(num_cpus=1, max_retries=1)(plan_entry)
        pending = {remote.remote(t): t for t in tasks}
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            for ref in ready:
                task = pending.pop(ref)
                try:
                    yield ray.get(ref)
                except Exception as exc:  # noqa: BLE001 - the task's worker died
                    yield _failed(task, f"Ray task failed: {' '.join(str(exc).split())[:300]}")
    finally:
        ray.shutdown()


def run_library(spec: LibrarySpec, out: str | Path, workers: int | None = None, address: str | None = None,
                progress: Callable[[Progress], None] | None = None) -> LibraryRun:
    """Plan every entry of ``spec`` not yet done in ``out``; the index is written after each one."""
    t0 = time.monotonic()
    store = LibraryStore(out)
    store.check()
    keys = [entry_key(e.config) for e in spec.entries]
    sigs = [signature(e.config) for e in spec.entries]
    distinct = set(keys)
    done = {k: r for k, r in store.results().items() if k in distinct}
    todo: dict[str, dict[str, Any]] = {}
    for e, k in zip(spec.entries, keys):
        if k not in done and k not in todo:
            todo[k] = task_of(e.config, k, e.name)
    reused = len(done)
    workers = workers or os.cpu_count() or 1
    where = f"Ray cluster {address}" if address else f"process pool of {workers}"
    run = {"id": uuid.uuid4().hex[:12], "where": "ray" if address else "pool"}

    def publish() -> None:
        rows = [index_row(e, done[k], sig) for e, k, sig in zip(spec.entries, keys, sigs) if k in done]
        store.write_index(rows, str(spec.path), sum(1 for k in keys if k not in done))

    publish()  # consistent from the start (a killed run's finished entries listed again)
    tasks = list(todo.values())
    results = (_ray(tasks, address) if address else _pool(tasks, workers)) if tasks else iter(())
    planned = 0
    for result in results:
        done[result["key"]] = store.commit(result, run)
        planned += 1
        publish()
        if progress is not None:
            elapsed = time.monotonic() - t0
            progress(Progress(len(done), len(distinct), sum(not r["success"] for r in done.values()), planned,
                              elapsed / planned * (len(tasks) - planned)))
    failed = sum(not r["success"] for r in done.values())
    messages = [f"{e.name}: {done[k]['message']}" for e, k in zip(spec.entries, keys) if k in done and not done[k]["success"]]
    return LibraryRun(failed == 0 and all(k in done for k in keys), planned, reused, failed, len(spec.entries),
                      time.monotonic() - t0, where, messages)
