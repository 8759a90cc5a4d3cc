"""The robustness comparison: nominal plan, robust plans and input shapers over a parameter range.

Modules: :mod:`robust_planner.dynamics.modal` (the linearised plant's modes), :mod:`.shapers` (ZV, ZVD, MZV, the EI family, SI), :mod:`.commands` (what is compared, at equal duration or equal
peak), :mod:`.findings` (metrics and findings), :mod:`.tables` (markdown). :func:`run_comparison` runs it all.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from ...errors import PlanInputError
from ...methods.evaluation import MODES
from ...methods.limits import NO_LIMITS, JointLimits
from ...models.base import Model
from ...dynamics.sensitivity import parse_terms
from .commands import BASES, Command, _Plans, _sets, build_commands, effort_trace
from .findings import INSENSITIVE, CommandMetrics, Comparison, compare_commands, statements
from ...dynamics.modal import Mode, mode_samples, modes
from ...methods.shapers import (SHAPERS, band, convolve, natural_frequency, residual_vibration, retarget,
    rigid_profile, shaped_profile, shaper, si_shaper)
from .tables import to_markdown

__all__ = ["SHAPERS", "BASES", "Mode", "modes", "mode_samples", "convolve", "shaper", "si_shaper", "band", "residual_vibration", "natural_frequency", "shaped_profile", "retarget", "Command",
           "CommandMetrics", "Comparison", "build_commands", "compare_commands", "run_comparison", "CompareRequest",
           "statements", "effort_trace", "rigid_profile", "to_markdown", "INSENSITIVE"]


@dataclass(frozen=True)
class CompareRequest:
    """What :func:`run_comparison` compares.

    Attributes
    ----------
    model : Model
    start, goal : array_like, shape (n,)
        Rest states.
    params : dict of str to float
        Nominal (planning) parameter values.
    param : str
        Parameter swept on the plant.
    values : ndarray, shape (N,)
    modes : sequence of {"torque", "position"}
    robust : sequence of str, or of tuples of str
        Robustness terms of the robust plan (e.g. ``("k",)``), or of several
        robust plans (e.g. ``[("k",), ("k^2",), ("k@0.7", "k@1.3")]``).
    duration : float or None
        Common duration (s) of the equal-duration comparison; None skips it.
    effort_limit : float or None
        Effort limit of the plans, and the common peak of the equal-peak
        comparison; None skips that comparison.
    settle : float
        (s) Settle window after each command's end.
    limits : JointLimits
        The drive's joint limits (a config's ``joint_limits``): the plans meet them, a command that breaks one
        is reported as such (:func:`.commands.broken_limits`).
    """

    model: Model
    start: Sequence[float]
    goal: Sequence[float]
    params: dict[str, float]
    param: str
    values: np.ndarray
    modes: Sequence[str]
    robust: Sequence[str] | Sequence[tuple[str, ...]]
    duration: float | None
    effort_limit: float | None
    settle: float = 10.0
    limits: JointLimits = NO_LIMITS


def run_comparison(request: CompareRequest) -> list[Comparison]:
    """Every command in every mode, at equal ``duration`` and (with ``effort_limit``) at equal peak effort."""
    model, params, param, modes, robust = request.model, request.params, request.param, request.modes, request.robust
    duration, effort_limit = request.duration, request.effort_limit
    values = _checked(request)
    start_a, goal_a = np.asarray(request.start, dtype=float), np.asarray(request.goal, dtype=float)
    plans = _Plans(model, start_a, goal_a, params, request.limits)
    out = []
    for basis, dur in (("equal duration", duration), ("equal peak", None)):
        if (basis == "equal duration" and duration is None) or (basis == "equal peak" and effort_limit is None):
            continue
        for mode in modes:
            cmds = build_commands(plans, robust, mode, dur, effort_limit,
                                  (param, float(np.min(values)), float(np.max(values))))
            metrics = compare_commands(cmds, param, values, request.settle)
            target = float(dur) if dur is not None else float(effort_limit or 0.0)
            out.append(Comparison(model.name, param, params[param], mode, basis, target, metrics, cmds,
                                  _mode_texts(model, goal_a, params, mode)))
    return out


def _checked(request: CompareRequest) -> np.ndarray:
    """The swept values, after the request's checks (:class:`PlanInputError` saying what came)."""
    model, param, robust = request.model, request.param, request.robust
    model.param(param)
    if not robust:
        raise PlanInputError("compare needs at least one robust parameter")
    for terms in _sets(robust):
        parse_terms(model, terms)
    for mode in request.modes:
        if mode not in MODES:
            raise PlanInputError(f"mode must be one of {', '.join(MODES)}, got {mode!r}")
    values = np.asarray(request.values, dtype=float)
    if values.ndim != 1 or values.size < 2 or not np.isfinite(values).all():
        raise PlanInputError(f"parameter values must be >= 2 finite numbers, got {values!r}")
    for v in values:
        model.check_parameter(param, float(v), f"swept value of {param}")
    if request.duration is None and request.effort_limit is None:
        raise PlanInputError("compare needs a duration (equal duration) or an effort limit (equal peak), got neither")
    return values


def _mode_texts(model: Model, goal: np.ndarray, params: dict[str, float], mode: str) -> list[str]:
    """The oscillatory modes of the nominal plant in ``mode`` (none: an empty list)."""
    try:
        return [m.text() for m in modes(model, goal, params, mode)]
    except PlanInputError:
        return []
