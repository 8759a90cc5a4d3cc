"""Effort limits: one bound per effort input.

A request's effort limit bounds every effort input of the model (:attr:`Model.effort_inputs`),
``|u_e| <= gamma_e``. It is one number when every input has the same bound (always for a model with one
effort input: the paper's ``gamma``), else a tuple with one bound per effort input, in the model's order
(e.g. ``(3.0, 2.0)`` for an XY crane with ``|Fx| <= 3 N`` and ``|Fy| <= 2 N``). ros2_control's
``max_effort`` of each actuated joint gives that joint's input its own bound
(:mod:`robust_planner.methods.limits`); a request-wide limit (``--effort-limit``) tightens each.

:func:`normalised` is the one place a value becomes an effort limit: a tuple of equal bounds becomes a
number, so a request with equal bounds is planned, cached and written exactly as one with a number.

Every method reads the bounds as a vector (:func:`bounds`, shape ``(n_e,)``). Where a method takes one
scale (the linear least-peak program, a trust region, a continuation in the limit), the bounds are
``reference * shares`` with ``reference`` the largest bound and ``shares`` in (0, 1]: the least-peak
program then finds the smallest ``s`` with ``|u_e| <= s * share_e``, feasible when ``s <= reference``.
"""
from __future__ import annotations

import math
from typing import Any, Iterable, Sequence, Union

import numpy as np

from ..errors import PlanInputError
from ..models.base import Model

__all__ = ["EffortLimit", "normalised", "collapse", "bounds", "reference", "tightest", "shares", "tighter", "text", "controls", "scaled"]

EffortLimit = Union[float, tuple[float, ...], None]
"""None (no limit), one bound (every effort input), or one bound per effort input (effort units)."""


def normalised(model: Model, value: Any, what: str = "effort limit") -> EffortLimit:
    """``value`` as an effort limit of ``model``: None, a float, or a tuple of ``n_e`` floats (unequal).

    Raises :class:`PlanInputError` for a bound that is not a finite number > 0, or a sequence whose length
    is not the number of effort inputs.
    """
    if value is None:
        return None
    names = model.effort_inputs
    if isinstance(value, (str, bytes)) or not isinstance(value, (Sequence, np.ndarray)) or np.ndim(value) == 0:
        return _one(value, what)
    seq = list(np.asarray(value, dtype=object).ravel()) if isinstance(value, np.ndarray) else list(value)
    if len(seq) != len(names):
        raise PlanInputError(f"{what}: expected one bound or {len(names)} (one per effort input "
                             f"{', '.join(names)}), got {len(seq)}")
    return collapse([_one(v, f"{what} of {name}") for v, name in zip(seq, names)])


def collapse(values: Iterable[float]) -> float | tuple[float, ...]:
    """Checked bounds, one per effort input, as an effort limit: one float when they are equal."""
    out = tuple(float(v) for v in values)
    return out[0] if len(set(out)) == 1 else out


def _one(value: Any, what: str) -> float:
    try:
        number = math.nan if isinstance(value, (str, bytes, bool)) else float(value)
    except (TypeError, ValueError):
        number = math.nan
    if not (math.isfinite(number) and number > 0):
        raise PlanInputError(f"{what} must be a finite number > 0 or none, got {value!r}")
    return number


def bounds(model: Model, limit: EffortLimit) -> np.ndarray:
    """The bound of each effort input, shape ``(n_e,)`` (inf without a limit)."""
    n = len(model.effort_inputs)
    if limit is None:
        return np.full(n, math.inf)
    if isinstance(limit, tuple):
        return np.array(limit, dtype=float)
    return np.full(n, float(limit))


def reference(limit: EffortLimit) -> float:
    """The largest bound (inf without a limit): the one scale of :func:`shares`."""
    if limit is None:
        return math.inf
    return float(max(limit)) if isinstance(limit, tuple) else float(limit)


def tightest(limit: EffortLimit) -> float:
    """The smallest bound (inf without a limit): where one number must stand for all, e.g. an equal-peak basis."""
    if limit is None:
        return math.inf
    return float(min(limit)) if isinstance(limit, tuple) else float(limit)


def shares(model: Model, limit: EffortLimit) -> np.ndarray:
    """Each input's bound over :func:`reference`, shape ``(n_e,)``, in (0, 1] (ones without a limit)."""
    if limit is None:
        return np.ones(len(model.effort_inputs))
    return bounds(model, limit) / reference(limit)


def scaled(model: Model, limit: EffortLimit, gamma: float) -> EffortLimit:
    """The limit with its :func:`reference` moved to ``gamma`` (the shares kept); None stays None."""
    if limit is None:
        return None
    return normalised(model, tuple(gamma * shares(model, limit)))


def tighter(model: Model, a: EffortLimit, b: EffortLimit) -> EffortLimit:
    """The tighter bound of each input of two limits (None: no bound from that one)."""
    if a is None or b is None:
        return b if a is None else a
    return normalised(model, tuple(np.minimum(bounds(model, a), bounds(model, b))))


def text(model: Model, limit: EffortLimit) -> str:
    """``"2.5"``, or ``"Fx 3, Fy 2"`` for unequal bounds, or ``"none"``: the limit in messages."""
    if limit is None:
        return "none"
    if not isinstance(limit, tuple):
        return f"{limit:g}"
    return ", ".join(f"{name} {b:g}" for name, b in zip(model.effort_inputs, limit))


def controls(model: Model, limit: EffortLimit, nu: float) -> np.ndarray:
    """The canonical system's runtime constants ``c = [gamma_1 .. gamma_ne, nu]``
    (:func:`robust_planner.dynamics.pmp.gamma_symbols`; ones in place of the bounds without a limit)."""
    gam = np.ones(len(model.effort_inputs)) if limit is None else bounds(model, limit)
    return np.concatenate([gam, [float(nu)]])
