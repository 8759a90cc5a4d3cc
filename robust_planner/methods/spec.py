"""Robustness by specification: the shortest move whose worst case over a parameter range meets a spec.

A specification is: parameter ``p`` anywhere in ``[lo, hi]`` (plant values),
residual energy at most ``E_max`` on every plant of that range, effort within
``gamma``. For each method

* ``worst case``: the minimax plan of :mod:`robust_planner.methods.minimax` (term ``p=lo:hi``), which
  minimises the worst case itself at each duration: the shortest duration whose validated worst
  case meets the spec is found by :func:`~robust_planner.methods.search.shortest` from the period of the
  plant's slowest mode, the bracket split where the logarithm of the worst case crosses the spec
  (interpolated), each probe warm-started from the last plan solved. It is searched first; the
  others are then tried at its duration only and reported as runners-up;
* ``multi-model``: plant copies at the ends of the range (``p@lo, p@hi``), and
  at the ends of its inner 80 % (``p@lo', p@hi'``);
* ``second order``: ``p^2`` (``S(tf) = S2(tf) = 0``);
* ``first order``: ``p`` (the paper's ``S(tf) = 0``);
* ``nominal``;

the search finds the shortest duration at which the planner delivers a
validated plan within the effort limit (:func:`~robust_planner.methods.duration.shortest_duration`),
evaluates its worst-case residual energy on a fine grid of the nonlinear
plant (``grid`` values of ``p`` evenly over ``[lo, hi]``), and, while the spec is
missed, lengthens the move (steps of 5 %, then bisection to ``resolution``).
A method is abandoned as soon as it cannot beat the best duration found so
far. The shortest passing plan wins; the others are reported as runners-up.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any, Sequence

import numpy as np

from .effort import normalised, text as effort_text
from .search import Bracket, log_crossing, shortest, step_up
from ..errors import InfeasibleError, ModelError, PlanInputError, PlannerError
from .evaluation import MODES, end_energies, residuals
from ..models.base import Model
from .planning import AUTO, Plan, PlanOptions, PlanRequest, plan
from .shapers import natural_frequency
from ..models import get_model
from ..util.budget import progress


if TYPE_CHECKING:
    from .limits import JointLimits

__all__ = ["Spec", "SpecTask", "MethodResult", "SpecResult", "methods", "worst_case", "search", "lengthen",
           "SEARCH_OPTIONS",
           "WORST_CASE", "slowest_period"]


@dataclass(frozen=True)
class Spec:
    """What the move must achieve.

    Attributes
    ----------
    param : str
        The uncertain parameter.
    lo, hi : float
        Its range on the plant (model units), ``0 < lo <= hi``.
    max_energy : float
        Residual energy allowed on every plant of the range (model energy unit), > 0.
    effort_limit : float or tuple of float
        ``|u_e| <= effort_limit``, > 0: one bound, or one per effort input (:mod:`robust_planner.methods.effort`).
    mode : {"torque", "position"}
        How the plan is executed when it is evaluated.
    grid : int
        Plants evaluated over ``[lo, hi]`` (>= 3).
    t_max : float
        Longest duration considered (s).
    resolution : float
        Duration resolution of the search (s); 5 ms by default (each probe near the
        minimum time is a hard, nearly bang-bang solve).
    settle : float
        Settle window of the evaluation (s).
    limits : JointLimits or None
        Joint limits every candidate plan meets (:mod:`robust_planner.methods.limits`), as constraints: the plans
        are then solved by the limited direct method, and the spec's worst case is searched among them.
    """

    param: str
    lo: float
    hi: float
    max_energy: float
    effort_limit: float | tuple[float, ...]
    mode: str = "torque"
    grid: int = 31
    t_max: float = 20.0
    resolution: float = 5e-3
    settle: float = 10.0
    limits: "JointLimits | None" = None

    def check(self, model: Model) -> None:
        model.param(self.param)
        if not (math.isfinite(self.lo) and math.isfinite(self.hi) and self.lo <= self.hi):
            raise PlanInputError(f"spec range must be finite with LO <= HI, got {self.lo!r}:{self.hi!r}")
        for v in (self.lo, self.hi):
            model.check_parameter(self.param, v, f"spec range value of {self.param}")
        if not (math.isfinite(self.max_energy) and self.max_energy > 0):
            raise PlanInputError(f"spec max energy must be > 0, got {self.max_energy!r}")
        try:
            limit = normalised(model, self.effort_limit)
        except PlanInputError:
            limit = None
        if limit is None:
            raise PlanInputError(f"the spec needs an effort limit > 0 (one, or one per effort input), "
                                 f"got {self.effort_limit!r}")
        if self.mode not in MODES:
            raise PlanInputError(f"spec mode must be one of {', '.join(MODES)}, got {self.mode!r}")
        if self.grid < 3:
            raise PlanInputError(f"spec grid must have >= 3 values, got {self.grid}")
        if not (math.isfinite(self.t_max) and self.t_max > 0):
            raise PlanInputError(f"spec max duration must be > 0 s, got {self.t_max!r}")

    @property
    def values(self) -> np.ndarray:
        return np.linspace(self.lo, self.hi, self.grid)


@dataclass(frozen=True)
class SpecTask:
    """One spec search's problem: the model, its move and parameter values, and the spec.

    Attributes
    ----------
    model : Model
        (In a worker process's arguments: the reference of :func:`_portable` until it is resolved.)
    start, goal : list of float, shape (n,)
        Start and goal states (model units).
    params : dict of str to float
        The model's parameter values.
    spec : Spec
    """

    model: Any
    start: list[float]
    goal: list[float]
    params: dict[str, float]
    spec: Spec

    def request(self, duration: float | str, terms: Sequence[str], options: PlanOptions | None = None
                ) -> PlanRequest:
        """The plan request of a method's ``terms`` at ``duration`` (the spec's effort and joint limits)."""
        return PlanRequest(self.model, self.start, self.goal, duration, tuple(terms), self.spec.effort_limit,
                           self.params, self.spec.limits, options or PlanOptions())


@dataclass
class MethodResult:
    """Outcome of one method.

    Attributes
    ----------
    name : str
    terms : tuple of str
        Robustness terms of the plans (see :mod:`robust_planner.dynamics.sensitivity`).
    duration : float
        Shortest duration meeting the spec (s), NaN if none within ``t_max``.
    worst_energy, worst_at : float
        Worst residual energy on the grid and where, at ``duration`` (or at the
        last duration tried).
    peak_effort : float
    plan : Plan or None
    probes : int
        Plans solved.
    message : str
    """

    name: str
    terms: tuple[str, ...]
    duration: float = math.nan
    worst_energy: float = math.nan
    worst_at: float = math.nan
    peak_effort: float = math.nan
    plan: Plan | None = field(default=None, repr=False)
    probes: int = 0
    message: str = ""

    @property
    def met(self) -> bool:
        return math.isfinite(self.duration)


@dataclass
class SpecResult:
    """Result of :func:`search`, in the manner of scipy's result objects.

    Attributes
    ----------
    success : bool
    status : int
        0 met, 1 no method meets the spec within ``t_max``.
    message : str
    method : MethodResult or None
        The chosen (shortest) method.
    runners_up : list of MethodResult
        The other methods, shortest first (unmet last).
    solve_time_s : float
    """

    success: bool
    status: int
    message: str
    spec: Spec
    method: MethodResult | None
    runners_up: list[MethodResult]
    solve_time_s: float

    @property
    def plan(self) -> Plan | None:
        return self.method.plan if self.method else None


def methods(spec: Spec) -> list[tuple[str, tuple[str, ...]]]:
    """Methods tried, most robust first (name, robustness terms)."""
    p, lo, hi = spec.param, spec.lo, spec.hi
    inner = (lo + 0.1 * (hi - lo), hi - 0.1 * (hi - lo))
    return [
        (WORST_CASE, (f"{p}={lo:g}:{hi:g}",)),
        (f"multi-model {p}={lo:g},{hi:g}", (f"{p}@{lo:g}", f"{p}@{hi:g}")),
        (f"multi-model {p}={inner[0]:g},{inner[1]:g}", (f"{p}@{inner[0]:g}", f"{p}@{inner[1]:g}")),
        ("second order", (f"{p}^2",)),
        ("first order", (p,)),
        ("nominal", ()),
    ]


def worst_case(res: Plan, spec: Spec) -> tuple[float, float]:
    """Worst residual energy of ``res`` over the spec's grid of plants, and the parameter value there."""
    prof = res.profile()
    if spec.mode == "torque":  # the energy at tf is the residual: all plants at once
        energies = list(end_energies(prof, spec.param, spec.values))
    else:
        energies = [r.residual_energy for r in residuals(prof, [{spec.param: float(v)} for v in spec.values],
                                                         spec.mode, spec.settle)]
    i = int(np.argmax(energies))
    return float(energies[i]), float(spec.values[i])


WORST_CASE = "worst case"
"""Name of the minimax method."""


def slowest_period(model: Model, goal: Sequence[float], params: dict[str, float]) -> float:
    """(s) Period of the slowest oscillating mode of the plant linearised at the goal (inf: none)."""

    try:
        return 2 * math.pi / natural_frequency(model, goal, params, "torque")
    except PlanInputError:  # no oscillatory mode
        return math.inf


def _worst_case_method(task: SpecTask, name: str, terms: tuple[str, ...], limit_t: float,
                       duration: float | None = None) -> MethodResult:
    """The shortest duration (or, with ``duration``, that one) whose minimax plan meets the spec."""
    model, goal, params, spec = task.model, task.goal, task.params, task.spec
    out = MethodResult(name, terms)
    warm: list[Plan | None] = [None]

    def worst_of(res: Plan) -> tuple[float, float]:
        if spec.mode == "torque":  # the plan's own validation: a finer grid with refined maxima
            return res.worst_energy, dict(res.worst_at)[spec.param]
        return worst_case(res, spec)

    def probe(T: float) -> tuple[bool, Plan]:
        res = plan(task.request(T, terms, PlanOptions(guess=warm[0])))
        out.probes += 1
        if not res.success:
            return False, res
        warm[0] = res
        out.worst_energy, out.worst_at = worst_of(res)
        out.peak_effort = res.peak_effort
        return out.worst_energy <= spec.max_energy, res

    def split(lo: float, lo_res: Plan | None, hi: float, hi_res: Plan) -> float:
        e_lo = worst_of(lo_res)[0] if lo_res is not None and lo_res.success else math.nan
        return log_crossing(lo, e_lo, hi, worst_of(hi_res)[0], spec.max_energy)

    if duration is not None:
        passed, res = probe(duration)
        if passed:
            out.duration, out.plan = duration, res
            out.message = f"met at {duration:.3f} s"
        elif res.success:
            out.message = (f"the most robust plan at {duration:.3f} s leaves a worst residual energy of "
                           f"{out.worst_energy:.4g} at {spec.param}={out.worst_at:g}, above {spec.max_energy:g}")
        else:
            out.message = f"no worst-case plan at {duration:.3f} s: {res.message}"
        return out
    start_t = slowest_period(model, goal, params)
    start_t = min(limit_t, start_t if math.isfinite(start_t) else 1.0)
    found = shortest(probe, start_t, Bracket(spec.resolution, limit_t, grow=1.25, snap=lambda T: round(T, 6), split=split))
    if found.value is None:
        out.message = (f"worst residual energy {out.worst_energy:.3g} at {spec.param}={out.worst_at:g} "
                       f"still above {spec.max_energy:g}; stopped at {limit_t:.3f} s")
        return out
    best = found.value
    out.worst_energy, out.worst_at = worst_of(best)
    out.peak_effort = best.peak_effort
    out.duration, out.plan = best.duration, best
    out.message = f"met at {best.duration:.3f} s ({found.probes} minimax plans)"
    return out


SEARCH_OPTIONS = PlanOptions(tol=1e-4, max_nodes=3000)
"""Loose solves inside the search (like the probes of :func:`~robust_planner.methods.duration.shortest_duration`):
near the minimum time the control is nearly bang-bang and full-accuracy solves need tens of thousands of nodes."""


def _method(task: SpecTask, name: str, terms: tuple[str, ...], limit_t: float,
            check_first: bool = False) -> MethodResult:
    """Shortest duration of one method meeting ``spec``, below ``limit_t`` (loose solves; no plan kept).

    With ``check_first``, the method is first tried at ``limit_t``: if it misses the spec there it cannot
    beat ``limit_t`` (the worst case falls as the move lengthens) and is abandoned after one plan.
    """
    spec = task.spec
    out = MethodResult(name, terms)
    if check_first:
        res = plan(task.request(limit_t, terms, SEARCH_OPTIONS))
        out.probes += 1
        if res.success:
            out.worst_energy, out.worst_at = worst_case(res, spec)
            out.peak_effort = res.peak_effort
        if res.success and out.worst_energy > spec.max_energy:
            out.message = (f"cannot beat {limit_t:.3f} s: worst residual energy {out.worst_energy:.3g} at "
                           f"{spec.param}={out.worst_at:g} there")
            return out
        if not res.success:  # no plan even at the best duration: its shortest feasible move is longer
            out.message = f"cannot beat {limit_t:.3f} s: no plan within the effort limit there ({res.message})"
            return out
    try:
        first = plan(task.request(AUTO, terms, replace(SEARCH_OPTIONS, resolution=spec.resolution, t_max=limit_t)))
    except InfeasibleError as exc:
        out.message = f"no plan within the effort limit below {limit_t:.3f} s ({exc})"
        return out
    out.probes += 1
    if not first.success or first.duration >= limit_t:
        out.message = f"shortest feasible plan {first.duration:.3f} s is not shorter than {limit_t:.3f} s"
        return out
    return lengthen(task, out, first, limit_t)


def lengthen(task: SpecTask, out: MethodResult, first: Plan, limit_t: float) -> MethodResult:
    """From ``first`` (the shortest plan within the effort limit), the shortest duration meeting ``spec``.

    The move is lengthened by 5 % steps until the worst case meets the spec, then
    bisected to ``spec.resolution``; fills and returns ``out``.
    """
    spec = task.spec

    def judge(res: Plan) -> bool:
        out.worst_energy, out.worst_at = worst_case(res, spec)
        out.peak_effort = res.peak_effort
        return out.worst_energy <= spec.max_energy

    if judge(first):
        out.duration, out.plan = first.duration, first
        out.message = f"met at its shortest duration within the effort limit, {first.duration:.3f} s"
        return out
    warm = [first]  # the last plan that solved (passing the spec or not): each probe starts from it

    def probe(T: float) -> tuple[bool, Plan]:
        res = plan(task.request(T, out.terms, replace(SEARCH_OPTIONS, guess=warm[0])))
        if res.success:
            warm[0] = res
        return res.success and judge(res), res

    found = shortest(probe, round(first.duration * 1.05, 6), Bracket(spec.resolution, limit_t, grow=1.05, snap=lambda T: round(T, 6)), lo=first.duration)
    out.probes += found.probes
    best = found.value
    if best is None:
        out.message = (f"worst residual energy {out.worst_energy:.3g} at {spec.param}={out.worst_at:g} "
                       f"still above {spec.max_energy:g}; stopped at {limit_t:.3f} s")
        return out
    judge(best)
    out.duration, out.plan = best.duration, best
    out.message = f"met at {best.duration:.3f} s"
    return out


def _run(args: tuple) -> MethodResult:
    r = _method(*args)
    r.plan = None  # compiled functions do not cross processes; the chosen plan is solved again (_final)
    return r


def _portable(model: Model) -> Any:
    """What crosses to a worker process for ``model``: where it was loaded from (built-in name, module or
    file with its content hash), so that the worker loads the same model; the model itself when it was
    built in code (it is then pickled)."""

    src = getattr(model, "source", None)
    if src is None:
        return model
    try:
        same = get_model(src.ref) == model  # not a modified copy (dataclasses.replace keeps the source)
    except PlannerError:
        same = False
    return ("model-ref", src.ref, src.sha256) if same else model


def _resolve_model(ref: Any) -> Model:
    """The model of a :func:`_portable` reference (loaded here; a file whose content changed is refused)."""

    if not (isinstance(ref, tuple) and ref[:1] == ("model-ref",)):
        return ref
    model = get_model(ref[1])
    if ref[2] and getattr(model.source, "sha256", "") != ref[2]:
        raise ModelError(f"model {ref[1]} changed while the spec search ran")
    return model


def _run_portable(args: tuple) -> MethodResult:
    """:func:`_run` in a worker process, the model loaded from its :func:`_portable` reference."""
    task = args[0]
    return _run((replace(task, model=_resolve_model(task.model)),) + args[1:])


def _final(task: SpecTask, r: MethodResult) -> MethodResult:
    """The chosen method's plan at its duration (stepping up by the resolution if needed), re-checked."""
    spec = task.spec

    def attempt(T: float) -> tuple[bool, Plan]:
        res = plan(task.request(T, r.terms, PlanOptions(tol=SEARCH_OPTIONS.tol)))
        r.probes += 1
        if not res.success:
            return False, res
        r.worst_energy, r.worst_at = worst_case(res, spec)
        r.peak_effort = res.peak_effort
        return r.worst_energy <= spec.max_energy, res

    T, res, passed = step_up(attempt, r.duration, spec.resolution)
    if passed:
        r.duration, r.plan = res.duration, res
        return r
    r.message += f"; no validated plan meeting the spec between {r.duration:.3f} and {T:.3f} s"
    r.duration = math.nan
    return r


def search(task: SpecTask, only: Sequence[str] | None = None, workers: int = 2,
           duration: float | None = None) -> SpecResult:
    """Shortest plan meeting ``spec`` over the methods of :func:`methods` (or those named in ``only``).

    The worst-case (minimax) method is searched first, in this process; the other
    methods are then first tried at its duration and abandoned when they miss the
    spec there (in parallel, ``workers`` processes). Without the worst-case method,
    the two most robust methods are searched first, in parallel. A chosen
    sensitivity or copy plan is solved again in this process (``tol = 1e-4``;
    validated by re-simulation) and its worst case evaluated again; a worst-case plan
    is validated by its own solve.

    With ``duration``, only the worst-case method runs, at that duration: the most
    robust validated plan there, a success when it meets the spec.
    """
    t0 = time.perf_counter()
    spec = task.spec
    spec.check(task.model)
    todo = [m for m in methods(spec) if only is None or m[0] in only or m[0].split(" ")[0] in only]
    if not todo:
        raise PlanInputError(f"no method named {list(only or [])}; methods: {[m[0] for m in methods(spec)]}")
    base = replace(task, start=[float(v) for v in task.start], goal=[float(v) for v in task.goal],
                   params=dict(task.params))
    results: list[MethodResult] = []
    if duration is not None:
        name, terms = methods(spec)[0]
        r = _worst_case_method(base, name, terms, spec.t_max, duration=duration)
        dt = time.perf_counter() - t0
        if not r.met:
            return SpecResult(False, 1, r.message, spec, None, [r], dt)
        return SpecResult(True, 0, f"{r.name}: {r.message}, worst residual energy {r.worst_energy:.3g} at "
                                   f"{spec.param}={r.worst_at:g}", spec, r, [], dt)
    if todo[0][0] == WORST_CASE:
        if workers > 1 and len(todo) > 1:
            _start_workers()  # their interpreter starts while the worst case is searched here
        first = _worst_case_method(base, todo[0][0], todo[0][1], spec.t_max)
        results.append(first)
        todo = todo[1:]
        if first.met:
            results += _run_batch(base, todo, first.duration, True, workers, budget=RUNNERS_UP_BUDGET)
            return _chosen(base, results, t0)

    results += _run_batch(base, todo[:2], spec.t_max, False, workers)
    best_t = min([r.duration for r in results if r.met], default=spec.t_max)
    if todo[2:]:
        results += _run_batch(base, todo[2:], best_t, best_t < spec.t_max, workers)
    return _chosen(base, results, t0)


def _start_workers() -> Any:
    """The multiprocessing context of the runners-up, its server started (in the background, at once).

    forkserver, not fork: forking a process that has other threads (a ROS node's DDS threads, a BLAS
    pool) can deadlock the child on a lock one of them held. The server is a fresh single-threaded
    interpreter that imports this module once and forks the workers.
    """
    import multiprocessing as mp
    from multiprocessing import forkserver

    ctx = mp.get_context("forkserver")
    ctx.set_forkserver_preload([__name__])
    forkserver.ensure_running()
    return ctx


RUNNERS_UP_BUDGET = 20.0
"""(s) Wall time the runners-up get once the worst-case method has its duration; a method not done by
then is reported as not decided (its process is stopped)."""


def _run_batch(base: SpecTask, batch: list[tuple[str, tuple[str, ...]]], limit_t: float, check: bool,
               workers: int, budget: float | None = None) -> list[MethodResult]:
    """The sensitivity and copy methods of ``batch`` below ``limit_t`` (in ``workers`` processes).

    With ``budget`` (s), the methods still running when it is spent are stopped and reported as
    undecided (``duration`` NaN, the reason in ``message``).
    """
    args = [(base, name, terms, limit_t, check) for name, terms in batch]
    if not args:
        return []
    if (workers <= 1 or len(args) <= 1) and budget is None:
        return [_run(a) for a in args]
    import multiprocessing as mp

    deadline = time.perf_counter() + (math.inf if budget is None else budget)
    pool = _start_workers().Pool(max(1, min(workers, len(args))))
    try:
        portable = replace(base, model=_portable(base.model))  # once: every method plans the same model
        pending = [pool.apply_async(_run_portable, ((portable,) + a[1:],)) for a in args]
        out = []

        for (name, terms), job in progress(list(zip(batch, pending)), len(pending), "spec mode: methods"):
            left = deadline - time.perf_counter()
            try:
                out.append(job.get(timeout=None if math.isinf(left) else max(left, 0.0)))
            except mp.TimeoutError:
                out.append(MethodResult(name, terms, message=f"not decided within the runners-up budget of "
                                                             f"{budget:g} s (RUNNERS_UP_BUDGET)"))
        return out
    finally:
        pool.terminate()
        pool.join()


def _chosen(task: SpecTask, results: list[MethodResult], t0: float) -> SpecResult:
    """The shortest method that meets the spec (and survives its final solve), with the runners-up."""
    met = sorted((r for r in results if r.met), key=lambda r: r.duration)
    chosen = None
    for r in met:  # the shortest one that survives the final solve
        chosen = r if r.name == WORST_CASE else _final(task, r)
        if chosen.met:
            break
        chosen = None
    dt, spec = time.perf_counter() - t0, task.spec
    if chosen is None:
        return SpecResult(False, 1, f"no method keeps the residual energy <= {spec.max_energy:g} for "
                                    f"{spec.param} in [{spec.lo:g}, {spec.hi:g}] within {spec.t_max:g} s at "
                                    f"effort limit {effort_text(task.model, spec.effort_limit)}", spec, None, results, dt)
    others = [r for r in results if r is not chosen]
    others.sort(key=lambda r: (not r.met, r.duration if r.met else math.inf))
    return SpecResult(True, 0, f"{chosen.name}: {chosen.duration:.3f} s, worst residual energy "
                               f"{chosen.worst_energy:.3g} at {spec.param}={chosen.worst_at:g}", spec, chosen,
                      others, dt)
