"""``duration: auto``: the shortest move that meets the effort limit (and the joint limits), the minimum time.

1. The linearised problem's least peak effort falls with ``tf``; a limit it cannot meet even at ``t_max`` is
   refused at once (:class:`InfeasibleError`), and where it meets the limit (linear programs,
   :func:`robust_planner.dynamics.linear.min_peak_effort`, by the one duration search) brackets the minimum
   time and gives the switching structure of its bang-bang input.
2. With state limits :func:`robust_planner.methods.limited.shortest_limited` searches the limited plans from
   that bracket.
3. At the minimum time the input is bang-bang: its switching times are optimised on the nonlinear augmented
   plant (:mod:`robust_planner.methods.mintime`: IPOPT on RK4, defect correction by DOP853, Pontryagin's
   switching-function check). That plan is returned: ``trajectory`` holds its input (knots doubled at the
   switches), ``mesh_size`` its arcs, ``cost = gamma^2 tf / 2``.
4. Where that method declines (several inputs, a structure it cannot correct), the collocation search: from
   0.95 of the linear estimate, grown by 2 % steps, bisected to ``resolution``; each probe warm-started from
   the nearest feasible plan and solved loosely (:meth:`PlanOptions.loose`), the shortest feasible duration
   then solved at full accuracy (stepping up by ``resolution`` if needed).

``solve_time_s`` of the result is the time of the whole search.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace
from typing import Callable, Sequence

import numpy as np

from ..dynamics.boundary import confirm_conditions
from ..dynamics.linear import min_peak_input
from ..dynamics.sensitivity import parse_terms, worst_case_terms
from ..errors import InfeasibleError, PlanInputError
from . import mintime
from .collocation import FEASIBILITY_MARGIN, Problem, _block_scale, _not_imposed, at_rest, not_added, setup
from .effort import reference, shares, text as effort_text
from .request import CheckedRequest, PlanOptions, check
from .result import DirectDetails, Plan, Status, outcome
from .search import Bracket, log_crossing, shortest, step_up

__all__ = ["shortest_duration", "least_peak_input", "linear_minimum_time"]


@dataclass(frozen=True)
class LeastPeak:
    """The linearised problem's least peak effort in ``duration``, its least-peak input ``U`` (shape (K, n_u),
    None when there is none) and the problem it was solved for (its conditions analysed at ``duration``)."""

    duration: float
    need: float
    U: np.ndarray | None
    problem: Problem


def least_peak_input(req: CheckedRequest, tf: float) -> LeastPeak:
    """:class:`LeastPeak` of ``req`` (without its effort limit) in ``tf`` s
    (:func:`robust_planner.dynamics.linear.min_peak_input`)."""
    free = check(req.request.with_(duration=tf, effort_limit=None, options=PlanOptions(max_nodes=1000)),
                 req.t_start)
    prob = setup(free)
    need, U = min_peak_input(prob.lin_goal, prob.z0, prob.zf, prob.report.keep, tf,
                             dict(zip(req.model.effort_indices, shares(req.model, req.effort_limit))))
    return LeastPeak(tf, need, U, prob)


def linear_minimum_time(req: CheckedRequest, limit: float, at_max: LeastPeak, resolution: float) -> LeastPeak:
    """The shortest ``tf`` at which the linearised problem's least peak effort is within ``limit``.

    The one duration search (:func:`robust_planner.methods.search.shortest`) on linear programs: the bracket is
    ``at_max.duration`` (passing) and the duration the rigid body's scaling ``gamma ~ tf^-2`` suggests (taken as
    failing when it does), split where ``log gamma`` interpolated in ``log tf`` meets the limit (regula falsi on
    the log-log curve: a few programs, ms each), to 0.2 %.
    """
    t_max = at_max.duration
    peaks: dict[float, LeastPeak] = {t_max: at_max}

    def need(tf: float) -> float:
        if tf not in peaks:
            peaks[tf] = least_peak_input(req, tf)
        return peaks[tf].need

    def probe(tf: float) -> tuple[bool, float]:
        return need(tf) <= limit, need(tf)

    def split(lo: float, lo_need: float | None, hi: float, hi_need: float) -> float:
        return log_crossing(lo, lo_need, hi, hi_need, limit, log_time=True)

    guess = t_max * math.sqrt(at_max.need / limit) if at_max.need > 0 else t_max
    guess = min(t_max, max(guess, resolution))
    if guess >= t_max or need(guess) <= limit:  # no failing end yet: halve down from the pass
        found = shortest(probe, guess, Bracket(max(resolution, 2e-3 * guess), t_max, grow=1.5, split=split))
    else:
        estimate = split(guess, need(guess), t_max, at_max.need)
        found = shortest(probe, t_max, Bracket(max(resolution, 2e-3 * estimate), t_max, split=split), lo=guess,
                         lo_value=need(guess))
    T = float(found.duration if found.duration is not None else t_max)
    return peaks[T]


def shortest_duration(req: CheckedRequest, plan: Callable[[CheckedRequest], Plan]) -> Plan:
    """The shortest plan of ``req`` (its ``duration`` is ``auto``) meeting the effort limit: see the module.

    ``plan`` plans a checked request at a fixed duration (the façade's fixed-duration path).

    Raises
    ------
    PlanInputError
        Without a finite effort limit > 0, or for worst-case terms.
    InfeasibleError
        When no feasible plan exists below ``t_max``.
    """
    opts = req.options
    if req.effort_limit is None:
        raise PlanInputError("duration auto needs a finite effort limit > 0")
    limit = reference(req.effort_limit)  # one bound, or the largest of several (their shares in the programs)
    if worst_case_terms(parse_terms(req.model, req.robust)):
        raise PlanInputError("duration auto is not defined for worst-case terms (NAME=LO:HI): the worst case "
                             "falls as the move lengthens; ask spec mode for the shortest move meeting a bound "
                             "(--spec-param, --spec-range, --spec-max-energy with --duration auto)")
    at_max = least_peak_input(req, opts.t_max)
    if at_max.need > limit * (1 + FEASIBILITY_MARGIN):
        raise InfeasibleError(f"no plan meets effort limit {effort_text(req.model, req.effort_limit)} within "
                              f"{opts.t_max:g} s: the linearised plant needs "
                              f"{_need_text(req, at_max.need)} even in {opts.t_max:g} s")
    lp = linear_minimum_time(req, limit, at_max, opts.resolution)
    hi = max(opts.resolution, round(lp.duration, 6))
    if req.limits is not None and req.limits.limits:
        from .limited import shortest_limited

        template = outcome(req.at(hi), Status.NOT_CONVERGED, "", limits=req.limits)
        return _timed(shortest_limited(template, lp.duration, opts.resolution, opts.t_max), req)
    if at_rest(lp.problem, req.t_start) is not None:  # nothing to move: the zero-effort plan, as short as allowed
        return _timed(plan(req.at(opts.resolution)), req)
    fast, why = _switching_plan(req.at(hi), lp, at_max)
    if fast is not None:
        return _timed(_with_use(fast, req), req)
    return _collocation_search(req, hi, why, plan)


def _need_text(req: CheckedRequest, need: float) -> str:
    """The linear program's least peak ``need`` in words: in effort units, or as a multiple of several bounds."""
    if isinstance(req.effort_limit, tuple):
        return f"{need / reference(req.effort_limit):.4g} times those bounds"
    return f"|{req.model.effort_label}| up to {need:.4g}"


def _timed(res: Plan, req: CheckedRequest) -> Plan:
    """``res`` with the time of the whole search."""
    return replace(res, solve_time_s=time.perf_counter() - req.t_start)


def _with_use(res: Plan, req: CheckedRequest) -> Plan:
    if req.limits is None:
        return res
    from .limited import with_use

    return with_use(res, req.limits)


def _collocation_search(req: CheckedRequest, hi: float, why: str, plan: Callable[[CheckedRequest], Plan]) -> Plan:
    """Step 4 of the module: loose probes from 0.95 of the linear estimate ``hi``, the answer solved again at
    full accuracy; ``why`` says why the switching-time method declined."""
    opts = req.options
    warm: list[Plan | None] = [None]  # the last passing probe: each next one starts from it

    def probe(tf: float) -> tuple[bool, Plan]:
        """Loose feasibility probe; the answer is re-solved at full accuracy at the end."""
        res = plan(req.at(tf, replace(opts.loose(), guess=warm[0])))
        if res.success:
            warm[0] = res
        return res.success, res

    # below 0.95 of the linear estimate a probe is taken to fail (the nonlinear plants here need within 2 %)
    found = shortest(probe, hi, Bracket(opts.resolution, opts.t_max, grow=1.02), lo=round(0.95 * hi, 6))
    if found.value is None:
        raise InfeasibleError(f"no plan meets effort limit {effort_text(req.model, req.effort_limit)} within "
                              f"{opts.t_max:g} s")
    best = found.value

    def accurate(tf: float) -> tuple[bool, Plan]:
        res = plan(req.at(tf, replace(opts, guess=best)))
        return res.success, res

    final = step_up(accurate, best.duration, opts.resolution)[1]
    return replace(_timed(final, req), message=f"{final.message} (by the collocation search; switching times: {why})")


def _switching_plan(req: CheckedRequest, lp: LeastPeak, at_max: LeastPeak) -> tuple[Plan | None, str]:
    """The minimum-time bang-bang plan (:mod:`robust_planner.methods.mintime`) from the linearised problem's
    least-peak input ``lp.U`` at ``lp.duration`` (``at_max``: the least peak in ``t_max``, for the brackets at
    other limits); ``(None, why)`` when that method does not deliver."""
    model, limit = req.model, req.effort_limit
    if lp.U is None:
        return None, "the linearised problem has no least-peak input"
    if len(model.effort_inputs) > 1:
        return None, f"the switching-time method handles one effort input, {model.name!r} has {len(model.effort_inputs)}"
    assert isinstance(limit, float)  # one effort input: one bound
    prob = lp.problem
    try:
        out = mintime.continued(_attempt_at(req, lp, at_max), limit)
    except (RuntimeError, np.linalg.LinAlgError, FloatingPointError, OverflowError, ValueError) as exc:
        return None, f"{type(exc).__name__}: {exc}"
    if not out.success or out.trajectory is None or out.z_end is None or out.z_peak is None:
        return None, out.message
    report = confirm_conditions(prob.report, out.z_end, prob.zf, z_scale=_block_scale(prob.base, out.z_peak[:, None]))
    if out.goal_error > req.goal_tol:
        return None, f"the switching-time plan misses the goal by {out.goal_error:.3g}"
    not_imposed = tuple(_not_imposed(prob.base, report.keep))
    res = outcome(req.at(out.duration), Status.SUCCESS,
                  out.message + (f"; {report.summary()}" if report.dropped else ""),
                  cost=0.5 * limit ** 2 * out.duration, peak_effort=limit, mesh_size=len(out.signs),
                  goal_error=out.goal_error, max_bc_residual=out.end_error, conditions=report,
                  not_imposed=not_imposed, warnings=not_added(not_imposed), details=DirectDetails(out.trajectory))
    return res, ""


def _attempt_at(req: CheckedRequest, lp: LeastPeak, at_max: LeastPeak
                ) -> Callable[[float, "tuple[Sequence[int], np.ndarray] | None"], mintime.MinTimeOutcome]:
    """The switching-time plan at a limit ``gamma``, from ``arcs`` or the LP's structure there."""
    model, prob, limit, U = req.model, lp.problem, req.effort_limit, lp.U
    assert U is not None

    def attempt(gamma: float, arcs: tuple[Sequence[int], np.ndarray] | None) -> mintime.MinTimeOutcome:
        T, inp = lp.duration, U[:, model.effort_index]
        if arcs is None and gamma != limit:
            T = linear_minimum_time(req, gamma, at_max, 1e-3).duration
            lp_u = min_peak_input(prob.lin_goal, prob.z0, prob.zf, prob.report.keep, T, model.effort_index)[1]
            if lp_u is None:
                return mintime.MinTimeOutcome(False, f"no least-peak input at the limit {gamma:g}")
            inp = lp_u[:, model.effort_index]
        problem = mintime.SwitchingProblem(model, req.robust, prob.z0, prob.zf, prob.report.keep, req.params, gamma,
                                           req.goal_tol)
        return mintime.solve_from_input(problem, inp, T) if arcs is None else mintime.solve(problem, arcs)

    return attempt
