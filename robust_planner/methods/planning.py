"""The one planning interface: ``plan(request) -> Plan``, whichever method the request needs.

.. math:: \\min_u \\tfrac12 \\int_0^{t_f} \\sum_i r_i u_i^2 \\,dt,\\quad x(0)=x_0,\\ x(t_f)=x_f,
          \\ S(0)=S(t_f)=0,\\ |u_e| \\le \\gamma

The method follows from the request (:class:`~robust_planner.methods.request.PlanRequest`):

============================================  ==============================================================
request                                       method
============================================  ==============================================================
``duration="auto"``                           the minimum-time search (:mod:`~robust_planner.methods.duration`)
joint limits that the free optimum breaks     the limited direct method (:mod:`~robust_planner.methods.limited`)
worst-case terms (``k=0.7:1.3``)              the minimax method (:mod:`~robust_planner.methods.minimax`)
anything else                                 collocation (:mod:`~robust_planner.methods.collocation`), plant
                                              copies falling back to the direct method
============================================  ==============================================================

Every plan is validated by re-simulation; a failed one says why (``success``, ``status``, ``reason``,
``message``) and is never to be published.
"""
from __future__ import annotations

from dataclasses import replace

from ..dynamics.sensitivity import parse_terms, worst_case_terms
from . import collocation
from .duration import shortest_duration
from ..errors import InfeasibleError
from ..util import timing
from .request import (AUTO, DEFAULT_GOAL_TOL, DEFAULT_NU, DEFAULT_TOL, CheckedRequest, PlanOptions, PlanRequest,
                      check)
from .result import Plan, Reason, Status

__all__ = ["plan", "solve_checked", "diagnose", "PlanRequest", "PlanOptions", "Plan", "Status", "Reason", "AUTO",
           "DEFAULT_TOL", "DEFAULT_NU", "DEFAULT_GOAL_TOL"]


def plan(request: PlanRequest) -> Plan:
    """Plan ``request`` by the method it needs (see the module); the one entry point.

    Returns
    -------
    Plan
        Never raises for a numerical failure: ``success`` is False and ``message`` says why.

    Raises
    ------
    PlanInputError, ModelError
        For invalid input, before any solving.
    InfeasibleError
        ``duration="auto"`` when no plan meets the limits below ``options.t_max``.
    """
    with timing.record() as times:
        req = check(request)
        res = shortest_duration(req, solve_checked) if request.auto else solve_checked(req)
    return replace(res, timings=timing.split(times, res.solve_time_s))


def solve_checked(req: CheckedRequest) -> Plan:
    """:func:`plan` of a checked request of a fixed duration."""
    limits = req.limits
    if limits is not None and limits.limits:
        return _with_limits(req)
    res = _without_limits(req)
    if limits is not None and res.success:
        from .limited import with_use

        return with_use(res, limits)
    return res


def _with_limits(req: CheckedRequest) -> Plan:
    """With state limits: refused at once when a speed limit rules the duration out; the plan without them
    when it keeps them (on every plant of a worst-case range: the limits are inactive, so it is the limited
    problem's optimum too); else the limited direct method."""
    from .limited import plan_limited, too_short, within_limits

    short = too_short(req)
    if short is not None:
        return short
    free = _without_limits(req)
    held = within_limits(free, req.limits) if free.success and req.limits is not None else None
    return held if held is not None else plan_limited(req)


def _without_limits(req: CheckedRequest) -> Plan:
    """Without state limits: the minimax method for worst-case terms, else collocation."""
    if worst_case_terms(parse_terms(req.model, req.robust)):
        from . import minimax

        return minimax.solve_request(req)
    return collocation.solve(req)


def diagnose(res: Plan, t_max: float = 60.0) -> str:
    """Why the limited plan ``res`` failed: the binding limits and the shortest feasible duration (one line).

    Plans the request again without each limit in turn (:func:`plan`): a limit without which a plan exists binds.
    """
    from .limited import listed, shortest_limited, too_slow

    limits = res.limits
    if limits is None or not limits.limits:
        return res.message
    short = too_slow(limits, res.model, res.start, res.goal, res.parameters, res.duration)
    if short:  # a speed limit alone rules the duration out: no plan needed to say so
        return f"{res.message}; binding: {'; '.join(lim.describe() for _, lim in short)}"
    binding = []
    for lim in limits.limits:
        rest = limits.without(lim.label)
        trial = plan(res.as_request(limits=rest if rest.limits else None))
        if trial.success:
            binding.append(lim.describe())
    which = ("binding: " + "; ".join(binding)) if binding else f"binding together: {listed(limits)}"
    if res.effort_limit is None:
        return f"{res.message}; {which}"
    try:
        best = shortest_limited(res, res.duration, 1e-3, t_max)
    except InfeasibleError as exc:
        return f"{res.message}; {which}; {exc}"
    return f"{res.message}; {which}; shortest feasible duration {best.duration:.4f} s"
