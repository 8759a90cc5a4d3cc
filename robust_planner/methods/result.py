"""The outcome of a request: one :class:`Plan` type for every method, its :class:`Status` and :class:`Reason`.

A plan holds data only (the pattern of scipy's ``BVPResult``): the compiled functions it evaluates with come from
the derived-system cache (:func:`robust_planner.dynamics.pmp.derive`). Its states, inputs, sensitivities and
profile are evaluated alike for every method: from the collocation solution (``sol``, costates included) or
from a direct method's piecewise-linear input and re-simulated states (``trajectory``).
"""
from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from enum import Enum, IntEnum
from typing import TYPE_CHECKING, Any, Callable

import numpy as np

from ..dynamics.boundary import ConditionReport
from ..dynamics.pmp import PMPSystem, derive
from ..dynamics.profile import Profile, jumps
from ..models.base import Model
from .effort import EffortLimit, controls, text as effort_text
from .request import PlanOptions, PlanRequest

if TYPE_CHECKING:
    from .limits import JointLimits, LimitUse
    from .minimax import Trajectory
    from .request import CheckedRequest

__all__ = ["Plan", "PlanResult", "Status", "Reason", "CollocationDetails", "DirectDetails", "WorstCaseDetails", "STATUS_SUCCESS", "STATUS_NOT_CONVERGED",
           "STATUS_VALIDATION_FAILED", "STATUS_INFEASIBLE", "outcome"]


class Status(IntEnum):
    """Outcome of a plan (an ``int`` in PLAN.json and the node's diagnostics)."""

    SUCCESS = 0
    """Converged and validated by re-simulation."""
    NOT_CONVERGED = 1
    """No solution was found (the solver did not converge, or the request is out of reach)."""
    VALIDATION_FAILED = 2
    """A solution was found, but re-simulated on the nominal model it misses the goal."""
    INFEASIBLE = 3
    """No plan of this duration meets the joint limits and the end conditions (the optimiser proved it)."""

class Reason(Enum):
    """Why a plan failed, finer than :class:`Status`: what the callers decide on (never the message text)."""

    NONE = "none"
    """Success, or a failure no caller treats apart."""
    BVP_DIVERGED = "bvp_diverged"
    """``solve_bvp`` stopped without a solution: the direct method may still find one."""


STATUS_SUCCESS = Status.SUCCESS
STATUS_NOT_CONVERGED = Status.NOT_CONVERGED
STATUS_VALIDATION_FAILED = Status.VALIDATION_FAILED
STATUS_INFEASIBLE = Status.INFEASIBLE


@dataclass(frozen=True)
class CollocationDetails:
    """What a collocation plan (:mod:`robust_planner.methods.collocation`) has of its own.

    Attributes
    ----------
    sol : callable or None
        ``sol(tau) -> y`` (augmented state and costates on the normalised time ``tau = t / tf``),
        shape (2N, len(tau)): solve_bvp's cubic interpolant (data, picklable); None for the trivial plan at rest.
    mesh : ndarray or None
        The final collocation mesh in ``tau``.
    continuation : tuple of float
        The ``nu`` values solved in turn.
    max_rms_residual : float
        Largest relative collocation residual (solve_bvp's ``rms_residuals``).
    """

    sol: Callable[[np.ndarray], np.ndarray] | None = None
    mesh: np.ndarray | None = None
    continuation: tuple[float, ...] = ()
    max_rms_residual: float = math.nan


@dataclass(frozen=True)
class DirectDetails:
    """What a direct plan has of its own: its piecewise-linear input (a knot given twice is a jump) and
    re-simulated states. Plant copies (:mod:`robust_planner.methods.direct`), minimum-time bang-bang plans
    (:mod:`robust_planner.methods.mintime`), limited plans (:mod:`robust_planner.methods.constrained`); for
    those ``mesh_size`` counts the input intervals (arcs)."""

    trajectory: "Trajectory"


@dataclass(frozen=True)
class WorstCaseDetails(DirectDetails):
    """A worst-case plan's (:mod:`robust_planner.methods.minimax`): its trajectory, its largest residual energy
    over its range (re-simulated), where that is, and its end error in the states the residual energy does not
    see (the end condition it enforces, within :func:`robust_planner.methods.minimax.goal_tolerance`; its
    ``goal_error`` is the nominal plant's true end error)."""

    worst_energy: float = math.nan
    worst_at: tuple[tuple[str, float], ...] = ()
    unseen_goal_error: float = math.nan


@dataclass(frozen=True)
class Plan:
    """Outcome of :func:`~robust_planner.methods.planning.plan`, whatever the method: a value, never changed.

    It holds data only: the compiled functions it evaluates with (:attr:`system`) come from the
    derived-system cache of :func:`robust_planner.dynamics.pmp.derive`, not from the result.

    Attributes
    ----------
    success : bool
        Converged *and* validated.
    status : Status
        0 success, 1 not converged, 2 the re-simulated plan misses the goal, 3 infeasible under the joint
        limits (:class:`Status`); :attr:`reason` says more where a caller acts on it.
    message : str
    model : Model
    parameters : dict of str to float
        Model parameter values the plan was computed with.
    robust_terms : tuple of str
    duration : float
        ``tf`` (s).
    effort_limit : float, tuple of float, or None
        ``gamma`` (effort units), one bound per effort input (:mod:`robust_planner.methods.effort`), or None
        when unconstrained.
    nu : float
        Smoothing of the saturation.
    cost : float
        ``J = int_0^tf u^T u / 2 dt``.
    peak_effort : float
        ``max |u_e|`` on a grid of 20 001 points.
    solve_time_s : float
        Wall time of the whole call (derivation included when cold).
    mesh_size : int
        Nodes of the final collocation mesh.
    max_bc_residual : float
        Largest boundary-condition residual of the collocation solution.
    goal_error : float
        ``max |x(tf) - goal|`` over every state, of the input re-integrated on the nominal model.
    conditions : ConditionReport
    warnings : tuple of str
        What the user should know of a successful plan: a start that is not a rest state, a
        robustness parameter none of whose conditions could be imposed.
    not_imposed : tuple of str
        The robustness terms none of whose end conditions could be imposed (they add nothing).
    details : CollocationDetails, DirectDetails, WorstCaseDetails or None
        What only the method that made the plan has (see each class); :attr:`sol`, :attr:`mesh`,
        :attr:`continuation`, :attr:`max_rms_residual`, :attr:`trajectory`, :attr:`worst_energy`,
        :attr:`worst_at` and :attr:`unseen_goal_error` read it (None or NaN where the method has none).
    limits : JointLimits or None
        The joint limits the plan was asked to meet (:mod:`robust_planner.methods.limits`).
    limit_use : tuple of LimitUse
        Peak use of each limit (and of the effort limit) on a 1 ms grid of the re-simulated plan, as a
        fraction of the limit (a worst-case plan: the largest over its range's plants).
    timings : dict of str to float
        (s) Where ``solve_time_s`` went (:func:`robust_planner.util.timing.split`): ``derivation``,
        ``compilation``, ``solve``, ``validation``, in order, summing to ``solve_time_s`` (filled in by
        :func:`robust_planner.methods.planning.plan`; empty for plans made otherwise).
    """

    success: bool
    status: Status
    message: str
    model: Model
    parameters: dict[str, float]
    robust_terms: tuple[str, ...]
    start: np.ndarray
    goal: np.ndarray
    duration: float
    effort_limit: EffortLimit
    nu: float
    cost: float = math.nan
    peak_effort: float = math.nan
    solve_time_s: float = 0.0
    mesh_size: int = 0
    max_bc_residual: float = math.nan
    goal_error: float = math.nan
    conditions: ConditionReport | None = None
    warnings: tuple[str, ...] = ()
    not_imposed: tuple[str, ...] = ()
    details: "CollocationDetails | DirectDetails | WorstCaseDetails | None" = None
    limits: "JointLimits | None" = None
    limit_use: "tuple[LimitUse, ...]" = ()
    reason: Reason = Reason.NONE
    timings: dict[str, float] = field(default_factory=dict)

    # --- the method's own data ---------------------------------------------
    @property
    def sol(self) -> Callable[[np.ndarray], np.ndarray] | None:
        """A collocation plan's ``sol(tau) -> y`` (:class:`CollocationDetails`); None otherwise."""
        return self.details.sol if isinstance(self.details, CollocationDetails) else None

    @property
    def mesh(self) -> np.ndarray | None:
        return self.details.mesh if isinstance(self.details, CollocationDetails) else None

    @property
    def continuation(self) -> tuple[float, ...]:
        return self.details.continuation if isinstance(self.details, CollocationDetails) else ()

    @property
    def max_rms_residual(self) -> float:
        return self.details.max_rms_residual if isinstance(self.details, CollocationDetails) else math.nan

    @property
    def trajectory(self) -> "Trajectory | None":
        """A direct plan's input and states (:class:`DirectDetails`); None for a collocation plan."""
        return self.details.trajectory if isinstance(self.details, DirectDetails) else None

    @property
    def worst_energy(self) -> float:
        return self.details.worst_energy if isinstance(self.details, WorstCaseDetails) else math.nan

    @property
    def worst_at(self) -> tuple[tuple[str, float], ...]:
        return self.details.worst_at if isinstance(self.details, WorstCaseDetails) else ()

    @property
    def unseen_goal_error(self) -> float:
        return self.details.unseen_goal_error if isinstance(self.details, WorstCaseDetails) else math.nan

    def as_request(self, **changes: Any) -> PlanRequest:
        """The request of this plan (its model, start, goal, duration, terms, limits and ``nu``), with
        ``changes`` to the request's fields."""

        req = PlanRequest(self.model, self.start, self.goal, self.duration, self.robust_terms, self.effort_limit,
                          self.parameters, self.limits, PlanOptions(nu=self.nu))
        return req.with_(**changes) if changes else req

    @property
    def system(self) -> PMPSystem:
        """The canonical system the plan solves (from the derived-system cache)."""
        return derive(self.model, self.robust_terms, constrained=self.effort_limit is not None)

    @property
    def robust_parameters(self) -> tuple[str, ...]:
        """Deprecated alias of :attr:`robust_terms` (the terms are not only parameter names: ``k@0.7``)."""
        warnings.warn("robust_parameters is deprecated; use robust_terms", DeprecationWarning, stacklevel=2)
        return self.robust_terms

    # --- evaluation of the plan --------------------------------------------
    def _p(self) -> np.ndarray:
        return np.array([self.parameters[n] for n in self.model.param_names])

    def _c(self) -> np.ndarray:
        return controls(self.model, self.effort_limit, self.nu)

    def y(self, t: np.ndarray) -> np.ndarray:
        """Augmented state and costates at times ``t`` (s), shape (2N, len(t)) (not for worst-case plans)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        if self.trajectory is not None:
            raise ValueError("a worst-case (direct) plan has no costates; use states() and inputs()")
        if self.sol is None:  # trivial plan: at rest
            aug = derive(self.model, self.robust_terms, False).aug
            z = aug.initial(self.start)
            return np.concatenate([np.repeat(z[:, None], t.size, axis=1), np.zeros((z.size, t.size))])
        return self.sol(np.clip(t / self.duration, 0.0, 1.0))

    def states(self, t: np.ndarray) -> np.ndarray:
        """Model states at ``t``, shape (len(t), n)."""
        if self.trajectory is not None:
            return self.trajectory.states(t)
        return self.y(t)[: self.model.n].T

    def inputs(self, t: np.ndarray) -> np.ndarray:
        """Optimal inputs at ``t`` (zero outside ``[0, tf]``), shape (len(t), n_u)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        if self.trajectory is not None:
            return self.trajectory.inputs(t)
        if self.sol is None:  # trivial plan: at rest
            return np.zeros((t.size, len(self.model.inputs)))
        compiled = self.system.kernel
        spline = compiled.spline_of(self.sol) if compiled is not None else None
        if compiled is not None and spline is not None:
            u = np.asarray(compiled.inputs(self._p(), self._c(), spline, self.duration, t))
        else:
            u = self.system.control(self.y(t), self._p(), self._c()).T
        u[(t < 0) | (t > self.duration)] = 0.0
        return u

    def sensitivities(self, t: np.ndarray) -> np.ndarray:
        """First-order ``S(t)``, shape (len(t), n, m), ``S[:, i, j] = dx_i/dp_j`` (p_j: the first-order terms)."""
        n = self.model.n
        if self.trajectory is not None:
            return np.zeros((np.atleast_1d(t).size, n, 0))
        blocks = derive(self.model, self.robust_terms, False).aug.first_order()
        y = self.y(t)
        return np.stack([y[b.start:b.start + n].T for b in blocks], axis=2) if blocks else \
            np.zeros((np.atleast_1d(t).size, n, 0))

    def profile(self, period: float = 1e-3) -> Profile:
        """The plan as a :class:`~robust_planner.dynamics.profile.Profile` sampled every ``period`` s.

        The profile keeps the exact input function of the collocation
        solution, so in-process evaluation does not interpolate.
        """
        count = max(2, int(math.ceil(self.duration / period)) + 1)
        t = np.linspace(0.0, self.duration, count)
        exact = self.sol is not None or self.trajectory is not None
        breaks = jumps(self.trajectory.knots) if self.trajectory is not None else ()
        return Profile(self.model, dict(self.parameters), self.start, self.goal, self.duration,
                       t, self.states(t), self.inputs(t), self.inputs if exact else None,
                       self.states if exact else None, breakpoints=breaks)

    def summary(self) -> str:
        """One line: duration, peak effort, cost, solve time (or the failure)."""
        if not self.success:
            return f"plan failed: {self.message}"
        lim = effort_text(self.model, self.effort_limit)
        rob = ",".join(self.robust_terms) or "none"
        worst = ""
        if self.worst_at:
            worst = f", worst residual energy={self.worst_energy:.4g} at " + ", ".join(
                f"{k}={v:.4g}" for k, v in self.worst_at)
        return (
            f"{self.model.name}: robust to {rob}, tf={self.duration:.6g} s, "
            f"peak effort={self.peak_effort:.6g} (limit {lim}), cost J={self.cost:.10g}, "
            f"goal error={self.goal_error:.2e}{worst}, solve {self.solve_time_s * 1e3:.1f} ms, "
            f"{'intervals' if self.trajectory is not None else 'mesh'} {self.mesh_size}"
        ) + "".join(f"; warning: {w}" for w in self.warnings) + "".join(
            f"\n  limit {u.bound}: peak {u.peak:.6g}, use {u.use:.4f}" for u in self.limit_use)


PlanResult = Plan
"""The former name of :class:`Plan`."""


def outcome(req: "CheckedRequest", status: Status, message: str, **fields: Any) -> Plan:
    """A plan of the checked request ``req`` (``success`` when ``status`` is :attr:`Status.SUCCESS`); ``fields``
    are the other :class:`Plan` fields (cost, trajectory, ...)."""
    return Plan(success=status is Status.SUCCESS, status=status, message=message, model=req.model,
                parameters=req.params, robust_terms=req.robust, start=req.x0, goal=req.xf, duration=req.duration,
                effort_limit=req.effort_limit, nu=req.nu, **fields)
