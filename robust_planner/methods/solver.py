"""Robust minimum-effort planner: the two-point boundary value problem and its solution.

The canonical system of :mod:`robust_planner.dynamics.pmp` is solved on the normalised
time ``tau = t / tf`` in ``[0, 1]`` with :func:`scipy.integrate.solve_bvp` and
analytic Jacobians:

.. math::
    \\frac{dy}{d\\tau} = t_f\\, g(y), \\quad y = [z; \\lambda], \\qquad
    z(0) = [x_0; 0], \\quad z_i(t_f) = z_{f,i}\\ (i \\in K), \\quad
    \\lambda_i(t_f) = 0\\ (i \\notin K),

where ``K`` is the set of independent, reachable end conditions found by
:mod:`robust_planner.dynamics.boundary`. The initial guess is the exact solution of
the linearised problem (:mod:`robust_planner.dynamics.linear`); an effort limit is
reached by continuation in ``nu`` from the unconstrained solution.

Every plan is validated: its input is integrated on the nominal model with an
independent integrator (DOP853, rtol 1e-11) and the end state is compared
with the goal. A plan that misses the goal by more than ``goal_tol`` is not a
success.
"""
from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass, replace
from enum import Enum, IntEnum
from typing import TYPE_CHECKING, Any, Callable, Mapping, Sequence

import numpy as np
import numpy.typing as npt
from scipy.integrate import solve_bvp, solve_ivp

from ..dynamics.boundary import ConditionReport, analyse_conditions, confirm_conditions
from .search import log_crossing, shortest, step_up
from ..errors import InfeasibleError, ModelError, PlanInputError
from ..dynamics.linear import gramian, linearize, lq_solution, min_peak_effort, min_peak_input
from ..models.base import Model
from ..dynamics.sensitivity import parse_terms, worst_case_terms
from ..dynamics.pmp import PMPSystem, derive

if TYPE_CHECKING:
    from .limits import JointLimits, LimitUse
    from .minimax import Trajectory
    from ..dynamics.profile import Profile

__all__ = ["PlanResult", "Status", "Reason", "plan", "shortest_duration", "DEFAULT_TOL", "DEFAULT_NU"]

MAX_DURATION = 1e4
"""(s) Longest move a plan may have."""
DEFAULT_TOL = 1e-5
"""solve_bvp tolerance on the relative collocation residual (see BENCHMARKS.md)."""
DEFAULT_NU = 1e-9
"""Smoothing of the effort saturation (paper: 1e-9)."""
COARSE_TOL = 1e-3
"""Tolerance of the first, loose solve that locates the switching times."""
DEFAULT_GOAL_TOL = 1e-6
"""Largest accepted end-state error of the re-simulated plan (state units)."""
SEARCH_TOL, SEARCH_GOAL_TOL, SEARCH_MAX_NODES = 1e-4, 1e-4, 3000
"""Looser settings of the feasibility probes of :func:`shortest_duration`."""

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
class PlanResult:
    """Outcome of :func:`plan` (the pattern of scipy's ``BVPResult``): a value, never changed after it is made.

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
    effort_limit : float or None
        ``gamma`` (effort units) or None when unconstrained.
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
    max_rms_residual : float
        Largest relative collocation residual (solve_bvp's ``rms_residuals``).
    goal_error : float
        ``max |x(tf) - goal|`` over every state, of the input re-integrated on the nominal model.
    conditions : ConditionReport
    continuation : tuple of float
        The ``nu`` values solved in turn.
    warnings : tuple of str
        What the user should know of a successful plan: a start that is not a rest state, a
        robustness parameter none of whose conditions could be imposed.
    not_imposed : tuple of str
        The robustness terms none of whose end conditions could be imposed (they add nothing).
    sol : callable or None
        ``sol(tau) -> y`` (augmented state and costates on the normalised time ``tau = t / tf``),
        shape (2N, len(tau)): solve_bvp's cubic interpolant (data, picklable).
    mesh : ndarray or None
        The final collocation mesh in ``tau``.
    trajectory : minimax.Trajectory or None
        A direct plan's piecewise-linear input (a knot given twice is a jump) and re-simulated
        states: worst-case plans (:mod:`robust_planner.methods.minimax`; ``goal_error`` is the nominal
        plant's true end error, ``unseen_goal_error`` the part the plan enforces), plant copies by
        :mod:`robust_planner.methods.direct`, and the
        minimum-time bang-bang plans of :func:`shortest_duration` (:mod:`robust_planner.methods.mintime`).
        For those plans ``sol`` is None and ``mesh_size`` counts the input intervals (arcs).
    worst_energy : float
        A worst-case plan's largest residual energy over its range (re-simulated); NaN otherwise.
    worst_at : tuple of (str, float)
        Where that worst case is.
    unseen_goal_error : float
        A worst-case plan's end error in the states its residual energy does not see (the end condition it
        enforces, within :func:`robust_planner.methods.minimax.goal_tolerance`); NaN otherwise.
    limits : JointLimits or None
        The joint limits the plan was asked to meet (:mod:`robust_planner.methods.limits`).
    limit_use : tuple of LimitUse
        Peak use of each limit (and of the effort limit) on a 1 ms grid of the re-simulated plan, as a
        fraction of the limit (a worst-case plan: the largest over its range's plants).
    """

    success: bool
    status: int
    message: str
    model: Model
    parameters: dict[str, float]
    robust_terms: tuple[str, ...]
    start: np.ndarray
    goal: np.ndarray
    duration: float
    effort_limit: float | None
    nu: float
    cost: float = math.nan
    peak_effort: float = math.nan
    solve_time_s: float = 0.0
    mesh_size: int = 0
    max_bc_residual: float = math.nan
    max_rms_residual: float = math.nan
    goal_error: float = math.nan
    conditions: ConditionReport | None = None
    continuation: tuple[float, ...] = ()
    warnings: tuple[str, ...] = ()
    not_imposed: tuple[str, ...] = ()
    sol: Callable[[np.ndarray], np.ndarray] | None = None
    mesh: np.ndarray | None = None
    trajectory: Trajectory | None = None
    worst_energy: float = math.nan
    worst_at: tuple[tuple[str, float], ...] = ()
    unseen_goal_error: float = math.nan
    limits: "JointLimits | None" = None
    limit_use: "tuple[LimitUse, ...]" = ()
    reason: Reason = Reason.NONE

    @property
    def system(self) -> PMPSystem:
        """The canonical system the plan solves (from the derived-system cache)."""
        return derive(self.model, self.robust_terms, constrained=self.effort_limit is not None)

    @property
    def robust_parameters(self) -> tuple[str, ...]:
        """Deprecated alias of :attr:`robust_terms` (the terms are not only parameter names: ``k@0.7``)."""
        import warnings

        warnings.warn("robust_parameters is deprecated; use robust_terms", DeprecationWarning, stacklevel=2)
        return self.robust_terms

    # --- evaluation of the plan --------------------------------------------
    def _p(self) -> np.ndarray:
        return np.array([self.parameters[n] for n in self.model.param_names])

    def _c(self) -> np.ndarray:
        return np.array([self.effort_limit or 1.0, self.nu])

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

    def profile(self, period: float = 1e-3) -> "Profile":
        """The plan as a :class:`~robust_planner.dynamics.profile.Profile` sampled every ``period`` s.

        The profile keeps the exact input function of the collocation
        solution, so in-process evaluation does not interpolate.
        """
        from ..dynamics.profile import Profile, jumps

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
        lim = "none" if self.effort_limit is None else f"{self.effort_limit:g}"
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


def _as_vector(name: str, value: Any, size: int) -> np.ndarray:
    arr = np.asarray(value, dtype=float).reshape(-1)
    if arr.shape != (size,):
        raise PlanInputError(f"{name} must have shape ({size},), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise PlanInputError(f"{name} must be finite, got {arr.tolist()}")
    return arr


def check_request(
    model: Model,
    start: npt.ArrayLike,
    goal: npt.ArrayLike,
    duration: float,
    robust: Sequence[str],
    effort_limit: float | None,
    parameters: Mapping[str, float] | None,
    nu: float,
) -> tuple[np.ndarray, np.ndarray, dict[str, float]]:
    """Validate a request before any solving; returns (start, goal, parameters)."""
    x0 = _as_vector("start state", start, model.n)
    xf = _as_vector("goal state", goal, model.n)
    if not (isinstance(duration, (int, float)) and math.isfinite(duration) and 0 < duration <= MAX_DURATION):
        raise PlanInputError(f"duration must be a number in (0, {MAX_DURATION:g}] s (MAX_DURATION), got {duration!r}")
    if effort_limit is not None and not (math.isfinite(effort_limit) and effort_limit > 0):
        raise PlanInputError(f"effort limit must be a finite number > 0 or none, got {effort_limit!r}")
    if not (math.isfinite(nu) and 0 < nu <= 1):
        raise PlanInputError(f"nu must be in (0, 1], got {nu!r}")
    parse_terms(model, robust)
    try:
        params = model.parameter_values(parameters)
    except ModelError as exc:
        raise PlanInputError(str(exc)) from None
    for name, val in params.items():
        if not math.isfinite(val):
            raise PlanInputError(f"parameter {name} must be finite, got {val!r}")
    return x0, xf, params


def plan(
    model: Model,
    start: npt.ArrayLike,
    goal: npt.ArrayLike,
    duration: float,
    robust: Sequence[str] = (),
    effort_limit: float | None = None,
    parameters: Mapping[str, float] | None = None,
    nu: float = DEFAULT_NU,
    tol: float = DEFAULT_TOL,
    goal_tol: float = DEFAULT_GOAL_TOL,
    max_nodes: int = 20000,
    guess: PlanResult | None = None,
    limits: "JointLimits | None" = None,
) -> PlanResult:
    """Plan the minimum-effort motion from ``start`` to ``goal`` in ``duration`` s.

    .. math:: \\min \\int_0^{t_f} \\tfrac12 u^T u\\,dt,\\quad x(0)=x_0,\\ x(t_f)=x_f,
              \\ S(0)=S(t_f)=0,\\ |u_e| \\le \\gamma

    Parameters
    ----------
    model : Model
    start, goal : array_like, shape (n,)
        Start and goal states (model units).
    duration : float
        ``tf`` in s, > 0.
    robust : sequence of str
        Uncertain parameters; empty for the nominal plan.
    effort_limit : float or None
        ``gamma`` (effort units); None for no limit.
    parameters : mapping, optional
        Parameter overrides (by name) of the model's nominal values.
    nu : float
        Saturation smoothing (eq. 29), 1e-9 by default.
    tol : float
        solve_bvp tolerance.
    goal_tol : float
        Validation threshold on ``max |x(tf) - goal|``.
    max_nodes : int
    guess : PlanResult, optional
        A previous plan of the same problem class to start from (its
        solution is rescaled to this duration).
    limits : JointLimits, optional
        Joint limits (:mod:`robust_planner.methods.limits`): with state limits the plan is solved by the limited
        direct method (:mod:`robust_planner.methods.constrained`), the limits constraints of the optimisation.

    Returns
    -------
    PlanResult
        Never raises for a numerical failure: ``success`` is False and
        ``message`` says why. Raises :class:`PlanInputError` or
        :class:`~robust_planner.errors.ModelError` for invalid input.
    """
    t_start = time.perf_counter()
    robust = tuple(robust)
    x0, xf, params = check_request(model, start, goal, duration, robust, effort_limit, parameters, nu)
    req = Request(model, x0, xf, float(duration), robust, effort_limit, params, nu, goal_tol, limits, guess, t_start)
    if limits is not None and limits.limits:
        return _plan_with_limits(req, tol, max_nodes)
    res = _plan_unlimited(req, tol, max_nodes)
    if limits is not None and res.success:
        from .limited import with_use

        return with_use(res, limits)
    return res


def _plan_with_limits(req: "Request", tol: float, max_nodes: int) -> PlanResult:
    """:func:`plan` with state limits: refused at once when a speed limit rules the duration out; the plan
    without them when it keeps them (on every plant of a worst-case range: the limits are inactive, so it is
    the limited problem's optimum too); else the limited direct method."""
    from .limited import plan_limited, too_short, within_limits

    short = too_short(req)
    if short is not None:
        return short
    free = _plan_unlimited(req, tol, max_nodes)
    held = within_limits(free, req.limits) if free.success and req.limits is not None else None
    return held if held is not None else plan_limited(req)


@dataclass(frozen=True)
class Request:
    """A checked request of :func:`plan` (start, goal and parameters validated)."""

    model: Model
    x0: np.ndarray
    xf: np.ndarray
    duration: float
    robust: tuple[str, ...]
    effort_limit: float | None
    params: dict[str, float]
    nu: float
    goal_tol: float
    limits: "JointLimits | None"
    guess: PlanResult | None
    t_start: float


def _plan_unlimited(req: Request, tol: float, max_nodes: int) -> PlanResult:
    """:func:`plan` without state limits: collocation, the direct fallback or the minimax method."""
    model, x0, xf, robust, effort_limit, params, nu = (req.model, req.x0, req.xf, req.robust, req.effort_limit,
                                                        req.params, req.nu)
    duration, goal_tol, guess, t_start = req.duration, req.goal_tol, req.guess, req.t_start
    if worst_case_terms(parse_terms(model, robust)):
        return plan_worst_case(model, x0, xf, float(duration), robust, effort_limit, params, nu,
                               guess=guess, t_start=t_start)
    try:
        res = _plan(model, x0, xf, float(duration), robust, effort_limit, params, nu, tol, goal_tol, max_nodes,
                    guess, t_start)
        if res.reason is Reason.BVP_DIVERGED:
            return _direct_fallback(res, goal_tol, t_start)
        return res
    except (np.linalg.LinAlgError, FloatingPointError, OverflowError, ZeroDivisionError, ValueError) as exc:
        # the request passed its checks, yet the numbers broke down (extreme parameters): a failed plan
        return PlanResult(False, STATUS_NOT_CONVERGED, f"numerical failure: {type(exc).__name__}: {exc}",
                          model, params, robust, x0, xf, float(duration), effort_limit, nu,
                          solve_time_s=time.perf_counter() - t_start)


def _plan(model: Model, x0: np.ndarray, xf: np.ndarray, duration: float, robust: tuple[str, ...],
          effort_limit: float | None, params: dict[str, float], nu: float, tol: float, goal_tol: float,
          max_nodes: int, guess: PlanResult | None, t_start: float) -> PlanResult:
    """The solve of :func:`plan` after its checks: a pipeline of named steps.

    derive and analyse the end conditions (:func:`_setup`), answer a trivial request
    (:func:`_at_rest`), guess (:func:`_initial_guess`), solve with continuation in ``nu``
    (:func:`_continue`), validate by re-simulation (:func:`_validated`).
    """
    prob = _setup(model, x0, xf, duration, robust, effort_limit, params, nu, tol, goal_tol, max_nodes)
    trivial = _at_rest(prob, t_start)
    if trivial is not None:
        return trivial
    hopeless = _out_of_reach(prob, t_start)
    if hopeless is not None:
        return hopeless
    tau, y_guess = _initial_guess(prob, guess)
    system, sol, continuation = _continue(prob, tau, y_guess)
    return _validated(prob, system, sol, continuation, t_start)


@dataclass(frozen=True)
class _Problem:
    """A checked request with its derived system and analysed end conditions: the pipeline's input."""

    model: Model
    x0: np.ndarray
    xf: np.ndarray
    tf: float
    robust: tuple[str, ...]
    effort_limit: float | None
    params: dict[str, float]
    p: np.ndarray
    nu: float
    tol: float
    goal_tol: float
    max_nodes: int
    base: PMPSystem
    """The system of the set-up (``F``, ``F_z``, ``F_u``, the augmentation): the constrained one when there is
    an effort limit (the same dynamics, so the unconstrained system is derived only if a solve needs it)."""
    z0: np.ndarray
    zf: np.ndarray
    lin_goal: Any
    report: ConditionReport

    @property
    def N(self) -> int:
        return self.base.N

    @property
    def free(self) -> PMPSystem:
        """The unconstrained system (derived on first use when there is an effort limit; cached by ``derive``)."""
        return self.base if not self.base.constrained else derive(self.model, self.robust, constrained=False)

    def bc(self, ya: np.ndarray, yb: np.ndarray) -> np.ndarray:
        """``z(0) = z0``; ``z_K(tf) = zf_K`` for the kept conditions, ``lambda_i(tf) = 0`` for the others."""
        N, keep = self.N, self.report.keep
        return np.concatenate([ya[:N] - self.z0, yb[:N][keep] - self.zf[keep], yb[N:][~keep]])

    def bc_jac(self, ya: np.ndarray, yb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        N, keep = self.N, self.report.keep
        bc_a, bc_b = np.zeros((2 * N, 2 * N)), np.zeros((2 * N, 2 * N))
        bc_a[np.arange(N), np.arange(N)] = 1.0
        kept = np.flatnonzero(keep)
        bc_b[N + np.arange(kept.size), kept] = 1.0
        bc_b[N + kept.size + np.arange(N - kept.size), N + np.flatnonzero(~keep)] = 1.0
        return bc_a, bc_b

    def result(self, success: bool, status: int, message: str, **fields: Any) -> PlanResult:
        return PlanResult(success, status, message, self.model, self.params, self.robust, self.x0, self.xf,
                          self.tf, self.effort_limit, self.nu, **fields)


def _setup(model: Model, x0: np.ndarray, xf: np.ndarray, duration: float, robust: tuple[str, ...],
           effort_limit: float | None, params: dict[str, float], nu: float, tol: float, goal_tol: float,
           max_nodes: int) -> _Problem:
    """Derive the augmented system and decide which end conditions to impose (independent, reachable)."""
    p = np.array([params[nm] for nm in model.param_names])
    base = derive(model, robust, constrained=effort_limit is not None)
    z0, zf = base.aug.initial(x0), base.aug.target(xf)
    lin_goal, lin_start = linearize(base, zf, p), linearize(base, z0, p)
    report = analyse_conditions([gramian(lin_goal, duration), gramian(lin_start, duration)],
                                _free_motion(base, z0, p, float(duration)), zf, base.aug.z_names)
    return _Problem(model, x0, xf, float(duration), robust, effort_limit, params, p, nu, tol, goal_tol,
                    max_nodes, base, z0, zf, lin_goal, report)


def _at_rest(prob: _Problem, t_start: float) -> PlanResult | None:
    """The zero-effort plan when the start is the goal and at rest; None otherwise."""
    at_rest = np.allclose(prob.base.F(prob.z0, np.zeros(len(prob.model.inputs)), prob.p), 0.0, atol=1e-14)
    if not (np.array_equal(prob.x0, prob.xf) and at_rest):
        return None
    return prob.result(True, STATUS_SUCCESS, "start equals goal: zero-effort plan", cost=0.0, peak_effort=0.0,
                       goal_error=0.0, max_bc_residual=0.0, max_rms_residual=0.0,
                       conditions=ConditionReport(np.ones(prob.N, bool)), solve_time_s=time.perf_counter() - t_start)


FEASIBILITY_MARGIN = 0.3
FEASIBILITY_INTERVALS = 60
"""Input intervals of that check (a few ms; the coarser input only raises the peak it finds)."""
"""A request is refused at once when its linearised problem needs a peak effort above
``(1 + FEASIBILITY_MARGIN)`` times the limit (:func:`robust_planner.dynamics.linear.min_peak_effort`): the
nonlinear plants here need within a few per cent of the linear peak, and near the minimum time the
peak changes by 30 % for a few per cent of the duration."""


def _out_of_reach(prob: _Problem, t_start: float) -> PlanResult | None:
    """A failed plan, at once, when the limit is far below what the linearised problem needs; else None."""
    if prob.effort_limit is None:
        return None
    need = min_peak_effort(prob.lin_goal, prob.z0, prob.zf, prob.report.keep, prob.tf, prob.model.effort_indices,
                           intervals=FEASIBILITY_INTERVALS)
    if need <= prob.effort_limit * (1 + FEASIBILITY_MARGIN):
        return None
    return prob.result(False, STATUS_NOT_CONVERGED,
                       f"infeasible: in {prob.tf:g} s the end conditions need |{prob.model.effort_label}| up to "
                       f"{need:.4g} on the linearised plant, far above the effort limit {prob.effort_limit:g}; "
                       "give a longer duration or a larger limit", solve_time_s=time.perf_counter() - t_start,
                       conditions=prob.report)


def _initial_guess(prob: _Problem, guess: PlanResult | None) -> tuple[np.ndarray, np.ndarray]:
    """``(tau, y)``: a previous plan rescaled to this duration, else the linearised problem's exact solution."""
    if guess is not None and guess.sol is not None and guess.system.N == prob.N:
        tau = guess.mesh if guess.mesh is not None else np.linspace(0.0, 1.0, 41)
        y = guess.sol(tau).copy()
        y[prob.N:] *= (guess.duration / prob.tf) ** 2  # costates scale like effort ~ 1/tf^2
        return tau, y
    tau = np.linspace(0.0, 1.0, 41)
    return tau, lq_solution(prob.lin_goal, prob.z0, prob.zf, prob.report.keep, prob.tf, tau.size)


def _attempt(prob: _Problem, system: PMPSystem, c: np.ndarray, x_mesh: np.ndarray, y_mesh: np.ndarray,
             tol: float) -> Any:
    """One solve_bvp call on ``tau`` in [0, 1] with analytic Jacobians; a :class:`_Failure` when it breaks."""
    tf, p = prob.tf, prob.p

    def fun(_t: np.ndarray, y: np.ndarray) -> np.ndarray:
        out = tf * system.rhs(y, p, c)
        if not np.all(np.isfinite(out)):
            raise FloatingPointError("the iterate left the domain (non-finite right-hand side)")
        return out

    def jac(_t: np.ndarray, y: np.ndarray) -> np.ndarray:
        return tf * system.jac(y, p, c)

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        try:
            return solve_bvp(fun, prob.bc, x_mesh, y_mesh, fun_jac=jac, bc_jac=prob.bc_jac, tol=tol,
                             max_nodes=prob.max_nodes, bc_tol=tol)
        except (np.linalg.LinAlgError, ValueError, FloatingPointError, MemoryError) as exc:
            return _Failure(str(exc))


def _staged(prob: _Problem, system: PMPSystem, c: np.ndarray, x_mesh: np.ndarray, y_mesh: np.ndarray) -> Any:
    """Loose solve, then a mesh clustered at the limit's switching times, then ``tol``."""
    coarse_tol = max(prob.tol, COARSE_TOL)
    first = _attempt(prob, system, c, x_mesh, y_mesh, coarse_tol)
    if not first.success or coarse_tol == prob.tol:
        return first
    # 4th-order collocation: the node count needed grows like (1/tol)^(1/4); two nodes more per interval
    # than that estimate, because solve_bvp's residual test is stricter than the error model: with the
    # estimate alone the fine stage needed a second mesh pass on every problem of the paper and the crane
    # (this split: one pass, 5-25 % less time in `plan`, J closer to the reference)
    split = int(np.ceil((coarse_tol / prob.tol) ** 0.25)) + 2
    x = first.x
    mesh = np.concatenate([x[:-1, None] + np.diff(x)[:, None] * np.arange(split)[None, :] / split, [[1.0]]],
                          axis=None)
    if system.constrained:
        mesh = _cluster_mesh(mesh, first.sol, system, prob.p, c, prob.model.effort_indices)
    fine = _attempt(prob, system, c, mesh, first.sol(mesh), prob.tol)
    if not fine.success:  # Newton on the prepared mesh failed: let solve_bvp refine itself
        fine = _attempt(prob, system, c, first.x, first.y, prob.tol)
    return fine


def _continue(prob: _Problem, tau: np.ndarray, y_guess: np.ndarray) -> tuple[PMPSystem, Any, tuple[float, ...]]:
    """Solve; with an effort limit, directly or else by continuation from the unconstrained solution,
    ``nu`` from 1e-1 down to the target. Returns the system solved, solve_bvp's result, the ``nu`` ladder."""
    if prob.effort_limit is None:
        return prob.free, _staged(prob, prob.free, np.array([1.0, prob.nu]), tau, y_guess), ()
    system = derive(prob.model, prob.robust, constrained=True)
    c = np.array([prob.effort_limit, prob.nu])
    sol = _staged(prob, system, c, tau, y_guess)
    if sol.success:
        return system, sol, (prob.nu,)
    loose = max(prob.tol, COARSE_TOL)
    step = _attempt(prob, prob.free, np.array([1.0, prob.nu]), tau, y_guess, loose)
    ladder: list[float] = []
    for nu_k in (v for v in (1e-1, 1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8) if v > prob.nu):
        if not step.success:
            break
        step = _attempt(prob, system, np.array([prob.effort_limit, nu_k]), step.x, step.y, loose)
        ladder.append(nu_k)
    if not step.success:
        return system, step, tuple(ladder)
    return system, _staged(prob, system, c, step.x, step.y), tuple(ladder) + (prob.nu,)


def _validated(prob: _Problem, system: PMPSystem, sol: Any, continuation: tuple[float, ...],
               t_start: float) -> PlanResult:
    """The result: its end conditions confirmed, cost and peak on a fine grid, and validation by re-simulation."""
    if not sol.success:
        return prob.result(False, STATUS_NOT_CONVERGED, f"boundary value problem did not converge "
                           f"({sol.message.rstrip('.')})" + _hint(prob.effort_limit), conditions=prob.report,
                           continuation=continuation, solve_time_s=time.perf_counter() - t_start,
                           reason=Reason.BVP_DIVERGED)
    N = prob.N
    report = confirm_conditions(prob.report, sol.y[:N, -1], prob.zf, z_scale=_block_scale(prob.base, sol.y[:N]))
    not_imposed = tuple(_not_imposed(prob.base, report.keep))
    provisional = prob.result(False, STATUS_VALIDATION_FAILED, "", conditions=report, continuation=continuation,
                              sol=sol.sol, mesh=sol.x)
    tt = np.linspace(0.0, prob.tf, 20001)
    u = provisional.inputs(tt)
    goal_error = validate(provisional)
    ok = goal_error <= prob.goal_tol
    if ok:
        message = "converged and validated on the nominal model" + (f"; {report.summary()}" if report.dropped else "")
    else:
        message = (f"the plan misses the goal on the nominal model by {goal_error:.3g} (tolerance {prob.goal_tol:g})"
                   + _hint(prob.effort_limit))
    return replace(
        provisional, success=ok, status=STATUS_SUCCESS if ok else STATUS_VALIDATION_FAILED, message=message,
        not_imposed=not_imposed, warnings=tuple(f"robustness to {label} was not added: none of its end conditions "
                                                "could be imposed (each is implied by the others or out of reach of "
                                                "the input)" for label in not_imposed),
        mesh_size=int(sol.x.size), max_bc_residual=float(np.max(np.abs(prob.bc(sol.y[:, 0], sol.y[:, -1])))),
        max_rms_residual=float(np.max(sol.rms_residuals)), cost=float(_simpson(prob.model.cost_density(u), tt)),
        peak_effort=float(np.max(np.abs(u[:, list(prob.model.effort_indices)]))), goal_error=goal_error,
        solve_time_s=time.perf_counter() - t_start)


def _block_scale(system: PMPSystem, z: np.ndarray) -> np.ndarray:
    """Per augmented state (shape (N,)): the largest ``|z_j(t)|`` of its robustness term's block
    during the move (of the state itself for the model's states), from ``z`` of shape (N, K)."""
    peak = np.max(np.abs(z), axis=1)
    scale = peak.copy()
    blocks = sorted(system.aug.blocks, key=lambda b: b.start)
    ends = [b.start for b in blocks[1:]] + [system.N]
    for b, end in zip(blocks, ends):
        scale[b.start:end] = peak[b.start:end].max()
    return np.asarray(scale, dtype=float)


def _not_imposed(system: PMPSystem, keep: np.ndarray) -> list[str]:
    """Labels of the robustness terms none of whose end conditions is imposed."""
    blocks = sorted(system.aug.blocks, key=lambda b: b.start)
    ends = [b.start for b in blocks[1:]] + [system.N]
    return [b.term.label for b, end in zip(blocks, ends) if not keep[b.start:end].any()]


def _cluster_mesh(
    mesh: np.ndarray,
    sol: Callable[[np.ndarray], np.ndarray],
    system: PMPSystem,
    p: np.ndarray,
    c: np.ndarray,
    effort_indices: Sequence[int],
) -> np.ndarray:
    """Add nodes geometrically clustered where ``|u_free| = gamma`` (the saturation kinks of every effort input).

    With ``nu = 1e-9`` the saturated control turns a corner within about
    ``gamma sqrt(nu)`` of effort; solve_bvp would otherwise find those
    corners by halving intervals two nodes per iteration.
    """
    fine = np.linspace(0.0, 1.0, 4001)
    free = system.control_free(sol(fine), p, c)
    crossings = []
    for e in effort_indices:
        g = np.abs(free[e]) - c[0]
        idx = np.flatnonzero(np.sign(g[:-1]) * np.sign(g[1:]) < 0)
        # linear interpolation of the crossing
        crossings.append(fine[idx] - g[idx] * (fine[idx + 1] - fine[idx]) / (g[idx + 1] - g[idx]))
    t_cross = np.concatenate(crossings)
    if t_cross.size == 0:
        return mesh
    offsets = np.geomspace(1e-7, 2e-2, 16)
    extra = (t_cross[:, None] + np.concatenate([-offsets, [0.0], offsets])[None, :]).ravel()
    new = np.unique(np.concatenate([mesh, extra[(extra > 0) & (extra < 1)]]))
    return np.asarray(new[np.concatenate([[True], np.diff(new) > 1e-12])], dtype=float)


class _Failure:
    success = False

    def __init__(self, message: str) -> None:
        self.message = message


def _hint(effort_limit: float | None) -> str:
    if effort_limit is not None:
        return f"; the effort limit {effort_limit:g} may be too small for this duration"
    return ""


def _simpson(values: np.ndarray, t: np.ndarray) -> float:
    """Simpson's rule on a uniform odd-sized grid (exact for cubics)."""
    h = t[1] - t[0]
    return float(h / 3 * (values[0] + values[-1] + 4 * values[1:-1:2].sum() + 2 * values[2:-1:2].sum()))


def _free_motion(system: PMPSystem, z0: np.ndarray, p: np.ndarray, tf: float) -> np.ndarray:
    """``z(tf)`` of the augmented system with zero input from ``z0``."""
    u0 = np.zeros(len(system.aug.model.inputs))
    sol = solve_ivp(lambda _t, z: system.F(z, u0, p), (0.0, tf), z0, method="DOP853", rtol=1e-10, atol=1e-12)
    return np.asarray(sol.y[:, -1], dtype=float)


def input_segments(t_span: tuple[float, float], breakpoints: Sequence[float] = ()
                   ) -> list[tuple[float, float, float, float]]:
    """``(a, b, lo, hi)`` for each piece of ``t_span`` between ``breakpoints`` (where the input jumps): an
    integrator restarts at ``a`` and reads the input at times clipped to ``[lo, hi]``, ``1e-9`` of the
    piece inside its ends, so that a jump is taken from the correct side (``[a, b]`` itself without
    breakpoints)."""
    edges = sorted({t_span[0], t_span[1], *[b for b in breakpoints if t_span[0] < b < t_span[1]]})
    if len(edges) == 2:
        return [(edges[0], edges[1], edges[0], edges[1])]
    return [(a, b, a + 1e-9 * (b - a), b - 1e-9 * (b - a)) for a, b in zip(edges[:-1], edges[1:])]


def simulate_input(
    model_F: Callable[..., np.ndarray],
    x0: np.ndarray,
    u_of_t: Callable[[float], np.ndarray],
    p: np.ndarray,
    t_span: tuple[float, float],
    t_eval: np.ndarray | None = None,
    breakpoints: Sequence[float] = (),
    rtol: float = 1e-11,
    atol: float = 1e-13,
) -> Any:
    """Integrate ``dz/dt = F(z, u(t), p)`` (DOP853), restarting at ``breakpoints``.

    Between two breakpoints the input is read strictly inside the segment (:func:`input_segments`), so
    that a jump at a breakpoint is taken from the correct side. Returns ``z`` at the end
    of ``t_span`` and, with ``t_eval``, the times and states there (each time once).
    """
    z = np.asarray(x0, dtype=float)
    ts, zs = [], []
    for a, b, lo, hi in input_segments(t_span, breakpoints):
        # each sample time once: the first segment closed, the others open at their start
        te = None if t_eval is None else t_eval[((t_eval >= a) if a == t_span[0] else (t_eval > a)) & (t_eval <= b)]
        sol = solve_ivp(lambda t, zz: model_F(zz, u_of_t(min(max(t, lo), hi)), p), (a, b), z, method="DOP853",
                        rtol=rtol, atol=atol, dense_output=te is not None)
        if not sol.success:
            raise RuntimeError(f"integration failed on [{a}, {b}]: {sol.message}")
        z = sol.y[:, -1]  # at b
        if te is not None:
            ts.append(te)
            zs.append(sol.sol(te) if te.size else np.zeros((z.size, 0)))
    return z, (np.concatenate(ts) if ts else None), (np.hstack(zs) if zs else None)


def validate(res: PlanResult) -> float:
    """Re-integrate the plan's input on the nominal model; ``max |x(tf) - goal|``.

    The input ``u*(y(t))`` is evaluated from the collocation solution at each
    integrator stage; the nominal model is integrated independently of the
    collocation equations (DOP853, rtol 1e-11, atol 1e-13).
    """
    nominal = derive(res.model, (), constrained=False)
    p, c = res._p(), res._c()
    assert res.sol is not None
    control, tf = res.system.control, res.duration
    y_at = _point_evaluator(res.sol)

    def u_of_t(t: float) -> np.ndarray:
        return np.asarray(control(y_at(t / tf), p, c), dtype=float).reshape(-1)

    z_end, _, _ = simulate_input(nominal.F, res.start, u_of_t, p, (0.0, tf))
    return float(np.max(np.abs(z_end - res.goal)))


def _point_evaluator(sol: Callable[[np.ndarray], np.ndarray]) -> Callable[[float], np.ndarray]:
    """``y(tau)`` at one point, shape (2N,): Horner on the pieces of a piecewise polynomial (solve_bvp's
    cubic, a scipy ``PPoly``: the same values as ``sol``, without its per-call array handling)."""
    from bisect import bisect_right

    coef, breaks = getattr(sol, "c", None), getattr(sol, "x", None)
    if not (isinstance(coef, np.ndarray) and isinstance(breaks, np.ndarray) and coef.ndim == 3
            and breaks.ndim == 1 and coef.shape[1] == breaks.size - 1):
        return lambda tau: np.asarray(sol(np.array([tau])), dtype=float)[:, 0]
    pieces = [np.ascontiguousarray(coef[:, i, :]) for i in range(coef.shape[1])]
    knots = breaks.tolist()
    last = len(pieces) - 1

    def y_at(tau: float) -> np.ndarray:
        i = min(max(bisect_right(knots, tau) - 1, 0), last)
        d = tau - knots[i]
        ci = pieces[i]
        y: np.ndarray = ci[0]
        for row in ci[1:]:
            y = y * d + row
        return y

    return y_at


def _direct_fallback(failed: PlanResult, goal_tol: float, t_start: float) -> PlanResult:
    """Plant copies without an effort limit whose boundary value problem failed: the direct method.

    (:mod:`robust_planner.methods.direct`); ``failed`` is returned when the request is not of that kind or the
    direct method fails too.
    """
    terms = parse_terms(failed.model, failed.robust_terms)
    if failed.effort_limit is not None or not terms or any(t.kind != "copy" for t in terms):
        return failed
    from .direct import copies_plan

    copies = [{**failed.parameters, t.param: float(t.value or 0.0)} for t in terms]
    out = copies_plan(failed.model, failed.start, failed.goal, failed.duration, failed.parameters, copies,
                      goal_tol)
    if not out.success or out.trajectory is None:
        return replace(failed, message=f"{failed.message}; {out.message}",
                       solve_time_s=time.perf_counter() - t_start)
    return replace(failed, success=True, status=STATUS_SUCCESS,
                   message=f"{out.message}; the boundary value problem had failed: {failed.message}",
                   cost=out.cost, peak_effort=out.peak_effort, goal_error=out.goal_error, mesh_size=out.intervals,
                   trajectory=out.trajectory, solve_time_s=time.perf_counter() - t_start)


def plan_worst_case(model: Model, x0: np.ndarray, xf: np.ndarray, duration: float, robust: tuple[str, ...],
                    effort_limit: float | None, params: dict[str, float], nu: float = DEFAULT_NU,
                    guess: PlanResult | None = None, t_start: float | None = None) -> PlanResult:
    """A worst-case (minimax) plan for the range terms of ``robust`` (:mod:`robust_planner.methods.minimax`).

    The request has passed :func:`check_request`; raises :class:`PlanInputError` when the terms need
    what the request lacks (an effort limit, a range holding the planned value).
    """
    from . import minimax

    t0 = time.perf_counter() if t_start is None else t_start
    terms = parse_terms(model, robust)
    wc = minimax.WorstCase(tuple(minimax.Range(t.param, float(t.value or 0.0), float(t.hi or 0.0))
                                 for t in terms if t.kind == "range"),
                           exact=any(t.kind == "exact" for t in terms))
    minimax.check(model, wc, effort_limit, params)
    assert effort_limit is not None
    warm = guess.trajectory if guess is not None else None
    out = minimax.solve(model, x0, xf, duration, effort_limit, params, wc, warm=warm)
    fields: dict[str, Any] = dict(solve_time_s=time.perf_counter() - t0, mesh_size=out.knots)
    if out.trajectory is None or out.validation is None:
        return PlanResult(False, STATUS_NOT_CONVERGED, out.message, model, params, robust, x0, xf, duration,
                          effort_limit, nu, **fields)
    v = out.validation
    return PlanResult(out.success, STATUS_SUCCESS if out.success else STATUS_VALIDATION_FAILED, out.message, model,
                      params, robust, x0, xf, duration, effort_limit, nu, cost=out.cost,
                      peak_effort=out.peak_effort, goal_error=v.goal_error, trajectory=out.trajectory,
                      worst_energy=v.worst_energy, worst_at=tuple(v.worst_at.items()),
                      unseen_goal_error=v.unseen_goal_error, **fields)


def _least_peak_input(model: Model, start: npt.ArrayLike, goal: npt.ArrayLike, tf: float, robust: tuple[str, ...],
                      parameters: Mapping[str, float] | None) -> tuple[float, np.ndarray | None, _Problem]:
    """The linearised problem's least peak effort in ``tf``, its least-peak input
    (:func:`robust_planner.dynamics.linear.min_peak_input`) and the problem it was solved for (its conditions
    analysed at ``tf``)."""
    x0, xf, params = check_request(model, start, goal, tf, robust, None, parameters, DEFAULT_NU)
    prob = _setup(model, x0, xf, tf, robust, None, params, DEFAULT_NU, DEFAULT_TOL, DEFAULT_GOAL_TOL, 1000)
    need, U = min_peak_input(prob.lin_goal, prob.z0, prob.zf, prob.report.keep, tf, model.effort_indices)
    return need, U, prob


def _linear_minimum_time(model: Model, start: npt.ArrayLike, goal: npt.ArrayLike, effort_limit: float,
                         robust: tuple[str, ...], parameters: Mapping[str, float] | None,
                         at_max: tuple[float, np.ndarray | None, _Problem], resolution: float,
                         t_max: float) -> tuple[float, np.ndarray | None, _Problem]:
    """The shortest ``tf`` at which the linearised problem's least peak effort is within the limit, with
    the least-peak input there and the problem it was solved for (:func:`_least_peak_input`).

    The one duration search (:func:`robust_planner.methods.search.shortest`) on linear programs: the bracket is
    ``t_max`` (passing; ``at_max`` is :func:`_least_peak_input` there) and the duration the rigid body's scaling ``gamma ~
    tf^-2`` suggests (taken as failing when it does), split where ``log gamma`` interpolated in
    ``log tf`` meets the limit (regula falsi on the log-log curve: a few programs, ms each), to 0.2 %.
    """
    peaks: dict[float, tuple[float, np.ndarray | None, _Problem]] = {t_max: at_max}
    need_at_max = at_max[0]

    def need(tf: float) -> float:
        if tf not in peaks:
            peaks[tf] = _least_peak_input(model, start, goal, tf, robust, parameters)
        return peaks[tf][0]

    def probe(tf: float) -> tuple[bool, float]:
        return need(tf) <= effort_limit, need(tf)

    def split(lo: float, lo_need: float | None, hi: float, hi_need: float) -> float:
        return log_crossing(lo, lo_need, hi, hi_need, effort_limit, log_time=True)

    guess = t_max * math.sqrt(need_at_max / effort_limit) if need_at_max > 0 else t_max
    guess = min(t_max, max(guess, resolution))
    if guess >= t_max or need(guess) <= effort_limit:  # no failing end yet: halve down from the pass
        found = shortest(probe, guess, max(resolution, 2e-3 * guess), t_max, grow=1.5, split=split)
    else:
        estimate = split(guess, need(guess), t_max, need_at_max)
        found = shortest(probe, t_max, max(resolution, 2e-3 * estimate), t_max, lo=guess, lo_value=need(guess),
                         split=split)
    T = float(found.duration if found.duration is not None else t_max)
    return T, peaks[T][1], peaks[T][2]


def _switching_plan(model: Model, start: npt.ArrayLike, goal: npt.ArrayLike, effort_limit: float,
                    robust: tuple[str, ...], parameters: Mapping[str, float] | None, lp_duration: float,
                    U: np.ndarray | None, prob: _Problem, nu: float, goal_tol: float, t_start: float,
                    at_max: tuple[float, np.ndarray | None, _Problem], t_max: float
                    ) -> tuple[PlanResult | None, str]:
    """The minimum-time bang-bang plan (:mod:`robust_planner.methods.mintime`) from the linearised problem's
    least-peak input ``U`` at ``lp_duration`` and the problem it was solved for (``prob``, of
    :func:`_linear_minimum_time`; ``at_max``: the least peak in ``t_max``, for the brackets at other
    limits); ``(None, why)`` when that method does not deliver."""
    from . import mintime

    x0, xf, params = check_request(model, start, goal, lp_duration, robust, effort_limit, parameters, nu)
    if U is None:
        return None, "the linearised problem has no least-peak input"
    if len(model.effort_inputs) > 1:
        return None, f"the switching-time method handles one effort input, {model.name!r} has {len(model.effort_inputs)}"

    def attempt(gamma: float, arcs: tuple[Sequence[int], np.ndarray] | None) -> mintime.MinTimeOutcome:
        """The switching-time plan at the limit ``gamma``, from ``arcs`` or the LP's structure there."""
        T, inp = lp_duration, U[:, model.effort_index]
        if arcs is None and gamma != effort_limit:
            T = _linear_minimum_time(model, start, goal, gamma, robust, parameters, at_max, 1e-3, t_max)[0]
            lp_u = min_peak_input(prob.lin_goal, prob.z0, prob.zf, prob.report.keep, T, model.effort_index)[1]
            if lp_u is None:
                return mintime.MinTimeOutcome(False, f"no least-peak input at the limit {gamma:g}")
            inp = lp_u[:, model.effort_index]
        return mintime.solve(model, robust, prob.z0, prob.zf, prob.report.keep, params, gamma, inp, T,
                             goal_tol=goal_tol, arcs=arcs)

    try:
        out = mintime.continued(attempt, effort_limit)
    except (RuntimeError, np.linalg.LinAlgError, FloatingPointError, OverflowError, ValueError) as exc:
        return None, f"{type(exc).__name__}: {exc}"
    if not out.success or out.trajectory is None or out.z_end is None or out.z_peak is None:
        return None, out.message
    report = confirm_conditions(prob.report, out.z_end, prob.zf, z_scale=_block_scale(prob.base, out.z_peak[:, None]))
    if out.goal_error > goal_tol:
        return None, f"the switching-time plan misses the goal by {out.goal_error:.3g}"
    not_imposed = tuple(_not_imposed(prob.base, report.keep))
    T = out.duration
    res = PlanResult(True, STATUS_SUCCESS, out.message + (f"; {report.summary()}" if report.dropped else ""),
                     model, params, robust, x0, xf, T, effort_limit, nu, cost=0.5 * effort_limit ** 2 * T,
                     peak_effort=effort_limit, mesh_size=len(out.signs), goal_error=out.goal_error,
                     max_bc_residual=out.end_error, conditions=report, not_imposed=not_imposed,
                     warnings=tuple(f"robustness to {label} was not added: none of its end conditions could be "
                                    "imposed (each is implied by the others or out of reach of the input)"
                                    for label in not_imposed),
                     trajectory=out.trajectory)
    return res, ""


def shortest_duration(
    model: Model,
    start: npt.ArrayLike,
    goal: npt.ArrayLike,
    effort_limit: float,
    robust: Sequence[str] = (),
    parameters: Mapping[str, float] | None = None,
    resolution: float = 1e-3,
    t_max: float = 60.0,
    limits: "JointLimits | None" = None,
    **kwargs: Any,
) -> PlanResult:
    """Shortest ``tf`` whose plan meets the limit and the goal: the minimum time.

    With state limits (``limits``, :mod:`robust_planner.methods.limits`) step 1 brackets the minimum time from
    below and :func:`robust_planner.methods.limited.shortest_limited` searches the limited plans from there.

    1. The linearised problem's least peak effort falls with ``tf``; a limit it cannot meet even at
       ``t_max`` is refused at once (:class:`InfeasibleError`), and where it meets the limit (linear
       programs, :func:`robust_planner.dynamics.linear.min_peak_effort`, by the one duration search) brackets
       the minimum time and gives the switching structure of its bang-bang input.
    2. At the minimum time the input is bang-bang: its switching times are optimised on the nonlinear
       augmented plant (:mod:`robust_planner.methods.mintime`: IPOPT on RK4, defect correction by DOP853,
       Pontryagin's switching-function check). That plan is returned: ``trajectory`` holds its input
       (knots doubled at the switches), ``mesh_size`` its arcs, ``cost = gamma^2 tf / 2``.
    3. Where that method declines (several inputs, a structure it cannot correct), the collocation
       search: from 0.95 of the linear estimate, grown by 2 % steps, bisected to ``resolution``; each
       probe warm-started from the nearest feasible plan and solved loosely (``SEARCH_TOL``, at most
       ``SEARCH_MAX_NODES`` nodes), the shortest feasible duration then solved at full accuracy
       (stepping up by ``resolution`` if needed).

    ``solve_time_s`` is the time of the whole search.

    Raises
    ------
    InfeasibleError
        When no feasible plan exists below ``t_max``.
    """
    if effort_limit is None or not (math.isfinite(effort_limit) and effort_limit > 0):
        raise PlanInputError("duration auto needs a finite effort limit > 0")
    robust = tuple(robust)
    t_search = time.perf_counter()
    if worst_case_terms(parse_terms(model, robust)):
        raise PlanInputError("duration auto is not defined for worst-case terms (NAME=LO:HI): the worst case "
                             "falls as the move lengthens; ask spec mode for the shortest move meeting a bound "
                             "(--spec-param, --spec-range, --spec-max-energy with --duration auto)")

    search_kw = dict(kwargs)
    search_kw.update(tol=max(kwargs.get("tol", DEFAULT_TOL), SEARCH_TOL), goal_tol=SEARCH_GOAL_TOL,
                     max_nodes=min(kwargs.get("max_nodes", 20000), SEARCH_MAX_NODES))

    warm: list[PlanResult | None] = [None]  # the last passing probe: each next one starts from it

    def probe(tf: float) -> tuple[bool, PlanResult]:
        """Loose feasibility probe; the answer is re-solved at full accuracy at the end."""
        res = plan(model, start, goal, tf, robust, effort_limit, parameters, guess=warm[0], **search_kw)
        if res.success:
            warm[0] = res
        return res.success, res

    def final(best: PlanResult) -> PlanResult:
        def accurate(tf: float) -> tuple[bool, PlanResult]:
            res = plan(model, start, goal, tf, robust, effort_limit, parameters, guess=best, **kwargs)
            return res.success, res

        return step_up(accurate, best.duration, resolution)[1]

    # The linearised problem's least peak effort falls with tf: where it meets the limit is close to the
    # minimum time (within a few per cent here), found by bisection on linear programs (ms each).
    at_max = _least_peak_input(model, start, goal, t_max, robust, parameters)
    need = at_max[0]
    if need > effort_limit * (1 + FEASIBILITY_MARGIN):
        raise InfeasibleError(f"no plan meets effort limit {effort_limit:g} within {t_max:g} s: the linearised "
                              f"plant needs |u| up to {need:.4g} even in {t_max:g} s")
    hi_t, lp_input, lp_prob = _linear_minimum_time(model, start, goal, effort_limit, robust, parameters, at_max,
                                                   resolution, t_max)
    hi = max(resolution, round(hi_t, 6))
    if limits is not None and limits.limits:
        from .limited import shortest_limited

        x0, xf, params = check_request(model, start, goal, hi, robust, effort_limit, parameters, DEFAULT_NU)
        template = PlanResult(False, STATUS_NOT_CONVERGED, "", model, params, robust, x0, xf, hi, effort_limit,
                              kwargs.get("nu", DEFAULT_NU), limits=limits)
        return replace(shortest_limited(template, hi_t, resolution, t_max), solve_time_s=time.perf_counter() - t_search)
    if _at_rest(lp_prob, t_search) is not None:  # nothing to move: the zero-effort plan, as short as allowed
        rest = plan(model, start, goal, resolution, robust, effort_limit, parameters, **kwargs)
        return replace(rest, solve_time_s=time.perf_counter() - t_search)
    # near the minimum time the input is bang-bang: its switching times, from the LP's structure
    fast, why = _switching_plan(model, start, goal, effort_limit, robust, parameters, hi_t, lp_input, lp_prob,
                                kwargs.get("nu", DEFAULT_NU), kwargs.get("goal_tol", DEFAULT_GOAL_TOL), t_search,
                                at_max, t_max)
    if fast is not None:
        fast = replace(fast, solve_time_s=time.perf_counter() - t_search)
        if limits is not None:
            from .limited import with_use

            fast = with_use(fast, limits)
        return fast
    # below 0.95 of the linear estimate a probe is taken to fail (the nonlinear plants here need within 2 %)
    found = shortest(probe, hi, resolution, t_max, grow=1.02, lo=round(0.95 * hi, 6))
    if found.value is None:
        raise InfeasibleError(f"no plan meets effort limit {effort_limit:g} within {t_max:g} s")
    best = final(found.value)
    # the time of the whole search, not only of its last solve
    return replace(best, solve_time_s=time.perf_counter() - t_search,
                   message=f"{best.message} (by the collocation search; switching times: {why})")
