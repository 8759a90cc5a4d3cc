"""The duration search, one implementation: the shortest duration at which a monotone test passes.

Every duration search of the project asks the same question of a test ``probe(T) -> (passed, value)``
that fails below some unknown ``T*`` and passes above it (the peak effort of a minimum-effort plan
falls with its duration; its worst-case residual does too): find ``T*`` to a resolution.

:func:`shortest` brackets ``T*`` and bisects:

1. from ``hi``, grow geometrically (``hi *= grow``, at most ``t_max``, which is always tried) until
   the test passes; the last failing duration is the lower end;
2. when no failing duration is known yet (``lo is None``), halve down from the first pass until
   the test fails (or the duration falls below the resolution);
3. bisect between the failing and the passing end to ``resolution``.

The probe keeps what it wants between calls (a warm start from the last passing plan).
:func:`step_up` then solves the answer again at full accuracy, stepping up by the resolution when a
loose search probe passed where the accurate solve does not.

Used by :func:`robust_planner.methods.duration.shortest_duration` (effort limit), :mod:`robust_planner.methods.spec`
(worst-case spec) and :mod:`robust_planner.analysis.compare` (shapers' effort limit).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable, Generic, TypeVar

from ..util.budget import tick, ticking

__all__ = ["Found", "Bracket", "shortest", "step_up", "log_crossing"]

V = TypeVar("V")


@dataclass
class Found(Generic[V]):
    """Outcome of :func:`shortest`.

    Attributes
    ----------
    duration : float or None
        (s) The shortest passing duration found (None: none passed up to ``t_max``).
    value : V or None
        The probe's value there.
    failed_at : float or None
        (s) The longest failing duration tried (the lower end of the final bracket).
    probes : int
        Calls of the probe.
    """

    duration: float | None
    value: V | None
    failed_at: float | None
    probes: int


@ticking("duration search")
@dataclass(frozen=True)
class Bracket:
    """How :func:`shortest` brackets and narrows.

    Attributes
    ----------
    resolution : float
        (s) Width of the final bracket.
    t_max : float
        (s) Longest duration tried.
    grow : float
        Factor of the geometric growth (> 1).
    snap : callable
        Rounds each duration tried (e.g. to whole microseconds).
    split : callable, optional
        ``split(lo, lo_value, hi, hi_value) -> T`` picks the next duration inside the bracket from
        the probes' values at its ends (e.g. by interpolation); kept at least ``resolution / 2`` inside
        each end. Default: the midpoint (bisection).
    """

    resolution: float
    t_max: float
    grow: float = 1.5
    snap: Callable[[float], float] = float
    split: Callable[[float, Any, float, Any], float] | None = None


def shortest(probe: Callable[[float], tuple[bool, V]], hi: float, how: Bracket, lo: float | None = None,
             lo_value: V | None = None) -> Found[V]:
    """The shortest duration at which ``probe`` passes, to ``how.resolution`` s (see the module doc).

    Parameters
    ----------
    probe : callable
        ``probe(T) -> (passed, value)``; monotone in T.
    hi : float
        (s) First duration tried.
    how : Bracket
    lo : float, optional
        (s) A duration known to fail; None: found by halving below the first pass.
    lo_value : V, optional
        The probe's value at ``lo`` when the caller tried it (for ``how.split``).
    """
    probes = 0

    def test(T: float) -> tuple[bool, V]:
        nonlocal probes
        probes += 1
        tick("duration search", f"tf = {T:.4g} s")
        return probe(T)

    snap, resolution = how.snap, how.resolution
    hi = snap(min(hi, how.t_max))
    passed, value = test(hi)
    while not passed:
        if hi >= how.t_max:
            return Found(None, None, hi, probes)
        lo, lo_value, hi = hi, value, snap(min(hi * how.grow, how.t_max))
        passed, value = test(hi)
    best = value
    if lo is None:
        lo = snap(hi / 2)
        while True:
            passed, value = test(lo)
            if not passed:
                lo_value = value
                break
            best, hi = value, lo
            lo = snap(lo / 2)
            if lo < resolution:
                return Found(hi, best, None, probes)
    while hi - lo > resolution:
        mid = 0.5 * (lo + hi)
        if how.split is not None:
            margin = min(0.5 * resolution, 0.25 * (hi - lo))
            mid = min(max(how.split(lo, lo_value, hi, best), lo + margin), hi - margin)
        mid = snap(mid)
        if not lo < mid < hi:  # the snapping leaves nothing between the ends
            break
        passed, value = test(mid)
        if passed:
            best, hi = value, mid
        else:
            lo, lo_value = mid, value
    return Found(hi, best, lo, probes)


def step_up(attempt: Callable[[float], tuple[bool, V]], duration: float, step: float,
            tries: int = 20) -> tuple[float, V, bool]:
    """``attempt(T)`` at ``duration``, then ``duration + step``, ... until it passes (``tries`` at most).

    Returns ``(T, value, passed)`` of the last attempt.
    """
    T = duration
    passed, value = attempt(T)
    for _ in range(tries - 1):
        if passed:
            break
        T = round(T + step, 9)
        passed, value = attempt(T)
    return T, value, passed


def log_crossing(lo: float, lo_value: float | None, hi: float, hi_value: float, level: float,
                 log_time: bool = False) -> float:
    """A ``split`` for :func:`shortest`: where ``log(value / level)``, interpolated linearly between the
    bracket's ends, crosses zero (in ``T``, or in ``log T`` with ``log_time``).

    The value falls through ``level`` across the bracket (``lo_value > level >= hi_value > 0``);
    otherwise the midpoint.
    """
    if lo_value is None or not (math.isfinite(lo_value) and lo_value > level >= hi_value > 0):
        return 0.5 * (lo + hi)
    f_lo, f_hi = math.log(lo_value / level), math.log(hi_value / level)
    if log_time:
        return math.exp(math.log(lo) + f_lo / (f_lo - f_hi) * (math.log(hi) - math.log(lo)))
    return lo + (hi - lo) * f_lo / (f_lo - f_hi)
