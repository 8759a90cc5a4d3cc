"""Plans under joint limits, end to end: the request, the shortest feasible duration, the diagnosis.

:func:`plan_limited` is what :func:`robust_planner.methods.planning.plan` calls when a request carries state limits
(:mod:`robust_planner.methods.limits`). It sets up the problem of the request's kind, nominal or robust
(sensitivities, plant copies: the augmented plant and its imposed end conditions, as the collocation
method has them) or worst case (``NAME=LO:HI``: the plant copies over the range), solves it with the
limits as constraints (:mod:`robust_planner.methods.constrained`) and returns a :class:`~robust_planner.methods.result.Plan`.

:func:`shortest_limited` is ``--duration auto`` under limits: the one duration search
(:func:`robust_planner.methods.search.shortest`) on limited plans, from the effort limit's linear minimum time
(a lower bound: limits only lengthen a move). ``diagnose`` says why a fixed duration failed: which
limit binds (without it alone, a plan exists) and the shortest feasible duration; it sits in the facade
(:func:`robust_planner.methods.planning.diagnose`), which plans without each limit: this module calls nothing
above it.
"""
from __future__ import annotations

import math
import time
from dataclasses import replace

import numpy as np

from . import constrained, minimax
from ..errors import InfeasibleError
from .limits import JointLimits, Limit, limit_use
from ..models.base import Model
from .search import Bracket, shortest
from .collocation import at_rest, setup
from .request import DEFAULT_TOL, CheckedRequest, PlanOptions, check
from .result import DirectDetails, Plan, Status, WorstCaseDetails, outcome

__all__ = ["plan_limited", "with_use", "shortest_limited", "too_slow", "listed"]


def _worst_case(res: Plan | CheckedRequest) -> minimax.WorstCase | None:
    """The worst-case ranges of a request's robustness terms (None when it has none)."""
    return minimax.worst_case_of(res.model, res.robust if isinstance(res, CheckedRequest) else res.robust_terms)


def _problem(req: CheckedRequest, limits: JointLimits) -> constrained.LimitedProblem | Plan:
    """The limited problem of ``req`` (or the trivial plan when the start is the goal, at rest)."""
    wc = _worst_case(req)
    if wc is not None:
        minimax.check(req.model, wc, req.effort_limit, req.params)
        return constrained.LimitedProblem(req.model, req.x0, req.xf, req.duration, req.params, limits,
                                          req.effort_limit, None, wc, minimax.goal_tolerance(req.x0, req.xf))
    prob = setup(replace(req, request=req.request.with_options(tol=DEFAULT_TOL, max_nodes=1000)))
    trivial = at_rest(prob, req.t_start)
    if trivial is not None:
        return trivial
    aug = prob.base.aug
    return constrained.LimitedProblem(req.model, req.x0, req.xf, req.duration, req.params, limits,
                                      req.effort_limit, (aug.z, aug.F, prob.z0, prob.zf, prob.report.keep),
                                      None, req.goal_tol)


def too_short(req: CheckedRequest) -> Plan | None:
    """The infeasible result, at once, when a velocity limit cannot cover the move in ``req.duration`` (the
    change of its joint's position over its largest speed, :meth:`~robust_planner.methods.limits.Limit.shortest_move`);
    None otherwise."""
    assert req.limits is not None
    short = too_slow(req.limits, req.model, req.x0, req.xf, req.params, req.duration)
    if not short:
        return None
    bound, lim = max(short, key=lambda b: b[0])
    return outcome(req, Status.INFEASIBLE, f"no plan of {req.duration:g} s meets the limits: {lim.describe()} "
                   f"needs at least {bound:.4g} s for this move", limits=req.limits,
                   solve_time_s=time.perf_counter() - req.t_start)


def too_slow(limits: JointLimits, model: Model, x0: np.ndarray, xf: np.ndarray, params: dict[str, float],
              duration: float) -> list[tuple[float, Limit]]:
    """``(bound, limit)`` of every speed limit whose lower bound on the move's duration rules ``duration`` out."""
    bounds = ((lim.shortest_move(model, x0, xf, params), lim) for lim in limits.limits)
    return [(b, lim) for b, lim in bounds if b >= duration]


def plan_limited(req: CheckedRequest) -> Plan:
    """The plan of ``req`` (which has state limits) by the limited direct method; never raises for a failed solve."""
    assert req.limits is not None
    short = too_short(req)
    if short is not None:
        return short
    prob = _problem(req, req.limits)
    if isinstance(prob, Plan):
        return with_use(prob, req.limits)
    warm = req.guess.trajectory if req.guess is not None else None
    return _plan_of(req, constrained.solve(prob, warm))


def _plan_of(req: CheckedRequest, out: constrained.LimitedOutcome) -> Plan:
    """The plan of ``req`` the limited direct method's outcome ``out`` gives (a failure says why)."""
    assert req.limits is not None
    base = outcome(req, Status.NOT_CONVERGED, out.message, mesh_size=out.intervals, limits=req.limits,
                   solve_time_s=time.perf_counter() - req.t_start)
    if out.trajectory is None:
        if out.infeasible:
            return replace(base, status=Status.INFEASIBLE,
                           message=f"no plan of {req.duration:g} s meets the limits ({listed(req.limits)}) and the "
                                   f"end conditions ({out.message})")
        return base
    v = out.validation
    return replace(base, success=out.success, status=Status.SUCCESS if out.success else Status.VALIDATION_FAILED,
                   cost=out.cost, peak_effort=out.peak_effort, goal_error=out.goal_error,
                   max_bc_residual=out.end_error, limit_use=out.use,
                   details=WorstCaseDetails(out.trajectory, v.worst_energy, tuple(v.worst_at.items()),
                                            v.unseen_goal_error) if v else DirectDetails(out.trajectory))


FREE_TIME_START = 1.1
"""The free-time solve starts from this many times the largest lower bound of the duration."""


def _free_time(template: Plan, lower: float, t_max: float) -> Plan | None:
    """The shortest plan under the limits as one NLP with a free duration
    (:func:`~robust_planner.methods.constrained.solve_free_time`), between the larger of ``0.95 lower`` and
    the speed limits' bounds and ``t_max``: validated, or a plan that failed its validation (a limit broken
    between the NLP's points: the search by plans of fixed durations starts above its duration, from it);
    None (that search as it is) for a worst case, a move that is no move, or a solve that fails."""
    limits = template.limits
    if limits is None or _worst_case(template) is not None:
        return None
    req = _request(template, t_max)
    speed = max((lim.shortest_move(req.model, req.x0, req.xf, req.params) for lim in limits.limits), default=0.0)
    bound = max(0.95 * lower, speed)
    if not 0.0 < bound < t_max:
        return None
    req = _request(template, min(t_max, FREE_TIME_START * max(lower, speed)))
    prob = _problem(req, limits)
    if isinstance(prob, Plan):
        return None
    out = constrained.solve_free_time(prob, bound, t_max)
    if out.trajectory is None:
        return None
    return _plan_of(_request(template, float(out.trajectory.knots[-1])), out)


def listed(limits: JointLimits) -> str:
    return ", ".join(lim.describe() for lim in limits.limits)


def within_limits(res: Plan, limits: JointLimits) -> Plan | None:
    """``res`` (a successful plan solved without its state limits) with their use, when it keeps every one of
    them on the validation grid (the limits are inactive, so ``res`` is the limited problem's optimum too; a
    worst-case plan must keep them on every plant of its range, re-simulated); None when it breaks one."""
    used = with_use(res, limits)
    wc = _worst_case(res)
    if wc is not None:
        if res.trajectory is None:
            return None
        traj = res.trajectory
        on_range = constrained.range_use(res.model, res.start, res.parameters, wc, limits, res.effort_limit,
                                         (traj.knots, traj.u))
        used = replace(used, limit_use=constrained._worst_use(used.limit_use, [u for _, u in on_range]))
    if any(u.use > 1.0 for u in used.limit_use if not u.label.endswith(" effort")):
        return None
    return replace(used, message=f"{used.message}; the joint limits are not active (peak use "
                                 f"{max(u.use for u in used.limit_use):.3g}): the plan without them meets them")


def with_use(res: Plan, limits: JointLimits) -> Plan:
    """``res`` with the peak use of ``limits`` (and of its effort limit) on a 1 ms grid of the plan."""
    if res.trajectory is not None:
        _, x, u, du = constrained.grid_samples(res.trajectory)
    else:
        t = np.linspace(0.0, res.duration, max(2, int(math.ceil(res.duration / 1e-3)) + 1))
        x, u = res.states(t), res.inputs(t)
        du = np.gradient(u, t, axis=0)
    p = np.array([res.parameters[nm] for nm in res.model.param_names])
    return replace(res, limits=limits, limit_use=limit_use(res.model, limits, x, u, du, p, res.effort_limit))


def _request(res: Plan, duration: float, guess: Plan | None = None) -> CheckedRequest:
    """The request of ``res`` at ``duration``, warm-started from ``guess``."""
    return check(res.as_request(duration=duration, options=PlanOptions(nu=res.nu, guess=guess)))


def shortest_limited(template: Plan, lower: float, resolution: float, t_max: float) -> Plan:
    """The shortest duration whose limited plan succeeds (``template``: the request as a plan; ``lower``
    (s) a duration no plan meets, e.g. the effort limit's linear minimum time).

    Raises :class:`InfeasibleError` when no plan up to ``t_max`` meets the limits.
    """
    t0 = time.perf_counter()
    fast = _free_time(template, lower, t_max)
    if fast is not None and fast.success:
        return replace(fast, solve_time_s=time.perf_counter() - t0,
                       message=f"{fast.message} (the shortest duration under the limits: one free-time solve)")
    warm: list[Plan | None] = [fast]  # a free-time plan that broke a limit between its points: a guess, and a floor

    def probe(tf: float) -> tuple[bool, Plan]:
        res = plan_limited(_request(template, tf, warm[0]))
        if res.success:
            warm[0] = res
        return res.success, res

    lo = max(resolution, round(0.95 * lower, 6), round(fast.duration, 6) if fast is not None else 0.0)
    first = 1.01 if fast is not None else 1.05  # above a free-time floor, the limit was broken by little
    found = shortest(probe, max(lo * first, lo + resolution), Bracket(resolution, t_max, grow=1.05, snap=lambda t: round(t, 6)), lo=lo)
    if found.value is None:
        raise InfeasibleError(f"no plan up to {t_max:g} s meets the limits ({listed(template.limits or JointLimits())})")
    best = found.value
    return replace(best, solve_time_s=time.perf_counter() - t0,
                   message=f"{best.message} (shortest feasible duration under the limits, to {resolution:g} s, "
                           f"{found.probes} plans)")
