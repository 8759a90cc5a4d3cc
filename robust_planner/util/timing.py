"""Where a request's time goes: named phases recorded while a plan is made.

A caller opens a record (:func:`record`) around the work; code deep inside marks its phases with
:func:`phase` (a no-op when no record is open, so the numerical code does not know who asks). Phases of
the same name add up; a phase inside another is counted in the inner one only, so the phases never
overlap and their sum is at most the wall time of the record. :func:`split` turns a record into the
split a user reads: the phases measured, and the rest of the wall time as ``solve``.

Names used by the planner: ``derivation`` (symbolic work: augmenting the model, Pontryagin's system, its
Jacobians), ``compilation`` (generated source made into functions, the C kernels translated and built or
loaded), ``validation`` (the plan re-integrated on the nominal model, its cost and peak on a fine grid),
``sampling`` (the plan sampled for a trajectory), ``publication`` (the node's messages built and sent).
Times in seconds, from :func:`time.perf_counter`; one record per thread (a :class:`contextvars.ContextVar`).
"""
from __future__ import annotations

import time
from contextlib import contextmanager
from contextvars import ContextVar
from typing import Iterator

__all__ = ["record", "phase", "split", "PHASES"]

PHASES = ("derivation", "compilation", "solve", "validation")
"""The phases of a plan's time split, in order (``solve`` is what the others leave)."""

_current: ContextVar[dict[str, float] | None] = ContextVar("robust_planner_timing", default=None)
_inner: ContextVar[str | None] = ContextVar("robust_planner_timing_phase", default=None)


@contextmanager
def record() -> Iterator[dict[str, float]]:
    """Open a record: yields the dict (phase -> seconds) the phases inside fill in."""
    times: dict[str, float] = {}
    token = _current.set(times)
    try:
        yield times
    finally:
        _current.reset(token)


@contextmanager
def phase(name: str) -> Iterator[None]:
    """Count the time inside as ``name`` in the open record (nothing when none is open). A phase nested in
    another is taken out of the outer one."""
    times = _current.get()
    if times is None:
        yield
        return
    outer = _inner.get()
    token = _inner.set(name)
    t0 = time.perf_counter()
    try:
        yield
    finally:
        elapsed = time.perf_counter() - t0
        _inner.reset(token)
        times[name] = times.get(name, 0.0) + elapsed
        if outer is not None:
            times[outer] = times.get(outer, 0.0) - elapsed


def split(times: dict[str, float], total: float) -> dict[str, float]:
    """The time split of a plan that took ``total`` s: :data:`PHASES` in order (``solve`` = ``total`` less
    the others, never below 0), then any other phase recorded; each in seconds, summing to ``total``."""
    measured = {name: max(float(v), 0.0) for name, v in times.items()}
    out = {name: measured.pop(name, 0.0) for name in PHASES if name != "solve"}
    out["solve"] = max(total - sum(out.values()) - sum(measured.values()), 0.0)
    ordered = {name: out[name] for name in PHASES}
    ordered.update(measured)
    return ordered
