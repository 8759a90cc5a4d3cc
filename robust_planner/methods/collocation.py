"""Collocation: the two-point boundary value problem of Pontryagin's principle and its solution.

The canonical system of :mod:`robust_planner.dynamics.pmp` is solved on the normalised
time ``tau = t / tf`` in ``[0, 1]`` with :func:`robust_planner.methods.bvp.solve` (solve_bvp's method, the
Newton matrix factored block by block, :mod:`robust_planner.methods.abd`) and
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

import time
import warnings
from bisect import bisect_right
from dataclasses import dataclass, replace
from typing import Any, Callable, Sequence

import numpy as np
from scipy.integrate import solve_ivp

from ..dynamics.boundary import ConditionReport, analyse_conditions, confirm_conditions
from ..dynamics.linear import gramian, linearize, lq_solution, min_peak_effort
from ..dynamics.pmp import PMPSystem, derive, nominal
from ..dynamics.sensitivity import parse_terms
from ..dynamics.simulation import ATOL, RTOL, simulate_input
from ..models.base import Model
from ..util import timing
from .effort import EffortLimit, controls, reference, shares, text as effort_text
from .request import CheckedRequest
from .result import CollocationDetails, DirectDetails, Plan, Reason, Status, outcome
from .direct import augmented_plan, copies_plan
from . import bvp, warm

__all__ = ["solve", "setup", "at_rest", "validate", "Problem", "COARSE_TOL", "FEASIBILITY_MARGIN",
           "FEASIBILITY_INTERVALS"]

COARSE_TOL = 1e-3
"""Tolerance of the first, loose solve that locates the switching times."""
FEASIBILITY_MARGIN = 0.3
"""A request is refused at once when its linearised problem needs a peak effort above
``(1 + FEASIBILITY_MARGIN)`` times the limit (:func:`robust_planner.dynamics.linear.min_peak_effort`): the
nonlinear plants here need within a few per cent of the linear peak, and near the minimum time the
peak changes by 30 % for a few per cent of the duration."""
FEASIBILITY_INTERVALS = 60
"""Input intervals of that check (a few ms; the coarser input only raises the peak it finds)."""


def solve(req: CheckedRequest) -> Plan:
    """The collocation plan of a checked request without joint limits or worst-case terms.

    A pipeline of named steps: derive and analyse the end conditions (:func:`setup`), answer a trivial
    request (:func:`at_rest`) or one far out of reach (:func:`_out_of_reach`), guess (:func:`_initial_guess`),
    solve with continuation in ``nu`` (:func:`_continue`), validate by re-simulation (:func:`_validated`).
    Without a ``guess``, the last plan of the same problem class in this process (:mod:`.warm`) is tried
    first (:func:`_warm`: one solve on its mesh), unless ``options.warm_start`` is off. Only plans of the cold
    path are remembered: a warm solve never removes nodes, and warm plans remembered in turn would grow the
    class's mesh request after request.
    Plant copies whose boundary value problem does not converge are planned by the direct method
    (:func:`_direct_fallback`). Never raises for a numerical failure: the plan says why it failed.
    """
    try:
        prob = setup(req)
        res = at_rest(prob, req.t_start) or _out_of_reach(prob, req.t_start)
        if res is None and req.guess is None and req.options.warm_start:
            res = _warm(prob, req.t_start)
            if res is not None:  # not remembered: the class keeps a plan on a mesh of its own cold path
                return res
        if res is None:
            res = _cold(prob, req)
            warm.STORE.remember(res)
        if res.reason is Reason.BVP_DIVERGED and req.guess is None and not _copies(res):
            res = _along_the_move(req, res)
        if res.reason is Reason.BVP_DIVERGED:
            return _direct_fallback(res, req.goal_tol, req.t_start)
        return res
    except (np.linalg.LinAlgError, FloatingPointError, OverflowError, ZeroDivisionError, ValueError) as exc:
        # the request passed its checks, yet the numbers broke down (extreme parameters): a failed plan
        return outcome(req, Status.NOT_CONVERGED, f"numerical failure: {type(exc).__name__}: {exc}",
                       solve_time_s=time.perf_counter() - req.t_start)


def _cold(prob: Problem, req: CheckedRequest) -> Plan:
    """Guess (the request's guess, else the linearised problem's solution), solve, validate."""
    tau, y_guess = _initial_guess(prob, req.guess)
    system, sol, continuation = _continue(prob, tau, y_guess)
    return _validated(prob, system, sol, continuation, req.t_start)


MOVE_STEP = 0.25
"""First step of the continuation in the move (:func:`_along_the_move`), as a fraction of it."""
MOVE_HALVINGS = 3
"""Times a failed step of that continuation may be halved before it gives up."""


def _copies(res: Plan) -> bool:
    """The request has plant copies (``p@v``): the direct method meets every copy's end state, where collocation
    from a continued guess would drop the conditions the linearised copies cannot tell apart."""
    return any(t.kind == "copy" for t in parse_terms(res.model, res.robust_terms))


def _along_the_move(req: CheckedRequest, failed: Plan) -> Plan:
    """Continuation in the move: where the linearised guess is too far from the plan (a long move of a model
    whose inertia depends on the configuration: the flexible-forearm arm's 0.5 rad), the goals
    ``x0 + s (xf - x0)`` for ``s`` = 1/4, 1/2, ... 1, each solved from the plan of the last (its costates and
    mesh). Not for plant copies (:func:`_copies`: the direct method plans them). A step that fails is halved,
    at most :data:`MOVE_HALVINGS` times in all. The intermediate goals need not be rest states: each is a
    boundary value problem of its own. Returns the plan at ``s = 1`` (its message says it was continued), else
    ``failed``."""
    s, step, halvings, last = 0.0, MOVE_STEP, 0, None
    while s < 1.0:
        target = min(1.0, s + step)
        goal = req.xf if target == 1.0 else req.x0 + target * (req.xf - req.x0)
        sub = replace(req, xf=goal, request=req.request.with_options(guess=last))
        prob = setup(sub)
        res = at_rest(prob, sub.t_start) or _cold(prob, sub)
        if res.success:
            s, last = target, res
            continue
        halvings += 1
        if res.reason is not Reason.BVP_DIVERGED or halvings > MOVE_HALVINGS:
            return failed
        step /= 2
    assert last is not None
    return replace(last, message=f"{last.message} (continued along the move: the linearised guess had failed)",
                   solve_time_s=time.perf_counter() - req.t_start)


@dataclass(frozen=True)
class Problem:
    """A checked request with its derived system and analysed end conditions: the pipeline's input."""

    model: Model
    x0: np.ndarray
    xf: np.ndarray
    tf: float
    robust: tuple[str, ...]
    effort_limit: EffortLimit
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

    def result(self, status: Status, message: str, **fields: Any) -> Plan:
        """A plan of this problem (``success`` when ``status`` is :attr:`Status.SUCCESS`)."""
        return Plan(success=status is Status.SUCCESS, status=status, message=message, model=self.model,
                    parameters=self.params, robust_terms=self.robust, start=self.x0, goal=self.xf, duration=self.tf,
                    effort_limit=self.effort_limit, nu=self.nu, **fields)


def setup(req: CheckedRequest) -> Problem:
    """Derive the augmented system and decide which end conditions to impose (independent, reachable)."""
    model, x0, xf, duration = req.model, req.x0, req.xf, req.duration
    p = np.array([req.params[nm] for nm in model.param_names])
    base = derive(model, req.robust, constrained=req.effort_limit is not None)
    z0, zf = base.aug.initial(x0), base.aug.target(xf)
    lin_goal = linearize(base, zf, p)
    report = analyse_conditions([gramian(lin_goal, duration)],
                                _free_motion(base, z0, p, float(duration)), zf, base.aug.z_names)
    return Problem(model, x0, xf, float(duration), req.robust, req.effort_limit, req.params, p, req.nu,
                   req.options.tol, req.goal_tol, req.options.max_nodes, base, z0, zf, lin_goal, report)


def at_rest(prob: Problem, t_start: float) -> Plan | None:
    """The zero-effort plan when the start is the goal and at rest; None otherwise."""
    at_rest = np.allclose(prob.base.F(prob.z0, np.zeros(len(prob.model.inputs)), prob.p), 0.0, atol=1e-14)
    if not (np.array_equal(prob.x0, prob.xf) and at_rest):
        return None
    return prob.result(Status.SUCCESS, "start equals goal: zero-effort plan", cost=0.0, peak_effort=0.0,
                       goal_error=0.0, max_bc_residual=0.0, details=CollocationDetails(max_rms_residual=0.0),
                       conditions=ConditionReport(np.ones(prob.N, bool)), solve_time_s=time.perf_counter() - t_start)


def _out_of_reach(prob: Problem, t_start: float) -> Plan | None:
    """A failed plan, at once, when the limit is far below what the linearised problem needs; else None."""
    if prob.effort_limit is None:
        return None
    model, limit = prob.model, prob.effort_limit
    need = min_peak_effort(prob.lin_goal, prob.z0, prob.zf, prob.report.keep, prob.tf,
                           dict(zip(model.effort_indices, shares(model, limit))), intervals=FEASIBILITY_INTERVALS)
    if need <= reference(limit) * (1 + FEASIBILITY_MARGIN):
        return None
    if isinstance(limit, tuple):  # one bound per input: the need as a multiple of them
        what = f"{need / reference(limit):.4g} times the effort limits ({effort_text(model, limit)})"
    else:
        what = f"|{model.effort_label}| up to {need:.4g}, far above the effort limit {limit:g}"
    return prob.result(Status.NOT_CONVERGED,
                       f"infeasible: in {prob.tf:g} s the end conditions need {what} on the linearised plant; "
                       "give a longer duration or a larger limit", solve_time_s=time.perf_counter() - t_start,
                       conditions=prob.report)


def _initial_guess(prob: Problem, guess: Plan | None) -> tuple[np.ndarray, np.ndarray]:
    """``(tau, y)``: a previous plan rescaled to this duration, else the linearised problem's exact solution."""
    if guess is not None and guess.sol is not None and guess.system.N == prob.N:
        tau = guess.mesh if guess.mesh is not None else np.linspace(0.0, 1.0, 41)
        y = guess.sol(tau).copy()
        y[prob.N:] *= (guess.duration / prob.tf) ** 2  # costates scale like effort ~ 1/tf^2
        return tau, y
    tau = np.linspace(0.0, 1.0, 41)
    return tau, lq_solution(prob.lin_goal, prob.z0, prob.zf, prob.report.keep, prob.tf, tau.size)


WARM_NODES = 2.0
"""A warm solve may grow its mesh to this many times the previous plan's (then the cold path takes over)."""


def _warm(prob: Problem, t_start: float) -> Plan | None:
    """The plan solved from the last plan of this problem class (:data:`.warm.STORE`), rescaled to this
    duration: one solve at ``tol`` on its mesh, without the coarse stage or the continuation in ``nu``. None
    (the cold path) when there is none, or when it does not converge or give a validated plan."""
    limited = prob.effort_limit is not None
    guess = warm.STORE.recall(prob.model, prob.robust, limited, prob.nu)
    if guess is None or guess.sol is None or guess.system.N != prob.N:
        return None
    tau, y = _initial_guess(prob, guess)
    system = derive(prob.model, prob.robust, constrained=True) if limited else prob.free
    c = controls(prob.model, prob.effort_limit, prob.nu)
    sol = _attempt(prob, system, c, tau, y, prob.tol, max_nodes=min(prob.max_nodes, int(WARM_NODES * tau.size)))
    if not sol.success:
        return None
    res = _validated(prob, system, sol, (prob.nu,) if limited else (), t_start)
    return res if res.success else None


def _attempt(prob: Problem, system: PMPSystem, c: np.ndarray, x_mesh: np.ndarray, y_mesh: np.ndarray,
             tol: float, max_nodes: int | None = None) -> Any:
    """One collocation solve (:func:`robust_planner.methods.bvp.solve`, solve_bvp's method with a banded Newton
    matrix) on ``tau`` in [0, 1] with analytic Jacobians; a :class:`_Failure` when it breaks."""
    tf, p = prob.tf, prob.p

    def fun(y: np.ndarray) -> np.ndarray:
        out = tf * system.rhs(y, p, c)
        if not np.all(np.isfinite(out)):
            raise FloatingPointError("the iterate left the domain (non-finite right-hand side)")
        return out

    def jac(y: np.ndarray) -> np.ndarray:
        return tf * system.jac(y, p, c)

    blocks = None
    if system.kernel is not None:
        def blocks(y: np.ndarray, y_middle: np.ndarray, h: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            out: tuple[np.ndarray, np.ndarray] = system.kernel.blocks(y, y_middle, p, c, tf, h)
            return out

    fns = bvp.BVPFunctions(fun, jac, prob.bc, prob.bc_jac, n_a=prob.N, blocks=blocks)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        try:
            return bvp.solve(fns, x_mesh, y_mesh, tol=tol, max_nodes=max_nodes or prob.max_nodes, bc_tol=tol)
        except (np.linalg.LinAlgError, ValueError, FloatingPointError, MemoryError) as exc:
            return _Failure(str(exc))


def _staged(prob: Problem, system: PMPSystem, c: np.ndarray, x_mesh: np.ndarray, y_mesh: np.ndarray) -> Any:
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


def _continue(prob: Problem, tau: np.ndarray, y_guess: np.ndarray) -> tuple[PMPSystem, Any, tuple[float, ...]]:
    """Solve; with an effort limit, directly or else by continuation from the unconstrained solution,
    ``nu`` from 1e-1 down to the target. Returns the system solved, solve_bvp's result, the ``nu`` ladder."""
    if prob.effort_limit is None:
        return prob.free, _staged(prob, prob.free, controls(prob.model, None, prob.nu), tau, y_guess), ()
    system = derive(prob.model, prob.robust, constrained=True)
    c = controls(prob.model, prob.effort_limit, prob.nu)
    sol = _staged(prob, system, c, tau, y_guess)
    if sol.success:
        return system, sol, (prob.nu,)
    loose = max(prob.tol, COARSE_TOL)
    step = _attempt(prob, prob.free, controls(prob.model, None, prob.nu), tau, y_guess, loose)
    ladder: list[float] = []
    for nu_k in (v for v in (1e-1, 1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8) if v > prob.nu):
        if not step.success:
            break
        step = _attempt(prob, system, controls(prob.model, prob.effort_limit, nu_k), step.x, step.y, loose)
        ladder.append(nu_k)
    if not step.success:
        return system, step, tuple(ladder)
    return system, _staged(prob, system, c, step.x, step.y), tuple(ladder) + (prob.nu,)


def _validated(prob: Problem, system: PMPSystem, sol: Any, continuation: tuple[float, ...],
               t_start: float) -> Plan:
    """The result: its end conditions confirmed, cost and peak on a fine grid, and validation by re-simulation
    (timed as the ``validation`` phase, :mod:`robust_planner.util.timing`)."""
    with timing.phase("validation"):
        return _checked_result(prob, system, sol, continuation, t_start)


def _checked_result(prob: Problem, system: PMPSystem, sol: Any, continuation: tuple[float, ...],
                    t_start: float) -> Plan:
    if not sol.success:
        return prob.result(Status.NOT_CONVERGED, f"boundary value problem did not converge "
                           f"({sol.message.rstrip('.')})" + _hint(prob.model, prob.effort_limit), conditions=prob.report,
                           details=CollocationDetails(continuation=continuation),
                           solve_time_s=time.perf_counter() - t_start,
                           reason=Reason.BVP_DIVERGED)
    N = prob.N
    report = confirm_conditions(prob.report, sol.y[:N, -1], prob.zf, z_scale=_block_scale(prob.base, sol.y[:N]))
    not_imposed = tuple(_not_imposed(prob.base, report.keep))
    details = CollocationDetails(sol.sol, sol.x, continuation, float(np.max(sol.rms_residuals)))
    provisional = prob.result(Status.VALIDATION_FAILED, "", conditions=report, details=details)
    tt = np.linspace(0.0, prob.tf, 20001)
    u = provisional.inputs(tt)
    goal_error = validate(provisional)
    ok = goal_error <= prob.goal_tol
    if ok:
        message = "converged and validated on the nominal model" + (f"; {report.summary()}" if report.dropped else "")
    else:
        message = (f"the plan misses the goal on the nominal model by {goal_error:.3g} (tolerance {prob.goal_tol:g})"
                   + _hint(prob.model, prob.effort_limit))
    return replace(
        provisional, success=ok, status=Status.SUCCESS if ok else Status.VALIDATION_FAILED, message=message,
        not_imposed=not_imposed, warnings=not_added(not_imposed),
        mesh_size=int(sol.x.size), max_bc_residual=float(np.max(np.abs(prob.bc(sol.y[:, 0], sol.y[:, -1])))),
        cost=float(_simpson(prob.model.cost_density(u), tt)),
        peak_effort=float(np.max(np.abs(u[:, list(prob.model.effort_indices)]))), goal_error=goal_error,
        solve_time_s=time.perf_counter() - t_start)


def not_added(labels: Sequence[str]) -> tuple[str, ...]:
    """The warning of each robustness term none of whose end conditions could be imposed."""
    return tuple(f"robustness to {label} was not added: none of its end conditions could be imposed (each is "
                 "implied by the others or out of reach of the input)" for label in labels)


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


def _hint(model: Model, effort_limit: EffortLimit) -> str:
    if effort_limit is not None:
        return f"; the effort limit {effort_text(model, effort_limit)} may be too small for this duration"
    return ""


def _simpson(values: np.ndarray, t: np.ndarray) -> float:
    """Simpson's rule on a uniform odd-sized grid (exact for cubics)."""
    h = t[1] - t[0]
    return float(h / 3 * (values[0] + values[-1] + 4 * values[1:-1:2].sum() + 2 * values[2:-1:2].sum()))


def _free_motion(system: PMPSystem, z0: np.ndarray, p: np.ndarray, tf: float) -> np.ndarray:
    """``z(tf)`` of the augmented system with zero input from ``z0``."""
    if system.kernel is not None:
        return np.asarray(system.kernel.free_motion(z0, p, tf, (1e-10, 1e-12)))
    u0 = np.zeros(len(system.aug.model.inputs))
    sol = solve_ivp(lambda _t, z: system.F(z, u0, p), (0.0, tf), z0, method="DOP853", rtol=1e-10, atol=1e-12)
    return np.asarray(sol.y[:, -1], dtype=float)


def validate(res: Plan, compiled: bool = True) -> float:
    """Re-integrate the plan's input on the nominal model; ``max |x(tf) - goal|``.

    The input ``u*(y(t))`` is evaluated from the collocation solution at each
    integrator stage; the nominal model is integrated independently of the
    collocation equations (DOP853, rtol 1e-11, atol 1e-13), in compiled code when the system has its
    kernel and ``compiled`` (:mod:`robust_planner.dynamics.kernel`: the same steps), else in Python.
    """
    p, c = res._p(), res._c()
    assert res.sol is not None
    control, tf = res.system.control, res.duration
    kernel = res.system.kernel if compiled else None
    spline = kernel.spline_of(res.sol) if kernel is not None else None
    if kernel is not None and spline is not None:
        z_end = kernel.validate(res.start, p, c, spline, tf, (RTOL, ATOL))
        return float(np.max(np.abs(z_end - res.goal)))
    dyn = nominal(res.model)
    y_at = _point_evaluator(res.sol)

    def u_of_t(t: float) -> np.ndarray:
        return np.asarray(control(y_at(t / tf), p, c), dtype=float).reshape(-1)

    z_end, _, _ = simulate_input(dyn.F, res.start, u_of_t, p, (0.0, tf))
    return float(np.max(np.abs(z_end - res.goal)))


def _point_evaluator(sol: Callable[[np.ndarray], np.ndarray]) -> Callable[[float], np.ndarray]:
    """``y(tau)`` at one point, shape (2N,): Horner on the pieces of a piecewise polynomial (solve_bvp's
    cubic, a scipy ``PPoly``: the same values as ``sol``, without its per-call array handling)."""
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


def _direct_fallback(failed: Plan, goal_tol: float, t_start: float) -> Plan:
    """Robust terms without an effort limit whose boundary value problem failed: the direct method.

    (:mod:`robust_planner.methods.direct`): plant copies as copies (:func:`copies_plan`), sensitivity terms
    (first, second order) as the augmented system's end conditions (:func:`augmented_plan`). ``failed`` is
    returned when the request is not of that kind or the direct method fails too.
    """
    terms = parse_terms(failed.model, failed.robust_terms)
    if failed.effort_limit is not None or not terms or any(t.kind not in ("copy", "first", "second") for t in terms):
        return failed
    if all(t.kind == "copy" for t in terms):
        copies = [{**failed.parameters, t.param: float(t.value or 0.0)} for t in terms]
        out = copies_plan(failed.model, failed.start, failed.goal, failed.duration, failed.parameters, copies,
                          goal_tol)
    else:
        out = augmented_plan(failed.model, failed.robust_terms, failed.start, failed.goal, failed.duration,
                             failed.parameters, goal_tol)
    if not out.success or out.trajectory is None:
        return replace(failed, message=f"{failed.message}; {out.message}",
                       solve_time_s=time.perf_counter() - t_start)
    return replace(failed, success=True, status=Status.SUCCESS,
                   message=f"{out.message}; the boundary value problem had failed: {failed.message}",
                   cost=out.cost, peak_effort=out.peak_effort, goal_error=out.goal_error, mesh_size=out.intervals,
                   details=DirectDetails(out.trajectory), solve_time_s=time.perf_counter() - t_start)
