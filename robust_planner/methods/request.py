"""A planning request: what to plan (:class:`PlanRequest`) and how accurately (:class:`PlanOptions`).

One frozen value carries a whole request to :func:`robust_planner.methods.planning.plan`, to each method and
to the planner node's solve process. :func:`check` validates it before any solving (scipy's way: the error
says what was expected and what came) and returns the :class:`CheckedRequest` the methods work on.

The problem planned is

.. math:: \\min_u \\tfrac12 \\int_0^{t_f} \\sum_i r_i u_i^2 \\,dt,\\quad x(0) = x_0,\\ x(t_f) = x_f,
          \\ S(0) = S(t_f) = 0,\\ |u_e| \\le \\gamma,\\ \\text{joint limits}

with the sensitivities ``S`` of the robustness terms, the effort limit ``gamma`` on every effort input
(``effort_limit``) and the joint limits of ``limits``.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any, Mapping, Sequence, Union

import numpy as np
import numpy.typing as npt

from ..dynamics.sensitivity import parse_terms
from ..errors import ModelError, PlanInputError
from ..models.base import Model
from .effort import EffortLimit, normalised

if TYPE_CHECKING:
    from .limits import JointLimits
    from .result import Plan

__all__ = ["PlanRequest", "PlanOptions", "CheckedRequest", "check", "AUTO", "MAX_DURATION", "DEFAULT_TOL",
           "DEFAULT_NU", "DEFAULT_GOAL_TOL", "DEFAULT_MAX_NODES", "SEARCH_TOL", "SEARCH_GOAL_TOL",
           "SEARCH_MAX_NODES"]

AUTO = "auto"
"""``duration`` of a request for the shortest move that meets the effort limit (and the joint limits)."""
MAX_DURATION = 1e4
"""(s) Longest move a plan may have."""
DEFAULT_TOL = 1e-5
"""solve_bvp tolerance on the relative collocation residual (see BENCHMARKS.md)."""
DEFAULT_NU = 1e-9
"""Smoothing of the effort saturation (paper: 1e-9)."""
DEFAULT_GOAL_TOL = 1e-6
"""Largest accepted end-state error of the re-simulated plan (state units)."""
DEFAULT_MAX_NODES = 20000
"""Largest collocation mesh."""
SEARCH_TOL, SEARCH_GOAL_TOL, SEARCH_MAX_NODES = 1e-4, 1e-4, 3000
"""Looser settings of the feasibility probes of a duration search."""


@dataclass(frozen=True)
class PlanOptions:
    """How a request is solved: accuracy, warm start and the duration search's settings.

    Attributes
    ----------
    nu : float
        Saturation smoothing (eq. 29), in (0, 1].
    tol : float
        solve_bvp tolerance (relative collocation residual).
    goal_tol : float
        Validation threshold on ``max |x(tf) - goal|`` of the re-simulated plan (state units).
    max_nodes : int
        Largest collocation mesh.
    guess : Plan or None
        A previous plan of the same problem class to start from (its solution rescaled to this duration).
    warm_start : bool
        Without ``guess``, start from the last plan of the same problem class in this process
        (:mod:`robust_planner.methods.warm`), falling back to the cold path when that fails.
    resolution : float
        (s) Resolution of a duration search (``duration`` :data:`AUTO`).
    t_max : float
        (s) Longest duration a duration search considers.
    """

    nu: float = DEFAULT_NU
    tol: float = DEFAULT_TOL
    goal_tol: float = DEFAULT_GOAL_TOL
    max_nodes: int = DEFAULT_MAX_NODES
    guess: "Plan | None" = None
    warm_start: bool = True
    resolution: float = 1e-3
    t_max: float = 60.0

    def loose(self) -> PlanOptions:
        """The options of a search's feasibility probe: looser tolerances and a smaller mesh."""
        return replace(self, tol=max(self.tol, SEARCH_TOL), goal_tol=SEARCH_GOAL_TOL,
                       max_nodes=min(self.max_nodes, SEARCH_MAX_NODES))


@dataclass(frozen=True)
class PlanRequest:
    """What to plan: a model, its start and goal, the duration, robustness, limits, and the options.

    Attributes
    ----------
    model : Model
    start, goal : array_like, shape (n,)
        Start and goal states (model units).
    duration : float or "auto"
        ``tf`` (s, > 0), or :data:`AUTO` for the shortest move meeting ``effort_limit`` (and ``limits``).
    robust : sequence of str
        Robustness terms (``k``, ``k^2``, ``k@0.7``, ``k=0.7:1.3``, ...); empty for the nominal plan.
    effort_limit : float, tuple of float, or None
        ``gamma`` (effort units) on every effort input, or one bound per effort input
        (:mod:`robust_planner.methods.effort`); None for none.
    parameters : mapping, optional
        Overrides (by name) of the model's nominal parameter values.
    limits : JointLimits or None
        Joint limits (:mod:`robust_planner.methods.limits`).
    options : PlanOptions
    """

    model: Model
    start: npt.ArrayLike
    goal: npt.ArrayLike
    duration: Union[float, str]
    robust: Sequence[str] = ()
    effort_limit: EffortLimit = None
    parameters: Mapping[str, float] | None = None
    limits: "JointLimits | None" = None
    options: PlanOptions = field(default_factory=PlanOptions)

    @property
    def auto(self) -> bool:
        """The duration is to be found (``duration == "auto"``)."""
        return isinstance(self.duration, str) and self.duration == AUTO

    def with_(self, **changes: Any) -> PlanRequest:
        """A copy with ``changes`` (request fields)."""
        return replace(self, **changes)

    def with_options(self, **changes: Any) -> PlanRequest:
        """A copy whose options have ``changes``."""
        return replace(self, options=replace(self.options, **changes))


@dataclass(frozen=True)
class CheckedRequest:
    """A request after :func:`check`: start, goal and parameters validated, the clock of the call started."""

    request: PlanRequest
    x0: np.ndarray
    xf: np.ndarray
    params: dict[str, float]
    duration: float
    """(s) ``tf``: the request's, or the duration a search is trying."""
    t_start: float

    @property
    def model(self) -> Model:
        return self.request.model

    @property
    def robust(self) -> tuple[str, ...]:
        return tuple(self.request.robust)

    @property
    def effort_limit(self) -> EffortLimit:
        return self.request.effort_limit

    @property
    def limits(self) -> "JointLimits | None":
        return self.request.limits

    @property
    def options(self) -> PlanOptions:
        return self.request.options

    @property
    def nu(self) -> float:
        return self.request.options.nu

    @property
    def goal_tol(self) -> float:
        return self.request.options.goal_tol

    @property
    def guess(self) -> "Plan | None":
        return self.request.options.guess

    def at(self, duration: float, options: PlanOptions | None = None) -> CheckedRequest:
        """The same request at another ``duration`` (and options), checked again (its own clock)."""
        return check(self.request.with_(duration=duration, options=options or self.request.options))


def _as_vector(name: str, value: Any, size: int) -> np.ndarray:
    arr = np.asarray(value, dtype=float).reshape(-1)
    if arr.shape != (size,):
        raise PlanInputError(f"{name} must have shape ({size},), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise PlanInputError(f"{name} must be finite, got {arr.tolist()}")
    return arr


def _check_duration(duration: Any) -> float:
    """(s) A duration in (0, MAX_DURATION], or NaN for :data:`AUTO`."""
    if isinstance(duration, str) and duration == AUTO:
        return math.nan
    if not (isinstance(duration, (int, float)) and not isinstance(duration, bool) and math.isfinite(duration)
            and 0 < duration <= MAX_DURATION):
        raise PlanInputError(f"duration must be a number in (0, {MAX_DURATION:g}] s (MAX_DURATION)"
                             f" or 'auto', got {duration!r}")
    return float(duration)


def check(request: PlanRequest, t_start: float | None = None) -> CheckedRequest:
    """Validate ``request`` before any solving; raises :class:`PlanInputError` saying what is wrong.

    ``duration`` of the result is NaN for a request with ``duration`` :data:`AUTO`.
    """
    model, opts = request.model, request.options
    x0 = _as_vector("start state", request.start, model.n)
    xf = _as_vector("goal state", request.goal, model.n)
    duration = _check_duration(request.duration)
    limit = normalised(model, request.effort_limit)
    if not isinstance(request.effort_limit, (float, type(None))) or limit != request.effort_limit:
        request = request.with_(effort_limit=limit)
    if not (math.isfinite(opts.nu) and 0 < opts.nu <= 1):
        raise PlanInputError(f"nu must be in (0, 1], got {opts.nu!r}")
    parse_terms(model, tuple(request.robust))
    try:
        params = model.parameter_values(request.parameters)
    except ModelError as exc:
        raise PlanInputError(str(exc)) from None
    for name, val in params.items():
        if not math.isfinite(val):
            raise PlanInputError(f"parameter {name} must be finite, got {val!r}")
    return CheckedRequest(request, x0, xf, params, duration,
                          time.perf_counter() if t_start is None else t_start)
