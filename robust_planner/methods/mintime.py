"""Minimum-time plans by switching times: the fast path of ``--duration auto``.

At the shortest duration ``t*`` at which the end conditions can be met with ``|u_e| <= gamma``, the
input that meets them is bang-bang (Pontryagin: for an input-affine plant the Hamiltonian is linear in
``u``): ``u_e(t) = s_i gamma`` on arcs ``(tau_{i-1}, tau_i)``, ``s_i = +-1``. A collocation solve of the
smoothed problem near ``t*`` needs thousands of mesh nodes to resolve the switches; parametrised by
its arc durations ``d = (d_1, ..., d_m)`` (``t_f = sum d_i``) the same problem is small:

.. math::
    \\min_{d \\ge 0}\\ \\sum_i d_i \\quad\\text{s.t.}\\quad z(t_f; d)_K = z_{f,K}

for the kept end conditions ``K`` of the augmented state ``z`` (plant and sensitivities or copies,
:mod:`robust_planner.dynamics.sensitivity`; the conditions analysis of :mod:`robust_planner.methods.collocation` decides
``K``).

Method:

1. The switching structure (the signs ``s_i`` and first durations) comes from the linearised
   problem's least-peak input at the duration where it meets the limit
   (:func:`robust_planner.dynamics.linear.min_peak_input`, a linear program): it is bang-bang there.
2. ``z(t_f; d)`` by RK4, ``ARC_STEPS`` steps of ``d_i / ARC_STEPS`` per arc (CasADi, the step compiled
   to C with its exact first derivatives, :mod:`robust_planner.methods.casadi_code`). A feasible start
   first (bounded least squares on the end conditions), then the program by IPOPT (a quasi-Newton
   Hessian). Arcs may shrink to zero length. For large limits, continuation in the limit
   (:func:`continued`).
3. Defect correction: the end state is re-integrated accurately (DOP853, rtol 1e-11, restarted at every
   switch) and the program solved again with the constraint shifted by the difference, until the
   accurate end state meets the kept conditions to ``goal_tol``.
4. Optimality check (first-order, Pontryagin's switching function, :func:`violations`): with the
   program's multipliers ``nu``, the gradient of ``nu^T z(t_f)_K`` with respect to the input on every
   RK4 step must not point out of the limit, ``s_i dL/du <= 0``; where it does a switch is missing and
   the plan is not returned.

Only for one input (the effort input); otherwise, or when any step fails, the caller keeps its
collocation search. The plan is validated like every other: the returned end-state error is the
accurate re-simulation's.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace
from typing import Any, Callable, Mapping, Sequence

import numpy as np
import numpy.typing as npt

from ..models.base import Model
from .casadi_code import compiled
from .minimax import Trajectory, _casadi_modules, _rk4
from ..dynamics.pmp import derive

__all__ = ["MinTimeOutcome", "SwitchingProblem", "arcs_from_input", "solve", "solve_from_input", "continued", "violations",
           "ARC_STEPS"]

ARC_STEPS = 24
"""RK4 steps per arc in the optimiser (the accurate re-integration corrects what they miss)."""
MAX_CORRECTIONS = 5
"""Defect-correction rounds."""
SHORTEST_ARC = 1e-6
"""Arcs shorter than this fraction of the duration are dropped from the result (when the end conditions
still hold to ``goal_tol`` without them)."""
FEASIBLE_START_TOL = 1e-6
"""A structure is tried by IPOPT only when least squares bring its end conditions this close (s)."""
SAMPLES_PER_ARC = 200
"""Nominal states stored per arc (cubic Hermite data of the returned trajectory)."""


@dataclass(frozen=True)
class MinTimeOutcome:
    """Result of :func:`solve` (scipy's result-object pattern).

    Attributes
    ----------
    success : bool
        IPOPT converged, the switching function agrees with the arcs' signs, and the accurately
        re-integrated end state meets the kept conditions to ``goal_tol``.
    message : str
    duration : float
        ``t* = sum d_i`` (s).
    switches : tuple of float
        Switching times (s), increasing, ``0 < tau_i < t*``.
    signs : tuple of int
        ``s_i`` of each arc (``len(switches) + 1`` of them).
    trajectory : minimax.Trajectory or None
        The bang-bang input (knots doubled at each switch) and the nominal states.
    goal_error : float
        ``max |x(t*) - x_f|`` of the nominal plant, re-integrated accurately.
    end_error : float
        Largest error of the kept augmented end conditions, re-integrated accurately.
    z_end : ndarray, shape (N,) or None
        The accurately re-integrated augmented end state.
    z_peak : ndarray, shape (N,) or None
        ``max |z_j(t)|`` over the move (on the samples).
    multipliers : tuple of float
        ``nu``, one per kept end condition (for :func:`violations`; dropping the arcs of zero length
        changes neither the end state nor the slopes).
    iterations : int
        IPOPT solves (defect corrections included).
    seconds : float
    """

    success: bool
    message: str
    duration: float = math.nan
    switches: tuple[float, ...] = ()
    signs: tuple[int, ...] = ()
    trajectory: Trajectory | None = None
    goal_error: float = math.nan
    end_error: float = math.nan
    z_end: np.ndarray | None = None
    z_peak: np.ndarray | None = None
    multipliers: tuple[float, ...] = ()
    iterations: int = 0
    seconds: float = 0.0


def arcs_from_input(u: npt.ArrayLike, tf: float) -> tuple[list[int], np.ndarray]:
    """Signs and durations of the arcs of a (nearly) bang-bang input sampled at ``linspace(0, tf, K + 1)``.

    Parameters
    ----------
    u : array_like, shape (K + 1,)
        The input at its knots (piecewise linear in between).
    tf : float
        (s).

    Returns
    -------
    signs : list of int
        ``+1`` / ``-1``, alternating.
    durations : ndarray, shape (len(signs),)
        (s), summing to ``tf``: switches at the zero crossings of the interpolated input; arcs
        shorter than one knot interval are merged into their neighbours.
    """
    u = np.asarray(u, dtype=float).reshape(-1)
    K = u.size - 1
    if K < 1 or not np.all(np.isfinite(u)) or not np.any(u):
        return [], np.zeros(0)
    h = tf / K
    t = np.linspace(0.0, tf, K + 1)
    s = np.sign(u)
    # a zero knot takes the sign of the next non-zero one (or the previous at the end)
    nz = np.flatnonzero(s)
    s = s[nz[np.clip(np.searchsorted(nz, np.arange(K + 1)), 0, nz.size - 1)]]
    crossings = []
    for k in np.flatnonzero(s[:-1] != s[1:]):
        a, b = u[k], u[k + 1]
        frac = a / (a - b) if a != b else 0.5
        crossings.append(t[k] + h * float(np.clip(frac, 0.0, 1.0)))
    signs = [int(s[0])] + [int(s[k + 1]) for k in np.flatnonzero(s[:-1] != s[1:])]
    edges = np.array([0.0, *crossings, tf])
    d = np.diff(edges)
    while d.size > 1 and d.min() < h:  # merge the shortest arc away (its neighbours have one sign)
        i = int(np.argmin(d))
        if i == 0:
            d = np.r_[d[0] + d[1], d[2:]]
            signs = [signs[1]] + signs[2:]
        elif i == d.size - 1:
            d = np.r_[d[:-2], d[-2] + d[-1]]
            signs = signs[:-2] + [signs[-2]]
        else:
            d = np.r_[d[:i - 1], d[i - 1] + d[i] + d[i + 1], d[i + 2:]]
            signs = signs[:i] + signs[i + 2:]
    return signs, d


@dataclass
class _Kernel:
    """CasADi functions of one augmented system, arc count and keep mask."""

    end: Any  # (d, U, p, z0) -> z(tf), (N,)
    grad_u: Any  # (d, U, p, z0, nu_K) -> d(nu^T z_K)/dU, (arcs * ARC_STEPS,)
    jac_d: Any  # (d, U, p, z0) -> (z(tf), dz(tf)/dd), (N,), (N, arcs)
    nlp: Any  # IPOPT: x = d; p = (U, p, z0, target_K, shift_K, scale_K)


_kernels: dict[tuple[Any, ...], tuple[Any, _Kernel]] = {}


def _kernel(model: Model, robust: tuple[str, ...], arcs: int, keep: np.ndarray) -> _Kernel:
    import casadi as ca
    import sympy as sp


    key = (id(model), model.name, robust, arcs, tuple(bool(k) for k in keep))
    hit = _kernels.get(key)
    if hit is not None and hit[0] is model:
        return hit[1]
    aug = derive(model, robust, False).aug
    N, nu, npar = aug.N, len(model.inputs), len(model.params)
    Z, U1, P = ca.SX.sym("z", N), ca.SX.sym("u", nu), ca.SX.sym("p", npar)
    fl = sp.lambdify((aug.z, model.inputs, model.params), list(aug.F), modules=_casadi_modules())
    f = ca.Function("f", [Z, U1, P], [ca.vertcat(*[ca.SX(v) for v in fl([Z[i] for i in range(N)],
                                                                          [U1[i] for i in range(nu)],
                                                                          [P[i] for i in range(npar)])])])
    h = ca.SX.sym("h")
    step = ca.Function("step", [Z, U1, P, h], [_rk4(f, Z, U1, U1, P, h)])  # the input constant on an arc
    chain = compiled(step).mapaccum("arc", ARC_STEPS)  # in C, with its Jacobian (first derivatives)
    d = ca.MX.sym("d", arcs)
    Um = ca.MX.sym("U", nu, arcs * ARC_STEPS)
    pm, z0 = ca.MX.sym("p", npar), ca.MX.sym("z0", N)
    z = z0
    for i in range(arcs):
        z = chain(z, Um[:, i * ARC_STEPS:(i + 1) * ARC_STEPS], pm, d[i] / ARC_STEPS)[:, -1]
    rows = np.flatnonzero(keep)
    zK = z[rows.tolist()]
    lamK = ca.MX.sym("nu", rows.size)
    end = ca.Function("end", [d, ca.vec(Um), pm, z0], [z])
    grad_u = ca.Function("grad_u", [d, ca.vec(Um), pm, z0, lamK], [ca.gradient(ca.dot(lamK, zK), ca.vec(Um))])
    target, shift, scale = (ca.MX.sym(nm, rows.size) for nm in ("target", "shift", "scale"))
    g = (zK + shift - target) * scale
    par = ca.vertcat(ca.vec(Um), pm, z0, target, shift, scale)
    # a quasi-Newton Hessian (a few arc durations): the exact one needs the step's second derivatives, which
    # compiled are megabytes of C (the double-pendulum crane's: 2.5 min of gcc) and on CasADi's virtual machine
    # were most of a switching-time plan (its `--duration auto` with a limit 46 -> 22 s, the same plan)
    opts: dict[str, Any] = {"ipopt.print_level": 0, "print_time": 0, "ipopt.sb": "yes", "ipopt.tol": 1e-12,
                            "show_eval_warnings": False, "ipopt.constr_viol_tol": 1e-12, "ipopt.max_iter": 200,
                            "ipopt.hessian_approximation": "limited-memory"}
    problem: dict[str, Any] = {"x": d, "p": par, "f": ca.sum1(d), "g": g}
    nlp = ca.nlpsol("mintime", "ipopt", problem, opts)
    jac_d = ca.Function("jac_d", [d, ca.vec(Um), pm, z0], [z, ca.jacobian(z, d)])
    kern = _Kernel(end=end, grad_u=grad_u, jac_d=jac_d, nlp=nlp)
    _kernels[key] = (model, kern)
    return kern


@dataclass(frozen=True)
class SwitchingProblem:
    """A minimum-time bang-bang plan to find (the module doc's problem).

    Attributes
    ----------
    model : Model
        One input (else an unsuccessful outcome says so).
    robust : tuple of str
        The robustness terms (first- or second-order sensitivities, plant copies).
    z0, zf : ndarray, shape (N,)
        Augmented start and target (:meth:`~robust_planner.dynamics.sensitivity.AugmentedSystem.initial`, ``target``).
    keep : ndarray of bool, shape (N,)
        The end conditions to impose.
    params : mapping of str to float
    effort_limit : float
        ``gamma`` (effort units).
    goal_tol : float
        The accurate end state must meet every kept condition to this (absolute).
    """

    model: Any
    robust: tuple[str, ...]
    z0: np.ndarray
    zf: np.ndarray
    keep: np.ndarray
    params: Mapping[str, float]
    effort_limit: float
    goal_tol: float = 1e-6

    @property
    def gamma(self) -> float:
        return float(self.effort_limit)

    @property
    def p(self) -> np.ndarray:
        return np.array([self.params[nm] for nm in self.model.param_names])

    @property
    def rows(self) -> np.ndarray:
        return np.flatnonzero(self.keep)

    def F(self) -> Any:
        """The augmented right-hand side ``F(z, u, p)``."""

        return derive(self.model, tuple(self.robust), False).F

    def kernel(self, arcs: int) -> _Kernel:
        return _kernel(self.model, tuple(self.robust), arcs, self.keep)


def _accurate_end(prob: SwitchingProblem, signs: Sequence[int], d: np.ndarray, samples: int = 0
                  ) -> tuple[np.ndarray, list[np.ndarray], list[np.ndarray]]:
    """``z(tf)`` by DOP853 (rtol 1e-11), restarted at every switch; with ``samples``, also the
    states at ``samples`` points per arc (ends included), as lists per arc of (t, z (N, samples))."""
    from scipy.integrate import solve_ivp

    F, p = prob.F(), prob.p
    z = np.asarray(prob.z0, dtype=float)
    t0 = 0.0
    ts, zs = [], []
    for s, di in zip(signs, d):
        u = np.zeros(len(prob.model.inputs))
        u[prob.model.effort_index] = s * prob.gamma
        if di <= 0.0:
            continue
        te = np.linspace(t0, t0 + di, samples) if samples else None
        sol = solve_ivp(lambda _t, zz, u=u: F(zz, u, p), (t0, t0 + di), z, method="DOP853", rtol=1e-11,
                        atol=1e-13, t_eval=te)
        if not sol.success:
            raise RuntimeError(f"integration failed: {sol.message}")
        z = sol.y[:, -1]
        if samples:
            ts.append(sol.t)
            zs.append(sol.y)
        t0 += di
    return z, ts, zs


def solve_from_input(prob: SwitchingProblem, lp_input: npt.ArrayLike, lp_duration: float,
                     max_seconds: float = 30.0) -> MinTimeOutcome:
    """:func:`solve` from the structure of the linearised problem's least-peak input ``lp_input`` (shape
    (K + 1,) or (K + 1, 1), its knots uniform over ``lp_duration`` s)."""
    if len(prob.model.inputs) != 1:
        return MinTimeOutcome(False, "switching times are for one input")
    signs, d = arcs_from_input(np.asarray(lp_input, dtype=float).reshape(-1), lp_duration)
    if not signs:
        return MinTimeOutcome(False, "the linearised least-peak input has no sign")
    return solve(prob, (signs, d), max_seconds)


def solve(prob: SwitchingProblem, arcs: tuple[Sequence[int], npt.ArrayLike],
          max_seconds: float = 30.0) -> MinTimeOutcome:
    """The minimum-time bang-bang plan of the module doc from the starting structure ``arcs`` = (signs,
    durations), e.g. of the linearised problem (:func:`solve_from_input`) or of the plan at a neighbouring
    limit (:func:`continued`): IPOPT on the arc durations with defect correction, then Pontryagin's check."""
    t_start = time.perf_counter()
    if len(prob.model.inputs) != 1:
        return MinTimeOutcome(False, "switching times are for one input")
    signs, d = list(arcs[0]), np.asarray(arcs[1], dtype=float)
    if not signs:
        return MinTimeOutcome(False, "the starting structure has no arc")
    found = _corrected(prob, signs, d, t_start, max_seconds)
    if isinstance(found, MinTimeOutcome):
        return replace(found, seconds=time.perf_counter() - t_start)
    x, multipliers, iterations = found
    bad = violations(prob, signs, x, multipliers)
    if bad.size:
        return MinTimeOutcome(False, f"not the minimum time: the switching function disagrees with the arcs' "
                              f"signs on {bad.size} of {x.size * ARC_STEPS} steps (a switch is missing)",
                              iterations=iterations, seconds=time.perf_counter() - t_start)
    return _finished(prob, (signs, x), multipliers, iterations, t_start)


def _corrected(prob: SwitchingProblem, signs: list[int], d: np.ndarray, t_start: float, max_seconds: float
               ) -> tuple[np.ndarray, np.ndarray, int] | MinTimeOutcome:
    """Arc durations whose accurate end state meets the kept conditions: IPOPT on RK4 (the end conditions'
    rows scaled by their sensitivity to the durations at the guess), the RK4 defect corrected by the accurate
    re-integration's. Returns (durations, multipliers of the scaled conditions, IPOPT runs) or the failure."""
    kern, rows, p, z0, target = prob.kernel(len(signs)), prob.rows, prob.p, prob.z0, prob.zf[prob.rows]
    U = np.repeat(np.asarray(signs, dtype=float) * prob.gamma, ARC_STEPS)
    J = np.asarray(kern.jac_d(d, U, p, z0)[1])[rows]
    scale = 1.0 / np.maximum(np.abs(J).max(axis=1), 1e-12)
    shift = np.zeros(rows.size)
    x, miss = _feasible_start(prob, kern, (d, U), scale)
    if miss > FEASIBLE_START_TOL:
        return MinTimeOutcome(False, f"no arc durations of this structure meet the end conditions (least squares "
                              f"leave {miss:.2g} s)")
    lam, err, iterations = np.zeros(rows.size), math.inf, 0
    for _ in range(MAX_CORRECTIONS):
        if time.perf_counter() - t_start > max_seconds:
            return MinTimeOutcome(False, f"over the time budget of {max_seconds:g} s", iterations=iterations)
        r = kern.nlp(x0=x, p=np.concatenate([U, p, z0, target, shift, scale]), lbx=0.0, ubx=np.inf, lbg=0.0,
                     ubg=0.0, lam_g0=lam)
        iterations += 1
        if not kern.nlp.stats()["success"]:
            return MinTimeOutcome(False, f"IPOPT: {kern.nlp.stats()['return_status']}", iterations=iterations)
        x, lam = np.asarray(r["x"]).ravel(), np.asarray(r["lam_g"]).ravel()
        z_rk4 = np.asarray(kern.end(x, U, p, z0)).ravel()
        z_acc = _accurate_end(prob, signs, x)[0]
        err = float(np.abs(z_acc[rows] - target).max())
        if err <= prob.goal_tol:
            return x, lam * scale, iterations
        shift = z_acc[rows] - z_rk4[rows]
    return MinTimeOutcome(False, f"the switching-time plan misses its end conditions by {err:.3g}",
                          iterations=iterations)


def _finished(prob: SwitchingProblem, arcs: tuple[list[int], np.ndarray], multipliers: np.ndarray,
              iterations: int, t_start: float) -> MinTimeOutcome:
    """The outcome of the corrected arcs: those IPOPT shrank to nothing (an interior point leaves ~1e-9 s)
    dropped unless that costs accuracy, the trajectory sampled by the accurate re-integration."""
    signs, x = arcs
    rows, zfa = prob.rows, prob.zf
    keep_arcs = x > SHORTEST_ARC * float(x.sum())
    kept_signs, kept_x = _merge_equal([s for s, k in zip(signs, keep_arcs) if k], x[keep_arcs])
    z_end, ts, zs = _accurate_end(prob, kept_signs, kept_x, samples=SAMPLES_PER_ARC)
    if float(np.abs(z_end[rows] - zfa[rows]).max()) <= prob.goal_tol:
        signs, x = kept_signs, kept_x
    else:
        signs, x = _merge_equal(signs, x)
        z_end, ts, zs = _accurate_end(prob, signs, x, samples=SAMPLES_PER_ARC)
    n = prob.model.n
    traj = _trajectory(prob, signs, x, (ts, zs))
    goal_error = float(np.abs(z_end[:n] - zfa[:n]).max())
    end_error = float(np.abs(z_end[rows] - zfa[rows]).max())
    T = float(x.sum())
    switches = tuple(float(v) for v in np.cumsum(x)[:-1])
    message = (f"minimum time {T:.6g} s: bang-bang input with {len(switches)} switches (switching times "
               f"optimised; end conditions met to {end_error:.2g} by accurate re-integration)")
    z_peak = np.max(np.abs(np.hstack(zs)), axis=1)
    return MinTimeOutcome(True, message, T, switches, tuple(signs), traj, goal_error, end_error, z_end, z_peak,
                          tuple(float(v) for v in multipliers), iterations, time.perf_counter() - t_start)


def _feasible_start(prob: SwitchingProblem, kern: _Kernel, guess: tuple[np.ndarray, np.ndarray],
                    scale: np.ndarray) -> tuple[np.ndarray, float]:
    """Arc durations meeting the end conditions, near ``guess = (d, U)``: bounded least squares on the scaled
    residual (trust-region reflective, ``d >= 0``), so that IPOPT starts feasible (where the structure is far
    from the plant's, IPOPT's own restoration phase spends seconds before it gives up). Returns the durations
    and the largest scaled residual left there (s: each row divided by its largest slope)."""
    from scipy.optimize import least_squares

    d, U = guess
    rows, p, z0, target = prob.rows, prob.p, prob.z0, prob.zf[prob.rows]

    def res(x: np.ndarray) -> np.ndarray:
        return (np.asarray(kern.end(x, U, p, z0)).ravel()[rows] - target) * scale

    def jac(x: np.ndarray) -> np.ndarray:
        return np.asarray(kern.jac_d(x, U, p, z0)[1])[rows] * scale[:, None]

    try:
        fit = least_squares(res, d, jac=jac, bounds=(0.0, np.inf), method="trf", xtol=1e-12, ftol=1e-12,
                            gtol=1e-12, max_nfev=200)
    except (ValueError, np.linalg.LinAlgError):
        return d, float(np.abs(res(d)).max())
    x = np.asarray(fit.x, dtype=float)
    return x, float(np.abs(res(x)).max())


def violations(prob: SwitchingProblem, signs: Sequence[int], d: np.ndarray, multipliers: np.ndarray) -> np.ndarray:
    """The RK4 steps on which Pontryagin's condition fails, shape (k,) (indices ``arc * ARC_STEPS + step``).

    With the multipliers ``nu`` of the kept end conditions (the Lagrangian ``t_f + nu^T (z(t_f)_K -
    z_{f,K})``), the input on a step at ``s_i gamma`` is optimal only if raising ``s_i u`` cannot lower
    the Lagrangian: ``s_i dL/du <= 0`` (the discrete switching function). A step where it is positive
    (beyond ``1e-3`` of the largest slope) wants the other sign: a switch is missing there. Arcs of zero
    length are not checked.
    """
    kern = prob.kernel(len(signs))
    U = np.repeat(np.asarray(signs, dtype=float) * prob.gamma, ARC_STEPS)
    slope = np.asarray(kern.grad_u(d, U, prob.p, prob.z0, multipliers)).ravel()
    wrong = np.repeat(np.asarray(signs, dtype=float), ARC_STEPS) * slope
    live = np.repeat(np.asarray(d) > 1e-9, ARC_STEPS)
    tol = 1e-3 * float(np.abs(slope).max()) if slope.size else 0.0
    return np.flatnonzero(live & (wrong > tol))


def _merge_equal(signs: Sequence[int], d: np.ndarray) -> tuple[list[int], np.ndarray]:
    """Neighbouring arcs of one sign made one."""
    out_s: list[int] = []
    out_d: list[float] = []
    for s, di in zip(signs, d):
        if out_s and out_s[-1] == s:
            out_d[-1] += float(di)
        else:
            out_s.append(int(s))
            out_d.append(float(di))
    return out_s, np.array(out_d)


def _trajectory(prob: SwitchingProblem, signs: Sequence[int], d: np.ndarray,
                samples: tuple[list[np.ndarray], list[np.ndarray]]) -> Trajectory:
    """The bang-bang input as knots (doubled at each switch) and the nominal states' Hermite data.

    The states' samples (``samples`` = (ts, zs) per arc) are the accurate re-integration's. At a switch the
    states are continuous and their derivatives are not: both arcs keep their sample there, the later one moved
    by ``1e-9`` of the duration (the interpolant jumps its derivative over that interval, with an error of that
    order).
    """
    model, F, p, gamma = prob.model, prob.F(), prob.p, prob.gamma
    ts, zs = samples
    n = model.n
    edges = np.r_[0.0, np.cumsum(d)]
    knots = np.repeat(edges, 2)[1:-1]
    u = np.repeat(np.asarray(signs, dtype=float) * gamma, 2)[:, None]
    t_parts, x_parts, dx_parts = [], [], []
    nudge = 1e-9 * max(1.0, float(edges[-1]))
    for i, (t, z) in enumerate(zip(ts, zs)):
        t = t.copy()
        if i:
            t[0] += nudge
        sl = slice(0, None)
        uu = np.zeros(len(model.inputs))
        uu[model.effort_index] = signs[i] * gamma
        dz = np.stack([np.asarray(F(z[:, j], uu, p)).ravel() for j in range(z.shape[1])], axis=1)
        t_parts.append(t[sl])
        x_parts.append(z[:n, sl].T)
        dx_parts.append(dz[:n, sl].T)
    t, x, dx = np.concatenate(t_parts), np.vstack(x_parts), np.vstack(dx_parts)
    rising = np.r_[True, t[1:] > np.maximum.accumulate(t)[:-1]]  # an arc shorter than the nudge adds nothing
    return Trajectory(knots, u, t[rising], x[rising], dx[rising])


def continued(attempt: Callable[[float, tuple[Sequence[int], np.ndarray] | None], MinTimeOutcome],
              effort_limit: float, halvings: int = 6, max_seconds: float = 30.0) -> MinTimeOutcome:
    """Continuation in the limit, where the linearised structure is too far from the plant's optimum.

    A large limit means large deflections, so a plant far from its linearisation: the minimum time of a
    hardening spring at ``|u| <= 50`` is 1.70 s where the linearised problem says 2.21 s, and IPOPT
    cannot get there from the linear structure. ``attempt(gamma, arcs)`` is :func:`solve` at the limit
    ``gamma`` from ``arcs`` (None: the linearised problem's structure at ``gamma``). The limit is halved
    until an attempt succeeds (at most ``halvings`` times), then raised again by factors of at most 2,
    each solve started from the last plan with its arcs scaled by ``sqrt(gamma_old / gamma_new)`` (the
    rigid body's minimum time goes as ``gamma^-1/2``); a failed step is retried with half the factor
    (in the logarithm).
    """
    t0 = time.perf_counter()
    out = attempt(effort_limit, None)
    if out.success:
        return out
    first = out
    gamma = effort_limit
    for _ in range(halvings):
        gamma /= 2.0
        out = attempt(gamma, None)
        if out.success or time.perf_counter() - t0 > max_seconds:
            break
    if not out.success:
        return MinTimeOutcome(False, f"{first.message}; continuation in the limit found no start either",
                              seconds=time.perf_counter() - t0)
    factor = 2.0
    while gamma < effort_limit:
        if time.perf_counter() - t0 > max_seconds:
            return MinTimeOutcome(False, f"continuation in the limit over its time budget of {max_seconds:g} s",
                                  seconds=time.perf_counter() - t0)
        target = min(effort_limit, gamma * factor)
        d = np.diff(np.r_[0.0, out.switches, out.duration]) * math.sqrt(gamma / target)
        step = attempt(target, (list(out.signs), d))
        if step.success:
            out, gamma = step, target
            factor = min(2.0, factor * 1.5)
        elif factor < 1.05:
            return MinTimeOutcome(False, f"continuation in the limit stalled at {gamma:.4g} ({step.message})",
                                  seconds=time.perf_counter() - t0)
        else:
            factor = math.sqrt(factor)
    return out
