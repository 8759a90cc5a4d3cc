"""Plans under joint limits: a direct method with the limits as path constraints of the optimisation.

For the limits ``lo_i <= c_i(x, u, du/dt, p) <= hi_i`` of :mod:`robust_planner.methods.limits` (a joint's
position, velocity, acceleration or jerk, or a declared expression such as a spring's deflection), the
effort limit ``|u_e| <= gamma`` and a duration ``tf``, two problems are solved:

.. math::
    \\text{effort:}\\quad \\min_u \\tfrac12 \\int_0^{t_f} u^T u\\,dt \\quad\\text{s.t.}\\quad
    \\dot z = F(z, u, p),\\ z(0) = z_0,\\ z_K(t_f) = z_{f,K},\\ \\text{limits on } x = z_{1..n}

with ``z`` the plant augmented for robustness (sensitivities ``S = dx/dp`` with ``S(0) = S(tf) = 0``,
plant copies; :mod:`robust_planner.dynamics.sensitivity`) and ``K`` its independent, reachable end conditions
(:func:`robust_planner.dynamics.boundary.analyse_conditions`); and, for worst-case terms ``NAME=LO:HI``,

.. math::
    \\text{worst case:}\\quad \\min_{u, s}\\ s + \\epsilon \\tfrac12\\int u^T u\\,dt \\quad\\text{s.t.}\\quad
    E_{p_j}(x_j(t_f)) \\le s,\\ N^T (x_{\\bar p}(t_f) - x_f) = 0,\\ \\text{limits on every copy } x_j

over the plant copies ``p_j`` of :mod:`robust_planner.methods.minimax` (an even grid of the range and the nominal
plant; ``N`` the directions the energy does not see).

Method: multiple shooting. The input is piecewise linear on ``N`` equal intervals (knots ``w``; within
the effort limit at the knots it is within it everywhere), each interval integrated by RK4 substeps
(CasADi, exact derivatives), the states at the knots are variables, and IPOPT solves the sparse NLP.
The limits are imposed at every substep point, both ends of each interval included (a jerk, which jumps
at the knots, on both sides), tightened by :data:`BACK_OFF` so that they hold between the points.

The plan is validated by re-simulation (RK4 at 16 steps per interval), never trusted as solved: its end
states, and every limit on a 1 ms grid of the re-simulated states, within :data:`LIMIT_RTOL` (for a
worst-case plan on every plant of a grid of its range too).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from typing import Any, Mapping, Sequence

import numpy as np
import sympy as sp

from .effort import EffortLimit, bounds
from .limits import JointLimits, LimitUse, limit_use, rate_symbols
from .minimax import (FINE_SUBSTEPS, MinimaxProblem, Trajectory, Validation, WorstCase, _casadi_modules, _copies,
    _discretisation_for, _guess, _null_directions, _rk4, _trajectory, effort_of, validate)
from ..models.base import Model
from ..dynamics.rest import holding_input
from ..dynamics.metrics import residual_energy

__all__ = ["LimitedProblem", "LimitedOutcome", "solve", "LIMIT_RTOL", "BACK_OFF", "MIN_INTERVALS"]

LIMIT_RTOL = 1e-3
"""A re-simulated plan may use a limit up to ``1 + LIMIT_RTOL`` of it (on a 1 ms grid)."""
BACK_OFF = 8e-4
"""The optimiser's bounds are the limits tightened by this fraction (they hold between its points)."""
RANGE_BACK_OFF = 1e-2
"""The back-off of a worst-case plan's limits on its copies: the plants between the copies use a little more."""
MIN_INTERVALS = 120
"""Fewest input intervals (a limited plan's input has corners where a limit becomes active)."""
LBFGS_ABOVE = 200_000
"""Operations of the NLP's dynamics (instructions of ``F`` x steps x plants) above which IPOPT uses a
limited-memory Hessian approximation."""
RANGE_CHECK_POINTS = (9, 5)
"""Plants of a worst-case plan's range whose limits are checked: for one parameter, per axis of a box."""
_IPOPT: dict[str, Any] = {"ipopt.print_level": 0, "print_time": 0, "ipopt.sb": "yes", "ipopt.tol": 1e-9,
          "ipopt.max_iter": 500, "ipopt.acceptable_tol": 1e-7}


@dataclass(frozen=True)
class LimitedProblem:
    """A checked request for :func:`solve`.

    Attributes
    ----------
    model : Model
    x0, xf : ndarray, shape (n,)
    tf : float
        (s)
    params : dict of str to float
    limits : JointLimits
    effort_limit : float, tuple of float (one bound per effort input), or None
    augmented : tuple
        ``(z_symbols, F, z0, zf, keep)`` of the plant augmented for robustness: symbols and right-hand side
        (sympy), start, target and the imposed end conditions, shape (N_z,); None for a worst-case plan.
    worst_case : WorstCase or None
    goal_tol : float
    """

    model: Model
    x0: np.ndarray
    xf: np.ndarray
    tf: float
    params: dict[str, float]
    limits: JointLimits
    effort_limit: EffortLimit
    augmented: tuple[Any, ...] | None = None
    worst_case: WorstCase | None = None
    goal_tol: float = 1e-6


@dataclass(frozen=True)
class LimitedOutcome:
    """Result of :func:`solve` (scipy's result-object pattern).

    Attributes
    ----------
    success : bool
        IPOPT converged and the re-simulated plan meets its end conditions and every limit.
    infeasible : bool
        IPOPT found the limits and end conditions inconsistent (no plan in this ``tf``).
    message : str
    trajectory : Trajectory or None
    goal_error : float
        The nominal plant's re-simulated ``max |x(tf) - x_f|``.
    end_error : float
        The augmented end conditions' re-simulated error (sensitivities, copies).
    cost : float
    peak_effort : float
    use : tuple of LimitUse
        Peak use of each limit on the 1 ms grid (for a worst-case plan: the largest over its range).
    validation : Validation or None
        A worst-case plan's re-simulated worst case.
    intervals : int
    seconds : float
    """

    success: bool
    infeasible: bool
    message: str
    trajectory: Trajectory | None = None
    goal_error: float = math.nan
    end_error: float = math.nan
    cost: float = math.nan
    peak_effort: float = math.nan
    use: tuple[LimitUse, ...] = ()
    validation: Validation | None = None
    intervals: int = 0
    seconds: float = 0.0
    extra: dict[str, Any] = field(default_factory=dict)


# --- the NLP ------------------------------------------------------------------------------------------


@dataclass
class _Nlp:
    solver: Any
    N: int
    substeps: int
    nz: int
    plants: int
    n_limits: int
    fine_end: Any  # (w, p, h, z0) -> z(tf) at FINE_SUBSTEPS per interval
    chain: Any  # (z0, w_a, w_b, p, h) -> the knots' states after each interval, (N_z, N)


_nlps: dict[tuple[Any, ...], tuple[Model, _Nlp]] = {}


def _dynamics(model: Model, prob: LimitedProblem) -> tuple[Any, int]:
    """CasADi ``F(z, u, p)`` of the augmented plant (or of the model, for a worst-case plan) and ``N_z``."""
    import casadi as ca

    if prob.augmented is None:
        z_syms, rhs = tuple(model.states), list(model.f)
    else:
        z_syms, rhs = tuple(prob.augmented[0]), list(prob.augmented[1])
    nz, nu, npar = len(z_syms), len(model.inputs), len(model.params)
    Z, U, P = ca.SX.sym("z", nz), ca.SX.sym("u", nu), ca.SX.sym("p", npar)
    fn = sp.lambdify((z_syms, model.inputs, model.params), rhs, modules=_casadi_modules())
    out = fn([Z[i] for i in range(nz)], [U[i] for i in range(nu)], [P[i] for i in range(npar)])
    return ca.Function("F", [Z, U, P], [ca.vertcat(*[ca.SX(v) if not isinstance(v, ca.SX) else v for v in out])]), nz


def _limit_function(model: Model, limits: JointLimits) -> Any:
    """CasADi ``c(x, u, du, p)``, the limited quantities as one vector."""
    import casadi as ca

    n, nu, npar = model.n, len(model.inputs), len(model.params)
    X, U, D, P = ca.SX.sym("x", n), ca.SX.sym("u", nu), ca.SX.sym("du", nu), ca.SX.sym("p", npar)
    fn = sp.lambdify((model.states, model.inputs, rate_symbols(model), model.params),
                     [lim.expr for lim in limits.limits], modules=_casadi_modules())
    out = fn([X[i] for i in range(n)], [U[i] for i in range(nu)], [D[i] for i in range(nu)],
             [P[i] for i in range(npar)])
    return ca.Function("c", [X, U, D, P], [ca.vertcat(*[ca.SX(v) if not isinstance(v, ca.SX) else v
                                                        for v in out])])


def _interval(F: Any, nz: int, nu: int, npar: int, substeps: int) -> Any:
    """``(z_a, u_a, u_b, p, h) -> (z_b, [z at the substep starts])`` by RK4 substeps."""
    import casadi as ca

    za, ua, ub, p, h = ca.SX.sym("za", nz), ca.SX.sym("ua", nu), ca.SX.sym("ub", nu), ca.SX.sym("p", npar), \
        ca.SX.sym("h")
    zz, points = za, []
    for j in range(substeps):
        points.append(zz)
        zz = _rk4(F, zz, ua + (ub - ua) * (j / substeps), ua + (ub - ua) * ((j + 1) / substeps), p, h / substeps)
    return ca.Function("interval", [za, ua, ub, p, h], [zz, ca.horzcat(*points)])


def _build(model: Model, prob: LimitedProblem, N: int, substeps: int, plants: int, n_eq: int,
           free_time: bool = False) -> _Nlp:
    """The NLP of ``prob``'s structure (see the module doc); bounds and values come at solve time. With
    ``free_time`` the interval ``h`` is a variable (the last) and the objective the duration ``N h`` plus
    ``reg`` (a parameter, the last) times the effort: the minimum time in one solve (:func:`solve_free_time`)."""
    import casadi as ca

    F, nz = _dynamics(model, prob)
    n, nu, npar = model.n, len(model.inputs), len(model.params)
    # A large plant's exact Hessian of the Lagrangian (the RK4 chain's operations above LBFGS_ABOVE) costs
    # minutes to form symbolically: IPOPT approximates it then (limited-memory BFGS), as CasADi users do.
    large = F.n_instructions() * N * substeps * plants > LBFGS_ABOVE
    Sym: Any = ca.MX if large else ca.SX
    step = _interval(F, nz, nu, npar, substeps).map(N)
    c = _limit_function(model, prob.limits)
    W, h = Sym.sym("w", nu, N + 1), Sym.sym("h")
    Zs = [Sym.sym(f"z{j}", nz, N + 1) for j in range(plants)]
    Ps = Sym.sym("p", npar, plants)
    du = (W[:, 1:] - W[:, :-1]) / h
    r = np.arange(substeps) / substeps
    u_pts = ca.kron(W[:, :-1], ca.DM(1 - r).T) + ca.kron(W[:, 1:], ca.DM(r).T)
    du_pts = ca.kron(du, ca.DM.ones(1, substeps))
    g_dyn, g_lim = [], []
    for j, Z in enumerate(Zs):
        z_next, inner = step(Z[:, :-1], W[:, :-1], W[:, 1:], ca.repmat(Ps[:, j], 1, N), h)
        g_dyn.append(ca.vec(Z[:, 1:] - z_next))
        if prob.limits.limits and (j == 0 or prob.worst_case is not None):
            cm = c.map(N * substeps)
            g_lim.append(ca.vec(cm(inner[:n, :], u_pts, du_pts, ca.repmat(Ps[:, j], 1, N * substeps))))
            # the end of each interval, with that interval's rate (a jerk jumps at the knots)
            g_lim.append(ca.vec(c.map(N)(Z[:n, 1:], W[:, 1:], du, ca.repmat(Ps[:, j], 1, N))))
    q = _gram(N)
    effort = 0.5 * sum(r * ca.mtimes([W[i, :], ca.DM(q), W[i, :].T])  # per unit of h
                       for i, r in enumerate(model.weights))
    x_vec = ca.vertcat(ca.vec(W), *[ca.vec(Z) for Z in Zs])
    par = ca.vertcat(h, ca.vec(Ps))
    g = ca.vertcat(*g_dyn, *g_lim)
    if free_time:
        reg = Sym.sym("reg")
        x_vec, par, obj = ca.vertcat(x_vec, h), ca.vertcat(ca.vec(Ps), reg), N * h + reg * effort * h
    elif prob.worst_case is None:
        obj = effort * h
    else:
        s, scale, uh, reg = Sym.sym("s"), Sym.sym("scale"), Sym.sym("uh", nu), Sym.sym("reg")
        C = Sym.sym("C", n_eq, n)
        E = _energy_function(model)
        g = ca.vertcat(g, *[E(Z[:n, -1], uh, Ps[:, j]) / scale - s for j, Z in enumerate(Zs)],
                       ca.mtimes(C, Zs[0][:n, -1]))
        x_vec, par = ca.vertcat(x_vec, s), ca.vertcat(par, scale, uh, reg, ca.vec(C))
        obj = s + reg * effort * h
    options = {**_IPOPT, "ipopt.hessian_approximation": "limited-memory"} if large else _IPOPT
    solver = ca.nlpsol("limited", "ipopt", {"x": x_vec, "p": par, "f": obj, "g": g}, options)
    chain = _interval(F, nz, nu, npar, substeps).mapaccum("chain", N)
    fine = _interval(F, nz, nu, npar, FINE_SUBSTEPS).mapaccum("fine", N)
    w_m, p_m, h_m, z_m = ca.MX.sym("w", nu, N + 1), ca.MX.sym("p", npar), ca.MX.sym("h"), ca.MX.sym("z0", nz)
    end = fine(z_m, w_m[:, :-1], w_m[:, 1:], p_m, h_m)[0][:, -1]
    fine_end = ca.Function("fine_end", [w_m, p_m, h_m, z_m], [end])
    n_lim = (N * substeps + N) * len(prob.limits.limits)
    return _Nlp(solver, N, substeps, nz, plants, n_lim, fine_end, chain)


def _gram(N: int) -> np.ndarray:
    """``int phi_i phi_j d(t/h)`` of the hat functions on N unit intervals, shape (N + 1, N + 1)."""
    q = np.zeros((N + 1, N + 1))
    i = np.arange(N)
    q[i, i] += 1 / 3
    q[i + 1, i + 1] += 1 / 3
    q[i, i + 1] += 1 / 6
    q[i + 1, i] += 1 / 6
    return q


def _energy_function(model: Model) -> Any:
    import casadi as ca

    n, nu, npar = model.n, len(model.inputs), len(model.params)
    X, U, P = ca.SX.sym("x", n), ca.SX.sym("u", nu), ca.SX.sym("p", npar)
    el = sp.lambdify((model.states, model.inputs, model.params), model.energy, modules=_casadi_modules())
    return ca.Function("E", [X, U, P], [ca.SX(el([X[i] for i in range(n)], [U[i] for i in range(nu)],
                                                   [P[i] for i in range(npar)]))])


def _nlp(prob: LimitedProblem, N: int, substeps: int, plants: int, n_eq: int = 0, free_time: bool = False) -> _Nlp:
    model = prob.model
    terms = None if prob.augmented is None else sp.srepr(tuple(prob.augmented[0]))
    key = (id(model), terms, tuple((lim.label, sp.srepr(lim.expr)) for lim in prob.limits.limits),
           prob.worst_case is not None, N, substeps, plants, n_eq, free_time)
    hit = _nlps.get(key)
    if hit is None or hit[0] is not model:
        hit = (model, _build(model, prob, N, substeps, plants, n_eq, free_time))
        _nlps[key] = hit
    return hit[1]


# --- solve --------------------------------------------------------------------------------------------


def _discretisation(prob: LimitedProblem, u_h: np.ndarray, plants: Sequence[Mapping[str, float]]) -> tuple[int, int]:
    N, substeps = _discretisation_for(prob.model, prob.xf, u_h, plants, prob.tf, per_period=40)
    return max(N, MIN_INTERVALS), substeps


def _start(prob: LimitedProblem, nlp: _Nlp, knots: np.ndarray, u_h: np.ndarray,
           warm: Trajectory | None) -> np.ndarray:
    """The input knots to start from: a previous plan's (rescaled in time) or the linear minimum-effort one."""
    if warm is not None and warm.knots.size >= 2:
        tau = knots / knots[-1]
        u = np.stack([np.interp(tau, warm.knots / warm.knots[-1], warm.u[:, i]) for i in range(warm.u.shape[1])],
                     axis=1)
    else:
        u = _guess(prob.model, prob.x0, prob.xf, u_h, prob.params, knots)
    if prob.effort_limit is not None:
        e = list(prob.model.effort_indices)
        gam = bounds(prob.model, prob.effort_limit)
        u[:, e] = np.clip(u[:, e], -gam, gam)
    return np.asarray(u, dtype=float)


def _states_along(nlp: _Nlp, u: np.ndarray, p: np.ndarray, h: float, z0: np.ndarray) -> np.ndarray:
    """The knots' states under the input ``u`` (N + 1, n_u), shape (N_z, N + 1) (the guess of the states)."""
    after = np.asarray(nlp.chain(z0, u[:-1].T, u[1:].T, p, h)[0])
    return np.hstack([z0[:, None], after])


def _bounds(prob: LimitedProblem, nlp: _Nlp, starts: Sequence[np.ndarray], C: np.ndarray) -> dict[str, np.ndarray]:
    """Variable bounds (effort limit, start states, the imposed end conditions) and constraint bounds."""
    model, nu, N, nz = prob.model, len(prob.model.inputs), nlp.N, nlp.nz
    lbw, ubw = np.full((N + 1, nu), -np.inf), np.full((N + 1, nu), np.inf)
    if prob.effort_limit is not None:
        e = list(model.effort_indices)
        gam = bounds(model, prob.effort_limit)
        lbw[:, e], ubw[:, e] = -gam, gam
    lbx, ubx = [lbw.ravel()], [ubw.ravel()]
    for z0 in starts:
        lo, hi = np.full((nz, N + 1), -np.inf), np.full((nz, N + 1), np.inf)
        lo[:, 0] = hi[:, 0] = z0
        if prob.augmented is not None:
            zf, keep = prob.augmented[3], prob.augmented[4]
            lo[keep, -1] = hi[keep, -1] = zf[keep]
        lbx.append(lo.T.ravel())
        ubx.append(hi.T.ravel())
    if prob.worst_case is not None:
        lbx.append(np.array([-np.inf]))
        ubx.append(np.array([np.inf]))
    per_point = len(prob.limits.limits)
    b = BACK_OFF if prob.worst_case is None else RANGE_BACK_OFF
    lo_lim = np.array([lim.lo * (1 - b) if lim.lo < 0 else lim.lo + b * (lim.hi - lim.lo)
                       for lim in prob.limits.limits])
    hi_lim = np.array([lim.hi * (1 - b) if lim.hi > 0 else lim.hi - b * (lim.hi - lim.lo)
                       for lim in prob.limits.limits])
    lim_copies = (nlp.plants if prob.worst_case is not None else 1) * (nlp.n_limits // max(per_point, 1))
    g_lo = [np.zeros(nz * N * nlp.plants), np.tile(lo_lim, lim_copies)]
    g_hi = [np.zeros(nz * N * nlp.plants), np.tile(hi_lim, lim_copies)]
    if prob.worst_case is not None:
        g_lo.append(np.full(nlp.plants, -np.inf))
        g_hi.append(np.zeros(nlp.plants))
        g_lo.append(C @ prob.xf)
        g_hi.append(C @ prob.xf)
    return {"lbx": np.concatenate(lbx), "ubx": np.concatenate(ubx), "lbg": np.concatenate(g_lo),
            "ubg": np.concatenate(g_hi)}


def _end_rows(prob: LimitedProblem, u_h: np.ndarray) -> np.ndarray:
    """A worst-case plan's end condition on the nominal plant, ``C x(tf) = C x_f``: rows (n_eq, n)."""
    wc = prob.worst_case
    assert wc is not None
    if wc.exact:
        return np.eye(prob.model.n)
    return _null_directions(prob.model, prob.xf, prob.params, u_h)


def _plants(prob: LimitedProblem) -> list[dict[str, float]]:
    return [dict(prob.params)] if prob.worst_case is None else _copies(prob.worst_case, prob.params)


def solve(prob: LimitedProblem, warm: Trajectory | None = None) -> LimitedOutcome:
    """The limited plan of ``prob`` (see the module doc), validated by re-simulation.

    A worst-case plan whose limits a plant of its range exceeds between the copies gets that plant as a
    copy of its own, and is solved again (at most :data:`MAX_LIMIT_EXCHANGES` times).
    """
    t0 = time.perf_counter()
    plants = _plants(prob)
    out = _solve_once(prob, plants, warm, t0)
    for _ in range(MAX_LIMIT_EXCHANGES if prob.worst_case is not None else 0):
        worst = out.extra.get("worst_plant")
        if out.success or out.trajectory is None or worst is None:
            break
        plants = plants + [worst]
        out = _solve_once(prob, plants, out.trajectory, t0)
    return out


MAX_LIMIT_EXCHANGES = 2


def _solve_once(prob: LimitedProblem, plants: list[dict[str, float]], warm: Trajectory | None,
                t0: float) -> LimitedOutcome:
    model = prob.model
    u_h = np.nan_to_num(holding_input(model, prob.xf, prob.params)[0])
    N, substeps = _discretisation(prob, u_h, plants)
    C = _end_rows(prob, u_h) if prob.worst_case is not None else np.zeros((0, model.n))
    nlp = _nlp(prob, N, substeps, len(plants), C.shape[0])
    h = prob.tf / N
    knots = np.linspace(0.0, prob.tf, N + 1)
    P = np.array([[pl[nm] for nm in model.param_names] for pl in plants]).T
    z0 = prob.augmented[2] if prob.augmented is not None else prob.x0
    u = _start(prob, nlp, knots, u_h, warm)
    x_init = [u.ravel()] + [_states_along(nlp, u, P[:, j], h, z0).T.ravel() for j in range(len(plants))]
    par = [np.array([h]), P.T.ravel()]
    if prob.worst_case is not None:
        x_init.append(np.array([1.0]))
        par += [np.array([_energy_scale(prob, u_h)]), u_h, np.array([1e-6 / max(prob.tf, 1e-9)]), C.T.ravel()]
    sol = nlp.solver(x0=np.concatenate(x_init), p=np.concatenate(par),
                     **_bounds(prob, nlp, [z0] * len(plants), C))
    status = str(nlp.solver.stats().get("return_status", "unknown"))
    w = np.asarray(sol["x"]).ravel()[:u.size].reshape(N + 1, len(model.inputs))
    if status not in SOLVED:
        return _not_solved(status, N, w, t0)
    return _validated(prob, nlp, knots, w, P, t0)


SOLVED = ("Solve_Succeeded", "Solved_To_Acceptable_Level")
"""IPOPT's return statuses of a solution."""


def _not_solved(status: str, N: int, w: np.ndarray, t0: float) -> LimitedOutcome:
    """The outcome of an NLP IPOPT did not solve (``w``: its last input knots)."""
    infeasible = status in ("Infeasible_Problem_Detected", "Restoration_Failed", "Local_Infeasibility")
    return LimitedOutcome(False, infeasible, f"IPOPT: {status}", intervals=N, seconds=time.perf_counter() - t0,
                          extra={"u": w})


FREE_TIME_REG = 1e-6
"""The effort's weight in the free-time objective ``N h + reg J``, as a fraction of the duration per unit of the
effort at the start (it makes the input unique on singular arcs and leaves the minimum time within 1e-6 of it)."""


def solve_free_time(prob: LimitedProblem, lower: float, upper: float, warm: Trajectory | None = None
                    ) -> LimitedOutcome:
    """The shortest plan of ``prob`` (not a worst case; ``prob.tf`` the duration to start from) as one NLP:
    the interval ``h`` free in ``[lower, upper] / N``, the objective the duration (and ``FREE_TIME_REG`` of
    the effort), every limit and end condition as in :func:`solve`; validated the same way, at the duration
    found (the trajectory's last knot)."""
    assert prob.worst_case is None, "a worst case has no shortest plan (its residual falls as the move lengthens)"
    t0 = time.perf_counter()
    model = prob.model
    u_h = np.nan_to_num(holding_input(model, prob.xf, prob.params)[0])
    N, substeps = _discretisation(prob, u_h, [dict(prob.params)])
    nlp = _nlp(prob, N, substeps, 1, 0, free_time=True)
    knots = np.linspace(0.0, prob.tf, N + 1)
    P = np.array([[prob.params[nm] for nm in model.param_names]]).T
    z0 = prob.augmented[2] if prob.augmented is not None else prob.x0
    u = _start(prob, nlp, knots, u_h, warm)
    h0 = prob.tf / N
    effort0 = max(effort_of(u, h0, model.weights), 1e-12)
    x_init = np.concatenate([u.ravel(), _states_along(nlp, u, P[:, 0], h0, z0).T.ravel(), [h0]])
    box = _bounds(prob, nlp, [z0], np.zeros((0, model.n)))
    box["lbx"], box["ubx"] = np.append(box["lbx"], lower / N), np.append(box["ubx"], upper / N)
    sol = nlp.solver(x0=x_init, p=np.concatenate([P.T.ravel(), [FREE_TIME_REG * prob.tf / effort0]]), **box)
    status = str(nlp.solver.stats().get("return_status", "unknown"))
    x = np.asarray(sol["x"]).ravel()
    w, tf = x[:u.size].reshape(N + 1, len(model.inputs)), float(x[-1]) * N
    if status not in SOLVED:
        return _not_solved(status, N, w, t0)
    return _validated(replace(prob, tf=tf), nlp, np.linspace(0.0, tf, N + 1), w, P, t0)


def _energy_scale(prob: LimitedProblem, u_h: np.ndarray) -> float:
    return max(float(residual_energy(prob.model, prob.x0, prob.xf, prob.params)), 1e-12)


def _validated(prob: LimitedProblem, nlp: _Nlp, knots: np.ndarray, w: np.ndarray, P: np.ndarray,
               t0: float) -> LimitedOutcome:
    """Re-simulate the plan: end conditions, and every limit on a 1 ms grid (a range's plants too)."""
    model, h = prob.model, float(knots[1] - knots[0])
    traj = _trajectory(model, prob.x0, knots, w, prob.params)
    goal_error = float(np.abs(traj.x[-1] - prob.xf).max())
    end_error, validation = goal_error, None
    if prob.augmented is not None:
        z0, zf, keep = prob.augmented[2], prob.augmented[3], prob.augmented[4]
        z_end = np.asarray(nlp.fine_end(w.T, P[:, 0], h, z0)).ravel()
        end_error = float(np.abs(z_end[keep] - zf[keep]).max()) if keep.any() else 0.0
    use = _use_on_grid(model, prob.limits, traj, prob.params, prob.effort_limit)
    extra: dict[str, Any] = {}
    if prob.worst_case is not None:
        validation = validate(MinimaxProblem(model, prob.x0, prob.xf, prob.tf, prob.effort_limit or math.inf,
                                             prob.params, prob.worst_case), knots, w)
        end_error = validation.unseen_goal_error
        on_range = _range_use(prob, knots, w)
        use = _worst_use(use, [u for _, u in on_range])
        extra["worst_plant"] = max(on_range, key=lambda pu: max((u.use for u in pu[1]), default=0.0))[0]
    over = [u for u in use if u.use > 1 + LIMIT_RTOL]
    ok = math.isfinite(end_error) and end_error <= prob.goal_tol and not over
    if prob.augmented is not None and prob.worst_case is None:
        ok = ok and goal_error <= prob.goal_tol
    what = "worst-case" if prob.worst_case is not None else "minimum-effort"
    if ok:
        message = (f"solved by the limited direct method ({what}, {nlp.N} input intervals, IPOPT; re-simulated: "
                   f"end error {end_error:.2g}, limits used up to {max((u.use for u in use), default=0):.4f})")
    elif over:
        message = "the re-simulated plan exceeds " + "; ".join(f"{u.bound} (peak {u.peak:.6g}, {u.use:.4f} of it)"
                                                             for u in over)
    else:
        message = f"the limited direct method leaves the end conditions {end_error:.3g} off (tolerance {prob.goal_tol:g})"
    return LimitedOutcome(ok, False, message, traj, goal_error, end_error, effort_of(w, h, model.weights),
                          float(np.abs(w[:, list(model.effort_indices)]).max()), use, validation, nlp.N,
                          time.perf_counter() - t0, extra)


def grid_samples(traj: Trajectory, period: float = 1e-3) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(t, x, u, du)`` of a direct plan on a grid of ``period`` s: states (K, n), input and its rate (K, n_u)."""
    tf = float(traj.knots[-1])
    t = np.linspace(0.0, tf, max(2, int(math.ceil(tf / period)) + 1))
    u = traj.inputs(t)
    slopes = np.diff(traj.u, axis=0) / np.maximum(np.diff(traj.knots), 1e-300)[:, None]
    idx = np.clip(np.searchsorted(traj.knots, t, side="right") - 1, 0, slopes.shape[0] - 1)
    return t, traj.states(t), u, slopes[idx]


def _use_on_grid(model: Model, limits: JointLimits, traj: Trajectory, params: Mapping[str, float],
                 effort_limit: EffortLimit) -> tuple[LimitUse, ...]:
    _, x, u, du = grid_samples(traj)
    p = np.array([params[nm] for nm in model.param_names])
    return limit_use(model, limits, x, u, du, p, effort_limit)


def _range_use(prob: LimitedProblem, knots: np.ndarray, w: np.ndarray
               ) -> list[tuple[dict[str, float], tuple[LimitUse, ...]]]:
    """Peak use of the limits on a grid of the worst-case range's plants (their fine re-simulations)."""
    assert prob.worst_case is not None
    return range_use(prob.model, prob.x0, prob.params, prob.worst_case, prob.limits, prob.effort_limit, (knots, w))


def range_use(model: Model, x0: np.ndarray, params: Mapping[str, float], wc: WorstCase, limits: JointLimits,
              effort_limit: EffortLimit, knots_u: tuple[np.ndarray, np.ndarray]
              ) -> list[tuple[dict[str, float], tuple[LimitUse, ...]]]:
    """Peak use of ``limits`` by the input ``knots_u`` (knots (K,), values (K, n_u)) from ``x0`` on a grid of the
    range's plants (:data:`RANGE_CHECK_POINTS` per range), each re-simulated finely: ``[(plant, uses)]``."""
    from itertools import product

    knots, w = knots_u
    per = RANGE_CHECK_POINTS[0] if len(wc.ranges) == 1 else RANGE_CHECK_POINTS[1]
    out = []
    for point in product(*[np.linspace(r.lo, r.hi, per) for r in wc.ranges]):
        pp = dict(params)
        pp.update({r.param: float(v) for r, v in zip(wc.ranges, point)})
        out.append((pp, _use_on_grid(model, limits, _trajectory(model, x0, knots, w, pp), pp, effort_limit)))
    return out


def _worst_use(nominal: tuple[LimitUse, ...], others: Sequence[tuple[LimitUse, ...]]) -> tuple[LimitUse, ...]:
    """Per limit, the largest use over the plants."""
    out = list(nominal)
    for uses in others:
        out = [a if a.use >= b.use else b for a, b in zip(out, uses)]
    return tuple(out)
