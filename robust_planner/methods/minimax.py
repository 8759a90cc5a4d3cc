"""Worst-case (minimax) robust plans: the smallest largest residual energy over a parameter range.

For uncertain parameters ``p`` in a box ``P = [lo_1, hi_1] x ...`` (one or two of the model's
parameters), an effort limit ``gamma`` and a duration ``tf``, the plan solves

.. math::
    \\min_{u}\\ \\max_{p \\in P}\\ E_p(x_p(t_f)) \\quad \\text{s.t.}\\quad
    \\dot x_p = f(x_p, u, p),\\ x_p(0) = x_0,\\ |u_e(t)| \\le \\gamma,\\
    N^T (x_{\\bar p}(t_f) - x_f) = 0

where ``E_p(x) = E(x, u_h, p) - E(x_f, u_h, p)`` is the residual energy of
:func:`robust_planner.dynamics.metrics.residual_energy` (the one metric of the project), ``\\bar p`` the
nominal parameters and ``N`` the directions of the state the energy does not see at the goal (the
null space of its Hessian: a flexible joint's common angle, a crane's cart position), so that the
move still goes where it is asked. With ``exact`` the nominal plant must end exactly at the goal,
``x_{\\bar p}(t_f) = x_f``.

Method (a direct method; validated on the nonlinear plant, never trusted as solved):

1. The input is piecewise linear on ``N`` equal intervals (knots ``w``, shape (N + 1, n_u)); within
   the limit at the knots it is within the limit everywhere.
2. The semi-infinite max over ``P`` is replaced by a finite set of plant copies (an even grid of
   the box plus the nominal plant), each integrated with RK4 (CasADi, exact derivatives).
3. Sequential convex programming with a trust region: each copy's end state is linearised in
   ``w``, ``x_p(t_f) ~ y_p + A_p dw``, and the subproblem ``min s`` s.t. ``E_p(y_p + A_p dw) <= s``
   (the energy itself, not a model of it), the end conditions and ``|dw| <= Delta`` is solved by
   IPOPT; steps are accepted by the ratio of actual to predicted decrease of an l1 merit function.
4. Exchange: the plan is re-simulated (DOP853, rtol 1e-10) on a fine grid of the box, local maxima
   are refined (bounded scalar search, or Nelder-Mead on a box), and a maximum above the copies'
   worst case becomes a new copy; repeated until the copies' worst case is the true one to
   ``EXCHANGE_RTOL``.

The reported worst case is always that of the re-simulation, never the optimiser's.
"""
from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass, field
from itertools import product
from typing import Any, Callable, Mapping, Sequence

import numpy as np
import numpy.typing as npt
import sympy as sp

from ..dynamics.codegen import vectorize
from ..errors import PlanInputError
from ..dynamics.metrics import residual_energy
from ..models.base import Model
from ..dynamics.rest import holding_input
from ..dynamics.sensitivity import parse_terms, worst_case_terms
from .effort import EffortLimit, bounds, reference
from .request import CheckedRequest
from .result import Plan, Status, WorstCaseDetails, outcome
from ..dynamics.pmp import nominal
from ..dynamics.profile import knot_input
from .casadi_code import compiled

__all__ = ["Range", "WorstCase", "MinimaxProblem", "worst_case_of", "solve_request", "Trajectory", "Validation", "MinimaxOutcome", "solve", "validate",
           "EXCHANGE_RTOL", "GRID_PER_AXIS"]

EXCHANGE_RTOL = 1e-2
"""The copies' worst case must be the re-simulated one to this relative tolerance."""
GRID_PER_AXIS = 7
"""Plant copies per uncertain parameter (an even grid, ends included; 5 per axis on a box)."""
VALIDATION_POINTS = (81, 25)
"""Re-simulated plants on the validation grid: for one parameter, per axis of a box."""
MAX_EXCHANGES = 5
MAX_SCP_ITERATIONS = 40
SCP_RTOL = 1e-4
STALL_STEPS, STALL_RTOL = 4, 2e-3
"""The iteration also stops when the last ``STALL_STEPS`` steps lowered the worst case by less than
``STALL_RTOL`` (relative) together: the worst case is then known to a fraction of a per cent."""
"""A convex step stops the iteration when it predicts less than this relative decrease."""
_TRACE = False


@dataclass(frozen=True)
class Range:
    """One uncertain parameter ``param`` in ``[lo, hi]`` (plant values, model units)."""

    param: str
    lo: float
    hi: float

    @property
    def label(self) -> str:
        return f"{self.param}={self.lo:g}:{self.hi:g}"


@dataclass(frozen=True)
class WorstCase:
    """What a worst-case plan is robust to: one or two :class:`Range` (a box), and ``exact`` at nominal."""

    ranges: tuple[Range, ...]
    exact: bool = False

    @property
    def params(self) -> tuple[str, ...]:
        return tuple(r.param for r in self.ranges)

    def describe(self) -> str:
        box = " x ".join(f"{r.param} in [{r.lo:g}, {r.hi:g}]" for r in self.ranges)
        return f"worst case over {box}" + (", exact at the nominal plant" if self.exact else "")


@dataclass(frozen=True)
class Trajectory:
    """A direct plan as data (picklable): piecewise-linear input and its re-simulated states.

    Attributes
    ----------
    knots : ndarray, shape (N + 1,)
        Input knot times (s), ``0 .. tf``.
    u : ndarray, shape (N + 1, n_u)
        Input at the knots (linear in between).
    t : ndarray, shape (K,)
        Sample times of the nominal re-simulation (s).
    x, dx : ndarray, shape (K, n)
        Nominal states and their derivatives there (a cubic Hermite interpolant between samples).
    """

    knots: np.ndarray
    u: np.ndarray
    t: np.ndarray
    x: np.ndarray
    dx: np.ndarray

    def inputs(self, t: npt.ArrayLike) -> np.ndarray:
        """Input at ``t`` (s), shape (len(t), n_u); zero outside ``[0, tf]``."""

        tt = np.atleast_1d(np.asarray(t, dtype=float))
        out = knot_input(self.knots, self.u)(tt)
        out[(tt < 0) | (tt > self.knots[-1])] = 0.0
        return out

    def states(self, t: npt.ArrayLike) -> np.ndarray:
        """Nominal states at ``t`` (s), shape (len(t), n) (clamped to ``[0, tf]``)."""
        from scipy.interpolate import CubicHermiteSpline

        tt = np.clip(np.atleast_1d(np.asarray(t, dtype=float)), self.t[0], self.t[-1])
        return np.asarray(CubicHermiteSpline(self.t, self.x, self.dx, axis=0)(tt))


@dataclass(frozen=True)
class Validation:
    """Worst case of a plan on the nonlinear plant, by re-simulation.

    Attributes
    ----------
    worst_energy : float
        Largest residual energy found over the box (model energy unit).
    worst_at : dict of str to float
        Where.
    grid : ndarray, shape (G, d)
        Parameter values re-simulated (d uncertain parameters), refinements included.
    energies : ndarray, shape (G,)
    nominal_energy : float
    goal_error : float
        The nominal plant's true end error, ``max |x(tf) - x_f|`` over every state.
    unseen_goal_error : float
        The end error the plan enforces: ``max |N^T (x(tf) - x_f)|`` over the states the residual energy
        does not see (``N``: a crane's cart position, a belt's mean position); with ``exact``, ``goal_error``.
    """

    worst_energy: float
    worst_at: dict[str, float]
    grid: np.ndarray
    energies: np.ndarray
    nominal_energy: float
    goal_error: float
    unseen_goal_error: float = math.nan


@dataclass(frozen=True)
class MinimaxOutcome:
    """Result of :func:`solve` (scipy's result-object pattern).

    Attributes
    ----------
    success : bool
        The optimiser converged and the re-simulated plan meets its end conditions.
    message : str
    trajectory : Trajectory or None
    validation : Validation or None
    copies : tuple of dict
        The plant copies of the last subproblem (parameter values by name).
    iterations : int
        Convex subproblems solved (all exchange rounds).
    exchanges : int
    knots : int
        Input intervals ``N``.
    """

    success: bool
    message: str
    trajectory: Trajectory | None = None
    validation: Validation | None = None
    copies: tuple[dict[str, float], ...] = ()
    iterations: int = 0
    exchanges: int = 0
    knots: int = 0
    cost: float = math.nan
    peak_effort: float = math.nan
    seconds: float = 0.0
    extra: dict[str, Any] = field(default_factory=dict)


# --- symbolic pieces, derived once per model --------------------------------------------------------

_CASADI_FUNCS = ("sin", "cos", "tan", "exp", "log", "sqrt", "tanh", "sinh", "cosh", "atan", "asin", "acos",
                 "atan2", "fabs", "sign", "floor", "ceil", "fmin", "fmax")


def _casadi_modules() -> list[Any]:
    import casadi as ca

    mods: dict[str, Any] = {name: getattr(ca, name) for name in _CASADI_FUNCS}
    mods.update({"Abs": ca.fabs, "Min": ca.fmin, "Max": ca.fmax, "pi": math.pi, "E": math.e,
                 "asinh": ca.asinh, "acosh": ca.acosh, "atanh": ca.atanh})
    return [mods]


@dataclass
class _Kernel:
    """CasADi functions of one model and discretisation (built once, reused for every copy)."""

    model: Model
    N: int
    substeps: int
    lin: Any  # (w (N+1, n_u) flattened, p, h, x0) -> (x(tf), dx(tf)/dw)
    energy: Any  # (x, u, p) -> E
    end: Any  # (w, p, h, x0) -> x(tf)
    fine: Any  # (w, p, h, x0) -> x after every substep, (n, N * substeps + 1)
    subproblems: dict[tuple[int, int], Any] = field(default_factory=dict)


_kernels: dict[tuple[int, str, int, int], _Kernel] = {}


def _kernel(model: Model, N: int, substeps: int) -> _Kernel:
    key = (id(model), model.name, N, substeps)
    hit = _kernels.get(key)
    if hit is not None and hit.model is model:
        return hit
    import casadi as ca

    n, nu, npar = model.n, len(model.inputs), len(model.params)
    X, U, P = ca.SX.sym("x", n), ca.SX.sym("u", nu), ca.SX.sym("p", npar)
    args = ([X[i] for i in range(n)], [U[i] for i in range(nu)], [P[i] for i in range(npar)])
    groups = (model.states, model.inputs, model.params)
    fl = sp.lambdify(groups, list(model.f), modules=_casadi_modules())
    el = sp.lambdify(groups, model.energy, modules=_casadi_modules())
    f = ca.Function("f", [X, U, P], [ca.vertcat(*[ca.SX(v) if not isinstance(v, ca.SX) else v
                                                  for v in fl(*args)])])
    energy = ca.Function("E", [X, U, P], [ca.SX(el(*args))])
    xa, ua, ub, h = ca.SX.sym("xa", n), ca.SX.sym("ua", nu), ca.SX.sym("ub", nu), ca.SX.sym("h")
    # one RK4 step with the input linear over it, compiled (the same for every N and substeps); the N intervals
    # of ``substeps`` steps each as one chain of N * substeps steps, the input interpolated at their ends
    sub_step = compiled(ca.Function("rk4_" + "".join(c if c.isalnum() else "_" for c in model.name), [xa, ua, ub, P, h], [_rk4(f, xa, ua, ub, P, h)]))
    w = ca.MX.sym("w", nu, N + 1)
    pm, hm, x0m = ca.MX.sym("p", npar), ca.MX.sym("h"), ca.MX.sym("x0", n)
    r = np.arange(substeps) / substeps
    wa = ca.kron(w[:, :-1], ca.DM(1 - r).T) + ca.kron(w[:, 1:], ca.DM(r).T)
    wb = ca.kron(w[:, :-1], ca.DM(1 - r - 1 / substeps).T) + ca.kron(w[:, 1:], ca.DM(r + 1 / substeps).T)
    states = sub_step.mapaccum("chain", N * substeps)(x0m, wa, wb, pm, hm / substeps)
    xT = states[:, -1]
    lin = ca.Function("lin", [ca.vec(w), pm, hm, x0m], [xT, ca.jacobian(xT, ca.vec(w))])
    end = ca.Function("end", [ca.vec(w), pm, hm, x0m], [xT])
    fine = ca.Function("fine", [ca.vec(w), pm, hm, x0m], [ca.horzcat(x0m, states)])
    kern = _Kernel(model, N, substeps, lin, energy, end, fine)
    _kernels[key] = kern
    return kern


MAP_THREADS = max(1, min(2, os.cpu_count() or 1))
"""Threads of CasADi's map over the plant copies (``"thread"`` parallelisation): each copy is computed alone,
so the results are those of a serial map (the double-pendulum crane's 31 plants: 0.71 s serial, 0.38 s on 2)."""


def mapped(fn: Any, count: int) -> Any:
    """``fn`` mapped over ``count`` columns, on :data:`MAP_THREADS` threads."""
    return fn.map(count, "thread", MAP_THREADS) if MAP_THREADS > 1 and count > 1 else fn.map(count)


def _rk4(f: Any, x: Any, ua: Any, ub: Any, p: Any, dt: Any) -> Any:
    """One RK4 step of ``dt`` with the input linear from ``ua`` to ``ub`` over it."""
    um = (ua + ub) / 2
    k1 = f(x, ua, p)
    k2 = f(x + dt / 2 * k1, um, p)
    k3 = f(x + dt / 2 * k2, um, p)
    k4 = f(x + dt * k3, ub, p)
    return x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def _subproblem(kern: _Kernel, copies: int, n_eq: int) -> Any:
    """IPOPT on the convex step: ``min s + reg |w + d|^2`` over ``(d, y_1..y_M, s)`` subject to

    ``y_j = Y_j + A_j d`` (the linearised end states, lifted so that the Hessian is block diagonal),
    ``on_j (E_j(y_j) / scale - s) <= on_j E_j(x_f) / scale``, ``C y_1 = 0`` and the bounds on ``d``.
    NLP parameters: ``Y`` (n, M), the ``A_j`` (n x nw each), parameters (n_p, M), holding input (n_u,),
    ``C`` (n_eq, n), energy scale, knots ``w`` (nw,), ``reg``, ``on`` (M,).
    """
    key = (copies, n_eq)
    if key in kern.subproblems:
        return kern.subproblems[key]
    import casadi as ca

    model = kern.model
    n, nu, npar = model.n, len(model.inputs), len(model.params)
    nw = nu * (kern.N + 1)
    d, s, ys = ca.SX.sym("d", nw), ca.SX.sym("s"), ca.SX.sym("ys", n, copies)
    Y = ca.SX.sym("y", n, copies)
    A = [ca.SX.sym(f"A{j}", n, nw) for j in range(copies)]
    Pp = ca.SX.sym("pp", npar, copies)
    uh, C = ca.SX.sym("uh", nu), ca.SX.sym("C", n_eq, n)
    scale, wv, reg = ca.SX.sym("scale"), ca.SX.sym("w", nw), ca.SX.sym("reg")
    on = ca.SX.sym("on", copies)  # 1 for a copy in use, 0 for a free slot
    g_lin = [ys[:, j] - Y[:, j] - ca.mtimes(A[j], d) for j in range(copies)]
    g_e = [on[j] * (kern.energy(ys[:, j], uh, Pp[:, j]) / scale - s) for j in range(copies)]
    g = ca.vertcat(*g_lin, *g_e, ca.mtimes(C, ys[:, 0]))
    # a vanishing effort term makes the optimum unique where the worst case does not care
    obj = s + reg * ca.sumsqr(wv + d)
    par = ca.vertcat(ca.vec(Y), *[ca.vec(a) for a in A], ca.vec(Pp), uh, ca.vec(C), scale, wv, reg, on)
    nlp = {"x": ca.vertcat(d, ca.vec(ys), s), "p": par, "f": obj, "g": g}
    opts: dict[str, Any] = {"ipopt.print_level": 0, "print_time": 0, "ipopt.sb": "yes", "ipopt.tol": 1e-9,
            "ipopt.max_iter": 300}
    solver = ca.nlpsol("minimax_step", "ipopt", nlp, opts)
    kern.subproblems[key] = solver
    return solver


_hessians: dict[int, tuple[Model, Callable[..., Any]]] = {}


def _null_directions(model: Model, xf: np.ndarray, params: Mapping[str, float], u_h: np.ndarray) -> np.ndarray:
    """Rows spanning the states the energy does not see at the goal (null space of its Hessian), (r, n)."""
    hit = _hessians.get(id(model))
    if hit is None or hit[0] is not model:
        hit = (model, vectorize((model.states, model.inputs, model.params),
                                sp.hessian(model.energy, model.states), "energy_hessian", matrix=True))
        _hessians[id(model)] = hit
    hess = hit[1]
    p = np.array([params[nm] for nm in model.param_names])
    H = np.asarray(hess(xf, u_h, p), dtype=float).reshape(model.n, model.n)
    _, sv, vt = np.linalg.svd(H)
    tol = 1e-9 * max(1.0, float(sv.max()))
    return vt[sv <= tol]


def _jacobians(model: Model, x: np.ndarray, u: np.ndarray, params: Mapping[str, float]
               ) -> tuple[np.ndarray, np.ndarray]:
    """``df/dx`` (n, n) and ``df/du`` (n, n_u) at ``(x, u)`` (the nominal system's compiled Jacobians)."""

    dyn = nominal(model)
    p = np.array([params[nm] for nm in model.param_names])
    n, nu = model.n, len(model.inputs)
    xa, ua = np.asarray(x, dtype=float), np.asarray(u, dtype=float)
    return (np.asarray(dyn.F_z(xa, ua, p), dtype=float).reshape(n, n),
            np.asarray(dyn.F_u(xa, ua, p), dtype=float).reshape(n, nu))


def _discretisation(model: Model, xf: np.ndarray, u_h: np.ndarray, params: Mapping[str, float],
                    wc: WorstCase, tf: float) -> tuple[int, int]:
    """Knot intervals ``N`` and RK4 substeps from the fastest mode over the box's corners."""
    corners = []
    for corner in product(*[(r.lo, r.hi) for r in wc.ranges]):
        pp = dict(params)
        pp.update(zip(wc.params, corner))
        corners.append(pp)
    return _discretisation_for(model, xf, u_h, corners, tf)


def _discretisation_for(model: Model, xf: np.ndarray, u_h: np.ndarray, plants: Sequence[Mapping[str, float]],
                        tf: float, per_period: int = 30) -> tuple[int, int]:
    """``N`` (``per_period`` intervals per period of the fastest mode of ``plants``, 60 to 200) and the
    RK4 substeps that keep ``h omega <= 0.25`` (2 to 8), from the plants linearised at the goal."""
    omega = 0.0
    for pp in plants:
        A, _ = _jacobians(model, xf, u_h, pp)
        omega = max(omega, float(np.abs(np.linalg.eigvals(A)).max()))
    periods = tf * omega / (2 * math.pi)
    N = int(min(200, max(60, math.ceil(per_period * periods))))
    h = tf / N
    substeps = int(min(8, max(2, math.ceil(h * omega / 0.25))))
    return N, substeps


def _guess(model: Model, x0: np.ndarray, xf: np.ndarray, u_h: np.ndarray, params: Mapping[str, float],
           knots: np.ndarray) -> np.ndarray:
    """The minimum-effort rest-to-rest input of the plant linearised at the goal, shape (N + 1, n_u).

    ``du(t) = -B^T exp(A^T (tf - t)) W^+ exp(A tf) (x0 - xf)`` with the Gramian
    ``W = int_0^tf exp(A s) B B^T exp(A^T s) ds`` (pseudo-inverse: uncontrollable directions get none).
    """
    from scipy.linalg import expm

    A, B = _jacobians(model, xf, u_h, params)
    n = model.n
    tf = float(knots[-1])
    block = np.zeros((2 * n, 2 * n))
    block[:n, :n], block[:n, n:], block[n:, n:] = -A, B @ B.T, A.T
    E = expm(block * tf)
    W = E[n:, n:].T @ E[:n, n:]
    c = np.linalg.pinv((W + W.T) / 2) @ (expm(A * tf) @ (x0 - xf))
    return np.array([u_h - B.T @ expm(A.T * (tf - t)) @ c for t in knots])


def _copies(wc: WorstCase, params: Mapping[str, float]) -> list[dict[str, float]]:
    """The nominal plant first, then an even grid over the box."""
    per = GRID_PER_AXIS if len(wc.ranges) == 1 else 5
    axes = [np.linspace(r.lo, r.hi, per) for r in wc.ranges]
    out = [dict(params)]
    for point in product(*axes):
        pp = dict(params)
        pp.update({nm: float(v) for nm, v in zip(wc.params, point)})
        if not all(math.isclose(pp[nm], params[nm], rel_tol=1e-12) for nm in wc.params):
            out.append(pp)
    return out


# --- re-simulation --------------------------------------------------------------------------------------

FINE_SUBSTEPS = 16
"""RK4 steps per input interval of the re-simulation (8x finer than the optimiser's at least)."""


def _simulate(model: Model, x0: np.ndarray, knots: np.ndarray, u: np.ndarray, plist: np.ndarray,
              every: bool = False) -> np.ndarray:
    """Re-simulate the plants of ``plist`` (shape (G, n_p)) under the input, all at once.

    RK4 with :data:`FINE_SUBSTEPS` steps per input interval (at least 8 times finer than the
    optimiser's copies; compiled by CasADi). Returns the end states, shape (n, G), or with ``every``
    the states after every fine step of the first plant, shape (n, N * FINE_SUBSTEPS + 1).
    """
    N = knots.size - 1
    kern = _kernel(model, N, FINE_SUBSTEPS)
    h = float(knots[1] - knots[0])
    flat = np.asarray(u, dtype=float).reshape(-1)
    if every:
        return np.asarray(kern.fine(flat, plist[0], h, np.asarray(x0, dtype=float)))
    G = plist.shape[0]
    out = mapped(kern.end, G)(flat, plist.T, h, np.asarray(x0, dtype=float))
    return np.asarray(out).reshape(model.n, G)


def _energies(prob: MinimaxProblem, knots: np.ndarray, u: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Re-simulated residual energy at each row of ``points`` (values of ``prob.wc.params``), shape (G,)."""
    model, params, names = prob.model, prob.params, prob.wc.params
    plist = np.array([[float(params[nm]) for nm in model.param_names] for _ in range(points.shape[0])])
    for j, nm in enumerate(names):
        plist[:, model.param_names.index(nm)] = points[:, j]
    XT = _simulate(model, prob.x0, knots, u, plist)
    out = np.empty(points.shape[0])
    for g in range(points.shape[0]):
        pp = dict(params)
        pp.update({nm: float(points[g, j]) for j, nm in enumerate(names)})
        out[g] = float(residual_energy(model, XT[:, g], prob.xf, pp))
    return out


def validate(prob: MinimaxProblem, knots: np.ndarray, u: np.ndarray, null: np.ndarray | None = None) -> Validation:
    """Worst residual energy of the input over the box, on the nonlinear plant (see the module doc).

    A fine grid (:data:`VALIDATION_POINTS`) is re-simulated; around each of the three largest local
    maxima the maximum is refined (:func:`_refine_peaks` in one parameter, Nelder-Mead clipped to the
    box in two), so that a peak between grid points is not missed.
    """
    model, x0, xf, params, wc = prob.model, prob.x0, prob.xf, prob.params, prob.wc
    names = wc.params
    lo = np.array([r.lo for r in wc.ranges])
    hi = np.array([r.hi for r in wc.ranges])
    if len(names) == 1:
        grid = np.linspace(lo[0], hi[0], VALIDATION_POINTS[0])[:, None]
    else:
        axes = [np.linspace(lo[j], hi[j], VALIDATION_POINTS[1]) for j in range(len(names))]
        grid = np.array(list(product(*axes)))
    energies = _energies(prob, knots, u, grid)
    peaks = _local_maxima(energies, grid, len(names))[:3]
    if len(names) == 1:
        extra_pts, extra_e = _refine_peaks(lambda pts: _energies(prob, knots, u, pts[:, None]), grid[:, 0],
                                           energies, peaks)
    else:
        extra_pts, extra_e = _refine_box(lambda pts: _energies(prob, knots, u, pts), grid, energies, peaks, lo, hi)
    if extra_pts.size:
        grid = np.vstack([grid, extra_pts.reshape(-1, len(names))])
        energies = np.concatenate([energies, extra_e])
    k = int(np.argmax(energies))
    xT = _simulate(model, x0, knots, u, np.array([[params[nm] for nm in model.param_names]]))[:, 0]
    nominal_e = float(residual_energy(model, xT, xf, params))
    err = xT - xf
    goal_error = float(np.abs(err).max())
    unseen = goal_error if wc.exact else (float(np.abs(null @ err).max()) if null is not None and null.size else 0.0)
    return Validation(float(energies[k]), {nm: float(grid[k, j]) for j, nm in enumerate(names)}, grid,
                      energies, nominal_e, goal_error, unseen)


REFINE_SPREAD = 1.0 / 8.0
"""The second round of :func:`_refine_peaks` samples the first vertex and this part of a grid step either side."""


def _vertex(xs: np.ndarray, es: np.ndarray, a: float, b: float) -> float:
    """The maximum of the parabola through three samples ``(xs, es)`` (shape (3,)), clipped to ``[a, b]``; the
    best sample where the parabola has no maximum (it opens upwards, or the samples are equal)."""
    c2, c1, _ = np.polyfit(xs - xs[1], es, 2)
    if not c2 < 0:
        return float(xs[int(np.argmax(es))])
    return float(np.clip(xs[1] - c1 / (2 * c2), a, b))


def _refine_peaks(energy: Callable[[np.ndarray], np.ndarray], axis: np.ndarray, values: np.ndarray,
                  peaks: Sequence[int]) -> tuple[np.ndarray, np.ndarray]:
    """The maxima of a smooth energy near the grid's local maxima ``peaks``, all peaks in each re-simulation.

    ``axis`` (G,) is the even grid of one parameter and ``values`` (G,) the energies there; ``energy(points)``
    re-simulates points of shape (P,). Each peak's maximum lies within a grid step of its grid point (in the
    box): the parabola through the grid point and its neighbours (the two nearest to an end of the box) puts
    it at a vertex ``v1``; ``v1`` and ``v1 +- REFINE_SPREAD`` steps are re-simulated, and the parabola through
    them gives ``v2``, re-simulated too. Near a smooth maximum the first vertex is off by O(step^2) and the
    second by far less, so the value is that of the true maximum to ~1e-9 relative (a bounded Brent search
    to the same place re-simulates one point at a time, ten times as often). Returns the points (R,) and
    their energies (R,); the caller keeps the largest of grid and refinements, so the refinement never
    lowers the worst case.
    """
    if not peaks:
        return np.empty(0), np.empty(0)
    G, step = axis.size, float(axis[1] - axis[0])
    lo, hi = float(axis[0]), float(axis[-1])
    bounds, first = [], []
    for i in peaks:
        j = min(max(i, 1), G - 2)  # the three grid points around i, inside the grid
        bounds.append((max(lo, axis[i] - step), min(hi, axis[i] + step)))
        first.append(_vertex(axis[j - 1:j + 2], values[j - 1:j + 2], *bounds[-1]))
    spread = REFINE_SPREAD * step
    trial = np.array([[np.clip(v - spread, *ab), v, np.clip(v + spread, *ab)] for v, ab in zip(first, bounds)])
    e_trial = energy(trial.reshape(-1)).reshape(trial.shape)
    second = []
    for xs, es, ab in zip(trial, e_trial, bounds):
        distinct = np.unique(xs).size == 3
        second.append(_vertex(xs, es, *ab) if distinct else float(xs[int(np.argmax(es))]))
    last = np.array(second)
    e_last = energy(last)
    return np.concatenate([trial.reshape(-1), last]), np.concatenate([e_trial.reshape(-1), e_last])


def _refine_box(energy: Callable[[np.ndarray], np.ndarray], grid: np.ndarray, values: np.ndarray,
                peaks: Sequence[int], lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The maxima near the grid's local maxima ``peaks`` of a box (``grid`` (G, 2), ``values`` (G,)), by
    Nelder-Mead clipped to the box ``[lo, hi]`` (shape (2,)); ``energy(points)`` re-simulates points (P, 2).
    Returns the points (R, 2) and their energies (R,)."""
    from scipy.optimize import minimize

    def one(point: np.ndarray) -> float:
        return float(energy(np.clip(np.asarray(point, dtype=float), lo, hi)[None, :])[0])

    pts, es = [], []
    for i in peaks:
        r = minimize(lambda v: -one(v), grid[i], method="Nelder-Mead",
                     options={"xatol": 1e-5, "fatol": 1e-3 * max(values[i], 1e-300), "maxiter": 60})
        pts.append(np.clip(r.x, lo, hi))
        es.append(-float(r.fun))
    return np.array(pts), np.array(es)


def _local_maxima(values: np.ndarray, grid: np.ndarray, dims: int) -> list[int]:
    """Indices of the grid's local maxima, largest first."""
    if dims == 2:  # the refinements appended after the square grid are not grid points
        side = int(math.isqrt(values.size))
        while side * side > values.size:
            side -= 1
        values = values[: side * side]
    G = values.size
    if dims == 1:
        idx = [i for i in range(G) if (i == 0 or values[i] >= values[i - 1]) and
               (i == G - 1 or values[i] >= values[i + 1])]
    else:
        side = int(math.isqrt(G))
        V = values.reshape(side, side)
        idx = []
        for a in range(side):
            for b in range(side):
                nb = V[max(0, a - 1):a + 2, max(0, b - 1):b + 2]
                if V[a, b] >= nb.max():
                    idx.append(a * side + b)
    return sorted(idx, key=lambda i: -values[i])


# --- the solve -----------------------------------------------------------------------------------------

def check(model: Model, wc: WorstCase, effort_limit: EffortLimit, params: Mapping[str, float]) -> None:
    """Input checks before any solving (:class:`PlanInputError` with what was expected and what came)."""
    if effort_limit is None:
        raise PlanInputError("worst-case terms (NAME=LO:HI) need an effort limit: without one the worst case "
                             "falls without bound as the effort grows")
    if not 1 <= len(wc.ranges) <= 2:
        raise PlanInputError(f"worst-case plans take one or two ranges (a box), got {len(wc.ranges)}")
    for r in wc.ranges:
        if not params[r.param] or not (r.lo <= params[r.param] <= r.hi):
            raise PlanInputError(f"the range {r.label} must contain the planned value {r.param}="
                                 f"{params[r.param]:g}")


@dataclass(frozen=True)
class MinimaxProblem:
    """A worst-case plan to make (the module doc's problem).

    Attributes
    ----------
    model : Model
    x0, xf : ndarray, shape (n,)
        Start and goal (rest) states.
    tf : float
        Duration (s).
    effort_limit : float or tuple of float
        ``gamma``, ``|u_e| <= gamma`` on every effort input, or one bound per effort input (effort units,
        :mod:`robust_planner.methods.effort`).
    params : mapping of str to float
        The nominal (planned) parameters, all of them.
    wc : WorstCase
    """

    model: Model
    x0: np.ndarray
    xf: np.ndarray
    tf: float
    effort_limit: float | tuple[float, ...]
    params: Mapping[str, float]
    wc: WorstCase

    def __post_init__(self) -> None:
        object.__setattr__(self, "x0", np.asarray(self.x0, dtype=float))
        object.__setattr__(self, "xf", np.asarray(self.xf, dtype=float))


@dataclass(frozen=True)
class _Discrete:
    """The problem on its grid: ``N`` RK4 intervals (``substeps`` each) with the input at the knots, the
    kernel, the input bounds, the holding input at the goal and the directions the residual energy misses."""

    N: int
    substeps: int
    kern: _Kernel
    knots: np.ndarray
    lo_b: np.ndarray
    hi_b: np.ndarray
    u_h: np.ndarray
    null: np.ndarray
    C: np.ndarray
    """Rows of the end conditions imposed on the nominal plant (all states with ``exact``, else ``null``)."""

    @property
    def h(self) -> float:
        return float(self.knots[-1] / self.N)

    @property
    def nw(self) -> int:
        return int(self.lo_b.size)

    def flat(self, a: np.ndarray) -> np.ndarray:
        """(N+1, n_u) -> casadi's (n_u, N+1) as a vector."""
        return np.asarray(a, dtype=float).reshape(-1)

    def unflat(self, v: Any) -> np.ndarray:
        return np.asarray(v).reshape(self.lo_b.shape)


@dataclass
class _Scp:
    """The sequential convex programme's iterate: the input at the knots, the trust region ``delta`` (effort
    units), the exact-penalty weight ``mu`` of the end conditions, the convex steps taken."""

    w: np.ndarray
    delta: float
    mu: float = 0.0
    iterations: int = 0


@dataclass(frozen=True)
class _Batch:
    """The plant copies of one exchange round, in a subproblem of ``slots`` copies (free slots nominal)."""

    M: int
    slots: int
    sub: Any
    Pv: np.ndarray
    on: np.ndarray
    e_goal: np.ndarray
    lin_m: Any


def solve(prob: MinimaxProblem, warm: Trajectory | None = None, max_seconds: float = math.inf) -> MinimaxOutcome:
    """The worst-case plan of ``prob`` (the module doc): sequential convex programming on plant copies, the
    re-simulated worst case over the box exchanged into the copies until it agrees with theirs.

    ``warm``: a plan to start from (its input is rescaled to ``tf``), e.g. at a neighbouring duration.
    Its ``validation`` is the re-simulated worst case.
    """
    t0 = time.perf_counter()
    d = _discrete(prob)
    state = _Scp(w=_start(prob, d, warm), delta=0.5 * reference(prob.effort_limit))
    copies = _copies(prob.wc, prob.params)
    exchanges = 0
    while True:
        cur = _convex_steps(prob, d, _batch(prob, d, copies), state, t0 + max_seconds)
        if cur is None:
            return MinimaxOutcome(False, f"over the time budget of {max_seconds:g} s", knots=d.N,
                                  iterations=state.iterations, seconds=time.perf_counter() - t0)
        validation = validate(prob, d.knots, state.w, d.null)
        if validation.worst_energy <= cur * (1 + EXCHANGE_RTOL) or exchanges >= MAX_EXCHANGES:
            break
        exchanges += 1
        copies += _exchanged(prob, validation, cur)
        state.delta = max(state.delta, 0.05 * reference(prob.effort_limit))
    return _outcome(prob, d, state, validation, (tuple(copies), exchanges, cur), t0)


def _discrete(prob: MinimaxProblem) -> _Discrete:
    model, xfa, params = prob.model, prob.xf, prob.params
    n, nu = model.n, len(model.inputs)
    u_h = np.nan_to_num(holding_input(model, xfa, params)[0])
    null = _null_directions(model, xfa, params, u_h)
    C = np.eye(n) if prob.wc.exact else (null if null.size else np.zeros((0, n)))
    N, substeps = _discretisation(model, xfa, u_h, params, prob.wc, prob.tf)
    lo_b, hi_b = np.full((N + 1, nu), -np.inf), np.full((N + 1, nu), np.inf)
    e_idx = list(model.effort_indices)
    b = bounds(model, prob.effort_limit)
    lo_b[:, e_idx], hi_b[:, e_idx] = -b, b  # every effort input, its own bound
    return _Discrete(N, substeps, _kernel(model, N, substeps), np.linspace(0.0, prob.tf, N + 1), lo_b, hi_b, u_h,
                     null, C)


def _start(prob: MinimaxProblem, d: _Discrete, warm: Trajectory | None) -> np.ndarray:
    """The first iterate: ``warm``'s input rescaled to ``tf``, else the guess; within the bounds."""
    nu = len(prob.model.inputs)
    if warm is not None:
        tau = warm.knots / warm.knots[-1]
        w = np.stack([np.interp(d.knots / prob.tf, tau, warm.u[:, j]) for j in range(nu)], axis=1)
    else:
        w = _guess(prob.model, prob.x0, prob.xf, d.u_h, prob.params, d.knots)
    return np.asarray(np.clip(w, d.lo_b, d.hi_b), dtype=float)


def _batch(prob: MinimaxProblem, d: _Discrete, copies: Sequence[Mapping[str, float]]) -> _Batch:
    """The subproblem of ``copies``: they come in sizes of 4 (few builds, little waste)."""
    names = prob.model.param_names
    M = len(copies)
    slots = M + (-M) % 4
    Pv = np.array([[c[nm] for nm in names] for c in copies] +
                  [[prob.params[nm] for nm in names]] * (slots - M)).T  # (n_p, slots): free slots nominal
    e_goal = np.array([float(d.kern.energy(prob.xf, d.u_h, Pv[:, j])) for j in range(slots)])
    return _Batch(M, slots, _subproblem(d.kern, slots, d.C.shape[0]), Pv, np.r_[np.ones(M), np.zeros(slots - M)],
                  e_goal, mapped(d.kern.lin, M))


def _linearise(prob: MinimaxProblem, d: _Discrete, b: _Batch, wk: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray, float]:
    """End-state errors ``Y`` (n, slots), their Jacobians ``A`` (n, slots, nw) and the copies' worst energy."""
    n = prob.model.n
    xT, J = b.lin_m(d.flat(wk), b.Pv[:, :b.M], d.h, prob.x0)
    Y = np.zeros((n, b.slots))
    A = np.zeros((n, b.slots, d.nw))
    Y[:, :b.M] = np.asarray(xT) - prob.xf[:, None]
    A[:, :b.M] = np.asarray(J).reshape(n, b.M, d.nw)
    e = [float(d.kern.energy(Y[:, j] + prob.xf, d.u_h, b.Pv[:, j])) - b.e_goal[j] for j in range(b.M)]
    return Y, A, max(e)


def _convex_steps(prob: MinimaxProblem, d: _Discrete, b: _Batch, state: _Scp, deadline: float) -> float | None:
    """Trust-region steps on the copies of ``b`` until the predicted decrease is negligible, the region
    collapses or the worst case stalls; the copies' worst energy at ``state.w`` (None past ``deadline``)."""
    limit = reference(prob.effort_limit)
    Y, A, cur = _linearise(prob, d, b, state.w)
    history = [cur]
    for _ in range(MAX_SCP_ITERATIONS):
        if time.perf_counter() > deadline:
            return None
        dw, pred = _convex_step(prob, d, b, state, (Y, A, cur))
        phi0 = cur + state.mu * float(np.abs(d.C @ Y[:, 0]).sum())
        wn = np.clip(state.w + dw, d.lo_b, d.hi_b)
        Yn, An, new = _linearise(prob, d, b, wn)
        phi1 = new + state.mu * float(np.abs(d.C @ Yn[:, 0]).sum())
        predicted = phi0 - pred
        rho = (phi0 - phi1) / predicted if predicted > 0 else -1.0
        step = float(np.abs(dw).max())
        if _TRACE:
            print(f"scp pred {pred:.6e} cur {cur:.6e} new {new:.6e} mu {state.mu:.2e} rho {rho:.3f} "
                  f"delta {state.delta:.2e} step {step:.2e} {b.sub.stats()['return_status']}")
        if rho > 0.1:
            state.w, Y, A, cur = wn, Yn, An, new
        if rho > 0.75 and step > 0.9 * state.delta:
            state.delta = min(2 * state.delta, 2 * limit)
        elif rho < 0.25:
            state.delta *= 0.25
        history.append(cur)
        stalled = len(history) > STALL_STEPS and history[-STALL_STEPS - 1] - cur <= STALL_RTOL * cur
        if predicted <= SCP_RTOL * phi0 or state.delta < 1e-7 * limit or stalled:
            break
    return cur


def _convex_step(prob: MinimaxProblem, d: _Discrete, b: _Batch, state: _Scp,
                 lin: tuple[np.ndarray, np.ndarray, float]) -> tuple[np.ndarray, float]:
    """One convex subproblem at the linearisation ``lin = (Y, A, cur)``: the step ``dw`` and the predicted
    worst energy; raises the penalty ``state.mu`` to twice the end conditions' multipliers."""
    Y, A, cur = lin
    n, slots, nw = prob.model.n, b.slots, d.nw
    scale = max(cur, 1e-300)
    reg = 1e-9 / (d.N * reference(prob.effort_limit) ** 2)
    pv = np.concatenate([Y.reshape(-1, order="F")] + [A[:, j, :].reshape(-1, order="F") for j in range(slots)] +
                        [b.Pv.reshape(-1, order="F"), d.u_h, d.C.reshape(-1, order="F"), [scale],
                         d.flat(state.w), [reg], b.on])
    free = np.full(n * slots, np.inf)
    lbx = np.concatenate([np.maximum(d.flat(d.lo_b - state.w), -state.delta), -free, [-np.inf]])
    ubx = np.concatenate([np.minimum(d.flat(d.hi_b - state.w), state.delta), free, [np.inf]])
    lbg = np.concatenate([np.zeros(n * slots), -np.inf * np.ones(slots), np.zeros(d.C.shape[0])])
    ubg = np.concatenate([np.zeros(n * slots), b.on * b.e_goal / scale, np.zeros(d.C.shape[0])])
    x_init = np.concatenate([np.zeros(nw), Y.reshape(-1, order="F"), [1.0]])
    r = b.sub(x0=x_init, p=pv, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
    state.iterations += 1
    sol = np.asarray(r["x"]).ravel()
    lam = np.abs(np.asarray(r["lam_g"]).ravel()[n * slots + slots:]) * scale
    state.mu = max(state.mu, 2.0 * float(lam.max()) if lam.size else 0.0)
    return d.unflat(sol[:nw]), float(sol[-1]) * scale


def _exchanged(prob: MinimaxProblem, validation: Validation, e_copies: float) -> list[dict[str, float]]:
    """Every re-simulated local maximum above the copies' worst case ``e_copies`` becomes a copy (three at most)."""
    out = []
    for i in _local_maxima(validation.energies, validation.grid, len(prob.wc.ranges))[:3]:
        if validation.energies[i] > e_copies * (1 + EXCHANGE_RTOL):
            pp = dict(prob.params)
            pp.update({nm: float(validation.grid[i, j]) for j, nm in enumerate(prob.wc.params)})
            out.append(pp)
    return out


def _outcome(prob: MinimaxProblem, d: _Discrete, state: _Scp, validation: Validation,
             rounds: tuple[tuple[dict[str, float], ...], int, float], t0: float) -> MinimaxOutcome:
    """The outcome of the final iterate; ``rounds``: the copies, the exchanges and the copies' worst energy."""
    copies, exchanges, e_copies = rounds
    model, wc, w = prob.model, prob.wc, state.w
    traj = _trajectory(model, prob.x0, d.knots, w, prob.params)
    tol = goal_tolerance(prob.x0, prob.xf)
    ok = validation.unseen_goal_error <= tol
    message = (f"{wc.describe()}: worst residual energy {validation.worst_energy:.4g} at "
               + ", ".join(f"{k}={v:.4g}" for k, v in validation.worst_at.items())
               + f" (re-simulated, {validation.grid.shape[0]} plants), {len(copies)} plant copies, "
               f"{state.iterations} convex steps")
    if not ok:
        message = (f"the nominal plant misses its end conditions by {validation.unseen_goal_error:.3g} (tolerance "
                   f"{tol:.3g}: {GOAL_RTOL:g} of the move, at least {GOAL_ATOL:g}); a longer duration, or the range "
                   "with `exact` (the nominal plant brought exactly to the goal), meets them; " + message)
    e_idx = list(model.effort_indices)
    return MinimaxOutcome(ok, message, traj, validation, copies, state.iterations, exchanges, d.N,
                          effort_of(w, d.h, model.weights), float(np.abs(w[:, e_idx]).max()),
                          time.perf_counter() - t0, {"substeps": d.substeps, "copies_worst": float(e_copies)})


def worst_case_of(model: Model, robust: Sequence[str]) -> WorstCase | None:
    """The worst-case ranges (``NAME=LO:HI``) and ``exact`` flag of the robustness terms; None without range terms."""
    terms = parse_terms(model, tuple(robust))
    if not worst_case_terms(terms):
        return None
    return WorstCase(tuple(Range(t.param, float(t.value or 0.0), float(t.hi or 0.0)) for t in terms
                           if t.kind == "range"), exact=any(t.kind == "exact" for t in terms))


def solve_request(req: CheckedRequest) -> Plan:
    """The worst-case (minimax) plan of a checked request with range terms, as a :class:`Plan`.

    Raises :class:`PlanInputError` when the terms need what the request lacks (an effort limit, a range holding
    the planned value).
    """
    wc = worst_case_of(req.model, req.robust)
    assert wc is not None, "solve_request needs worst-case terms"
    check(req.model, wc, req.effort_limit, req.params)
    assert req.effort_limit is not None
    warm = req.guess.trajectory if req.guess is not None else None
    out = solve(MinimaxProblem(req.model, req.x0, req.xf, req.duration, req.effort_limit, req.params, wc), warm=warm)
    fields: dict[str, Any] = dict(solve_time_s=time.perf_counter() - req.t_start, mesh_size=out.knots)
    if out.trajectory is None or out.validation is None:
        return outcome(req, Status.NOT_CONVERGED, out.message, **fields)
    v = out.validation
    return outcome(req, Status.SUCCESS if out.success else Status.VALIDATION_FAILED, out.message, cost=out.cost,
                   peak_effort=out.peak_effort, goal_error=v.goal_error,
                   details=WorstCaseDetails(out.trajectory, v.worst_energy, tuple(v.worst_at.items()),
                                            v.unseen_goal_error), **fields)


GOAL_ATOL = 1e-6
"""(state units) The end-condition tolerance of a worst-case plan for a small move ..."""
GOAL_RTOL = 1e-5
"""... and its part of the move ``max |x_f - x_0|`` for a large one: it scales with the model's units."""


def goal_tolerance(x0: np.ndarray, xf: np.ndarray) -> float:
    """The end-condition tolerance of a move from ``x0`` to ``xf`` (shape (n,)): :data:`GOAL_ATOL`, or
    :data:`GOAL_RTOL` of the move when that is larger."""
    move = float(np.max(np.abs(np.asarray(xf, dtype=float) - np.asarray(x0, dtype=float)))) if len(xf) else 0.0
    return max(GOAL_ATOL, GOAL_RTOL * move)


def effort_of(u: np.ndarray, h: float, weights: Sequence[float] | None = None) -> float:
    """``J = 1/2 int u^T R u dt`` of a piecewise-linear input, exactly (knots ``u``, shape (N + 1, n_u), spacing
    ``h``; ``R = diag(weights)``, the identity by default)."""
    per = ((u[:-1] ** 2 + u[:-1] * u[1:] + u[1:] ** 2) * h / 3.0).sum(axis=0)
    return float(0.5 * (per @ (np.ones(per.size) if weights is None else np.asarray(weights, dtype=float))))


def _trajectory(model: Model, x0: np.ndarray, knots: np.ndarray, w: np.ndarray,
                params: Mapping[str, float]) -> Trajectory:
    """The nominal re-simulation at every fine step, with its derivatives (Hermite data)."""
    p = np.array([[params[nm] for nm in model.param_names]])
    x = _simulate(model, x0, knots, w, p, every=True).T  # (K, n)
    t = np.linspace(0.0, float(knots[-1]), x.shape[0])
    uu = np.stack([np.interp(t, knots, w[:, j]) for j in range(w.shape[1])], axis=0)

    dx = np.asarray(nominal(model).F(x.T, uu, p[0])).T
    return Trajectory(knots.copy(), w.copy(), t, x, dx)
