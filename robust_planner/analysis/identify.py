"""Identify model parameters from recorded moves: the plant as measured, for the next plan.

For the moves of a bag (:func:`robust_planner.analysis.report.find_moves`: the commanded trajectory of each plan
paired with the measured ``/joint_states``), the user's model is simulated with the recorded command,
executed as the plant executed it (torque: the effort samples open loop, linearly interpolated and the
last one held after the move; position: the loop ``u = u_ff + kp (q_ref - q) + kd (v_ref - v)``), and the parameters
``theta`` (a subset of the model's) the measurement delay ``tau`` and each move's start state (a measured start
carries the sensor's quantisation and noise) are fitted by weighted nonlinear least squares:

.. math::
    \\min_{\\theta, \\tau}\\ \\sum_{moves} \\sum_i \\sum_s \\left(
        \\frac{y_s(t_i - \\tau; \\theta) - \\tilde y_{s,i}}{\\sigma_s}\\right)^2

over the signals ``s`` (each joint's position and velocity), ``sigma_s`` the RMS of that signal's residual
at a first fit (so each signal weighs by its own noise). scipy's ``least_squares`` (trust region
reflective) starts from the model's nominal values within the parameters' declared domains; the
simulation (RK4 at 1 ms or finer, knot to knot, CasADi) gives the exact Jacobian ``J`` of the residuals.

Standard errors come from the fit: ``cov = s^2 (J^T J)^{-1}``, ``s^2`` the weighted residual variance,
and the interval is ``theta +- z sigma`` at the asked coverage (normal quantile). Parameters the data cannot
tell apart are refused (:func:`_check_identifiable`): one the moves do not excite, or two whose estimates
correlate beyond :data:`MAX_CORRELATION` (only a combination of them is seen).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np
import sympy as sp

from ..errors import PlannerError
from ..methods.minimax import _casadi_modules
from ..models.base import Model

__all__ = ["IdentifyError", "MoveData", "Estimate", "Identification", "move_data", "identify", "missing_joints",
           "measured_until",
           "MAX_CONDITION", "MAX_CORRELATION",
           "MIN_SAMPLES", "STEP"]

MAX_CONDITION = 1e6
"""Largest condition number of the scaled Jacobian: beyond it the parameters cannot be told apart."""
MAX_CORRELATION = 0.999
"""Largest correlation of two estimates: beyond it the data see only a combination of the two."""
MIN_SAMPLES = 20
"""Fewest measured samples of a move that a fit takes."""
STEP = 1e-3
"""(s) Longest integration step of the simulation (the plant's own)."""
RESOLUTION = 1e-6
"""Smallest residual RMS a signal is weighed by, relative to its range: exact data (a velocity without noise)
would otherwise weigh without bound, and the fit is no better than the simulation and the time stamps."""
MAX_REWEIGHTS = 6
"""Most fits of the weighting iteration (each weighs a signal by its residual RMS at the fit before)."""
MAX_DELAY = 0.2
"""(s) Largest measurement delay fitted."""


class IdentifyError(PlannerError, ValueError):
    """The moves cannot identify the parameters asked (one line, naming them)."""


@dataclass(frozen=True)
class MoveData:
    """One recorded move, ready for the fit.

    Attributes
    ----------
    label : str
    mode : {"torque", "position"}
    kp, kd : float
        The plant's position loop (position mode).
    knots : ndarray, shape (K,)
        Command sample times from the move's start (s), held to the end of the data (a knot given twice is
        the jump at the move's end).
    q_ref, v_ref, effort : ndarray, shape (K, n_act)
        The actuated joints' commanded positions, velocities and efforts at the knots (one column each, in the
        model's order of the actuated joints).
    x0 : ndarray, shape (n,)
        The measured state at the start (joint positions and velocities; other states 0).
    t : ndarray, shape (M,)
        Measured sample times from the start (s).
    q, v : ndarray, shape (M, n_measured)
        Measured joint positions and velocities of the joints ``joints``.
    joints : tuple of int
        The model joints measured (indices into ``model.joints``); a joint ``/joint_states`` lacks is left out.
    """

    label: str
    mode: str
    kp: float
    kd: float
    knots: np.ndarray
    q_ref: np.ndarray
    v_ref: np.ndarray
    effort: np.ndarray
    x0: np.ndarray
    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    joints: tuple[int, ...] = ()

    def measured(self, model: Model) -> tuple[int, ...]:
        return self.joints or tuple(range(len(model.joints)))


@dataclass(frozen=True)
class Estimate:
    """One identified parameter: ``value``, standard error and interval at ``coverage``."""

    name: str
    value: float
    stderr: float
    lo: float
    hi: float
    coverage: float

    def to_dict(self) -> dict[str, Any]:
        return {"estimate": self.value, "stderr": self.stderr, "interval": [self.lo, self.hi],
                "coverage": self.coverage}


@dataclass(frozen=True)
class Identification:
    """Result of :func:`identify`.

    Attributes
    ----------
    estimates : tuple of Estimate
    delay : float
        (s) The fitted measurement delay.
    rms : dict of str to float
        Residual RMS per signal (``<joint>.position``, ``<joint>.velocity``), in joint units.
    condition : float
        Condition number of the scaled Jacobian at the solution.
    samples : int
        Measured samples fitted (all moves).
    seconds : float
    fits : list of tuple
        Per move ``(label, t, measured q, simulated q, joint names)`` for the plot.
    message : str
    """

    estimates: tuple[Estimate, ...]
    delay: float
    rms: dict[str, float]
    condition: float
    samples: int
    seconds: float
    fits: list[tuple[str, np.ndarray, np.ndarray, np.ndarray, list[str]]] = field(default_factory=list)
    message: str = ""

    def fragment(self) -> dict[str, Any]:
        """The YAML fragment ``plan`` (overlay) and the planner node (params file) take as they are."""
        return {"/**": {"ros__parameters": {
            "model_parameters": {e.name: e.value for e in self.estimates},
            "identified": {e.name: e.to_dict() for e in self.estimates},
        }}}


def _joint_order(model: Model, names: Sequence[str], joint_names: Sequence[str] | None
                 ) -> tuple[list[int], list[int]]:
    """``(model joints measured, their columns in /joint_states)``; :class:`IdentifyError` when none is."""
    wanted = list(joint_names) if joint_names else [j.name for j in model.joints]
    if len(names) == len(model.joints) and not set(wanted) & set(names):
        return list(range(len(model.joints))), list(range(len(model.joints)))  # renamed, in the model's order
    have = [i for i, n in enumerate(wanted) if n in names]
    if not have:
        raise IdentifyError(f"/joint_states has none of the model's joints {', '.join(wanted)} (it has "
                            f"{', '.join(names) or 'none'}); name them with --joint-names")
    return have, [list(names).index(wanted[i]) for i in have]


def missing_joints(model: Model, data: Sequence[MoveData]) -> list[str]:
    """The model joints that no move measured."""
    seen = {i for mv in data for i in mv.measured(model)}
    return [j.name for i, j in enumerate(model.joints) if i not in seen]


def move_data(model: Model, mv: Any, window: float, joint_names: Sequence[str] | None = None) -> MoveData:
    """A :class:`~robust_planner.analysis.report.RecordedMove` as :class:`MoveData`, measured until ``window`` s after
    its end; :class:`IdentifyError` (one line) when it has too few samples or lacks a joint."""
    meas = mv.measured
    label = f"move {mv.index} ({mv.plan_type})"
    if not meas or len(meas["t"]) < MIN_SAMPLES:
        got = len(meas["t"]) if meas else 0
        raise IdentifyError(f"{label}: {got} /joint_states samples recorded, at least {MIN_SAMPLES} needed")
    joints, cols = _joint_order(model, meas["names"], joint_names)
    t = np.asarray(meas["t"], dtype=float) - mv.start
    settings = {**mv.plant_settings, **mv.plant_report}
    keep = (t >= 0) & (t <= measured_until(mv, window))
    if keep.sum() < MIN_SAMPLES:
        raise IdentifyError(f"{label}: {int(keep.sum())} /joint_states samples during the move and its "
                            f"{window:g} s after, at least {MIN_SAMPLES} needed")
    before = max(int(np.searchsorted(t, 1e-9)) - 1, 0)
    x0 = np.zeros(model.n)  # an unmeasured joint starts where the actuated one is, at rest
    act = model.actuated_joints[0]
    for j in model.joints:
        x0[model.state_index(j.position)] = mv.positions[0, 0] if j is not act else 0.0
    for i, c in zip(joints, cols):
        j = model.joints[i]
        x0[model.state_index(j.position)] = meas["positions"][before, c]
        x0[model.state_index(j.velocity)] = meas["velocities"][before, c]
    mode = str(settings.get("mode", "position"))
    n_act = len(model.actuated_joints)
    pos = np.asarray(mv.positions, dtype=float).reshape(mv.t.size, -1)
    if pos.shape[1] != n_act:
        raise IdentifyError(f"{label}: its trajectory commands {pos.shape[1]} joint(s), model {model.name!r} "
                            f"actuates {n_act}")
    vel = (np.asarray(mv.velocities, dtype=float).reshape(mv.t.size, n_act) if mv.velocities.size
           else np.gradient(pos, mv.t, axis=0))
    eff = np.asarray(mv.effort, dtype=float).reshape(mv.t.size, n_act) if mv.effort.size else np.zeros_like(pos)
    if mode == "torque" and not mv.effort.size:
        raise IdentifyError(f"{label}: recorded in torque mode without effort in its trajectory")
    knots, qr, vr, ff = _held(mv.t, pos, vel, eff, float(t[keep][-1]))
    return MoveData(label, mode, float(settings.get("kp", 400.0)), float(settings.get("kd", 40.0)), knots, qr, vr,
                    ff, x0, t[keep], meas["positions"][keep][:, cols], meas["velocities"][keep][:, cols],
                    tuple(joints))


def measured_until(mv: Any, window: float) -> float:
    """(s from the move's start) The end of a move's data: ``window`` s after it, cut at the end of the
    plant's settle window (it may be reset then) and at the first jump of a measured position."""
    settings = {**mv.plant_settings, **mv.plant_report}
    if "settle_time" in settings:
        window = min(window, float(settings["settle_time"]))
    t = np.asarray(mv.measured["t"], dtype=float) - mv.start
    return min(mv.duration + window, _jump_after(t, mv.measured, mv.duration))


def _jump_after(t: np.ndarray, meas: dict[str, Any], end: float) -> float:
    """The time of the first jump of a measured position after ``end`` (a reset of the plant): a step
    beyond 5 % of the move's range that its velocity does not explain; ``inf`` when there is none."""
    q, v = np.asarray(meas["positions"], dtype=float), np.asarray(meas["velocities"], dtype=float)
    if t.size < 3:
        return math.inf
    dt = np.diff(t)[:, None]
    unexplained = np.abs(np.diff(q, axis=0) - 0.5 * (v[1:] + v[:-1]) * dt)
    during = (t >= 0) & (t <= end)
    span = np.ptp(q[during], axis=0) if during.sum() > 1 else np.ptp(q, axis=0)
    limit = 0.05 * span + 20 * np.median(unexplained, axis=0) + 1e-12
    jumps = np.flatnonzero(((unexplained > limit).any(axis=1)) & (t[1:] > end))
    return float(t[jumps[0]]) if jumps.size else math.inf


def _held(t: np.ndarray, q: np.ndarray, v: np.ndarray, e: np.ndarray, until: float
          ) -> tuple[np.ndarray, ...]:
    """The command extended past its end as the plant holds it: the last position, zero velocity and the last
    effort (a planned move's holding effort), each of shape (K', n_act) for ``q``, ``v``, ``e`` of (K, n_act)."""
    period = float(np.median(np.diff(t))) if t.size > 1 else 0.004
    extra = np.arange(t[-1] + period, until + period, period)
    knots = np.concatenate([t, [t[-1]], extra])
    tail = extra.size + 1
    qr = np.vstack([q, np.repeat(q[-1:], tail, axis=0)])
    vr = np.vstack([v, np.zeros((tail, v.shape[1]))])
    ff = np.vstack([e, np.repeat(e[-1:], tail, axis=0)])
    return knots, qr, vr, ff


# --- the simulation --------------------------------------------------------------------------------------

_sims: dict[tuple[int, int, int], tuple[Model, Any]] = {}


def _simulator(model: Model, intervals: int, substeps: int) -> Any:
    """CasADi ``(x0, qr, vr, ff, h, p, kp, kd, pos) -> (X, dX/dp)``: the states after every substep, shape
    (n, intervals * substeps + 1), and their Jacobian in ``p`` (rows: ``vec(X)``)."""
    key = (id(model), intervals, substeps)
    hit = _sims.get(key)
    if hit is not None and hit[0] is model:
        return hit[1]
    import casadi as ca

    n, nu, npar = model.n, len(model.inputs), len(model.params)
    X, U, P = ca.SX.sym("x", n), ca.SX.sym("u", nu), ca.SX.sym("p", npar)
    fl = sp.lambdify((model.states, model.inputs, model.params), list(model.f), modules=_casadi_modules())
    f = ca.Function("f", [X, U, P], [ca.vertcat(*[ca.SX(v) if not isinstance(v, ca.SX) else v
                                                  for v in fl([X[i] for i in range(n)], [U[i] for i in range(nu)],
                                                              [P[i] for i in range(npar)])])])
    acts = model.actuated_joints
    na = len(acts)
    drives = [(model.state_index(j.position), model.state_index(j.velocity), model.effort_of(j)) for j in acts]
    kp, kd, pos = ca.SX.sym("kp"), ca.SX.sym("kd"), ca.SX.sym("pos")
    ref = ca.SX.sym("ref", 3 * na, 2)  # (q_ref, v_ref, ff) of every actuated joint at the interval's two ends
    h = ca.SX.sym("h")

    def control(x: Any, frac: Any) -> Any:
        r = ref[:, 0] + (ref[:, 1] - ref[:, 0]) * frac
        u = ca.SX.zeros(nu)
        for a, (qi, vi, e) in enumerate(drives):
            u[e] = r[2 * na + a] + pos * (kp * (r[a] - x[qi]) + kd * (r[na + a] - x[vi]))
        return u

    xa, outs = X, []
    for j in range(substeps):
        a, dt = j / substeps, h / substeps
        k1 = f(xa, control(xa, a), P)
        k2 = f(xa + dt / 2 * k1, control(xa + dt / 2 * k1, a + 0.5 / substeps), P)
        k3 = f(xa + dt / 2 * k2, control(xa + dt / 2 * k2, a + 0.5 / substeps), P)
        k4 = f(xa + dt * k3, control(xa + dt * k3, a + 1.0 / substeps), P)
        xa = xa + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        outs.append(xa)
    step = ca.Function("interval", [X, ca.vec(ref), h, P, kp, kd, pos], [xa, ca.horzcat(*outs)])
    chain = step.mapaccum("chain", intervals)
    x0 = ca.MX.sym("x0", n)
    refs, hs = ca.MX.sym("refs", 6 * na, intervals), ca.MX.sym("hs", 1, intervals)
    pm, kpm, kdm, posm = ca.MX.sym("p", npar), ca.MX.sym("kp"), ca.MX.sym("kd"), ca.MX.sym("pos")
    _, inner = chain(x0, refs, hs, pm, kpm, kdm, posm)
    states = ca.horzcat(x0, inner)
    fn = ca.Function("simulate", [x0, refs, hs, pm, kpm, kdm, posm],
                     [states, ca.jacobian(ca.vec(states), pm), ca.jacobian(ca.vec(states), x0)])
    _sims[key] = (model, fn)
    return fn


def _substeps(knots: np.ndarray) -> int:
    return max(1, int(math.ceil(float(np.max(np.diff(knots))) / STEP - 1e-9)))


def simulate(model: Model, mv: MoveData, p: np.ndarray, dx0: np.ndarray | None = None
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The move simulated with parameters ``p`` (n_p,) from ``mv.x0 + dx0``: times (G,), states (G, n),
    dX/dp (G, n, n_p) and dX/dx0 (G, n, n)."""
    S, N = _substeps(mv.knots), mv.knots.size - 1
    fn = _simulator(model, N, S)
    # ca.vec(ref) stacks ref's columns: the interval's start (q, v, ff of every joint), then its end
    refs = np.hstack([mv.q_ref[:-1], mv.v_ref[:-1], mv.effort[:-1], mv.q_ref[1:], mv.v_ref[1:], mv.effort[1:]]).T
    hs = np.diff(mv.knots)[None, :]
    start = mv.x0 if dx0 is None else mv.x0 + dx0
    X, dX, dX0 = fn(start, refs, hs, p, mv.kp, mv.kd, 1.0 if mv.mode == "position" else 0.0)
    X, dX, dX0 = np.asarray(X), np.asarray(dX), np.asarray(dX0)
    frac = np.arange(1, S + 1) / S
    t = np.concatenate([[0.0], (mv.knots[:-1, None] + np.diff(mv.knots)[:, None] * frac[None, :]).ravel()])
    G = X.shape[1]
    # vec(X) is column-major: row g * n + i
    return t, X.T, dX.reshape(G, model.n, len(p)), dX0.reshape(G, model.n, model.n)


# --- the fit ----------------------------------------------------------------------------------------------


def _at(t_grid: np.ndarray, values: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Linear interpolation of ``values`` (G, ...) at ``t`` (M,) on the non-decreasing grid ``t_grid``."""
    i = np.clip(np.searchsorted(t_grid, t, side="right") - 1, 0, t_grid.size - 2)
    span = np.maximum(t_grid[i + 1] - t_grid[i], 1e-300)
    w = np.clip((t - t_grid[i]) / span, 0.0, 1.0).reshape((-1,) + (1,) * (values.ndim - 1))
    return values[i] * (1 - w) + values[i + 1] * w


@dataclass
class _Problem:
    model: Model
    moves: list[MoveData]
    names: tuple[str, ...]
    base: np.ndarray  # every model parameter, the fitted ones overwritten
    index: np.ndarray  # of the fitted ones in the model's parameters
    sigma: np.ndarray  # per signal: positions then velocities of each joint

    def signals(self, mv: MoveData) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The states, the measured signals (M, s) and their indices among all signals (positions of every
        joint, then velocities)."""
        js = mv.measured(self.model)
        pos = [self.model.state_index(self.model.joints[i].position) for i in js]
        vel = [self.model.state_index(self.model.joints[i].velocity) for i in js]
        nj = len(self.model.joints)
        return np.array(pos + vel), np.hstack([mv.q, mv.v]), np.array(list(js) + [nj + i for i in js])

    def residuals(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Weighted residuals (all moves) and their Jacobian in ``z = (theta, tau, dx0 of each move)``.

        The start of each move is estimated too (``x0 + dx0``): a measured start carries the sensor's
        quantisation and noise, and a start in motion would otherwise bias the parameters."""
        k, n = self.index.size, self.model.n
        p = self.base.copy()
        p[self.index] = z[:k]
        tau = z[k]
        rs, js = [], []
        for m, mv in enumerate(self.moves):
            tg, X, dX, dX0 = simulate(self.model, mv, p, z[k + 1 + m * n:k + 1 + (m + 1) * n])
            rows, meas, sig = self.signals(mv)
            sigma = self.sigma[sig]
            at = mv.t - tau
            y = _at(tg, X[:, rows], at)
            cols = np.zeros((mv.t.size, rows.size, z.size))
            cols[:, :, :k] = _at(tg, dX[:, rows][:, :, self.index], at)
            cols[:, :, k] = -_at(tg, _rate(tg, X[:, rows]), at)
            cols[:, :, k + 1 + m * n:k + 1 + (m + 1) * n] = _at(tg, dX0[:, rows], at)
            rs.append(((y - meas) / sigma).ravel())
            js.append((cols / sigma[None, :, None]).reshape(-1, z.size))
        return np.concatenate(rs), np.vstack(js)


def _rate(t: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Forward differences of ``x`` (G, k) on the grid ``t`` (zero-length steps take their neighbour's)."""
    dt = np.diff(t)
    d = np.zeros_like(x)
    ok = dt > 0
    d[:-1][ok] = np.diff(x, axis=0)[ok] / dt[ok, None]
    for i in np.flatnonzero(~ok):
        d[i] = d[i - 1] if i > 0 else 0.0
    d[-1] = d[-2] if len(d) > 1 else 0.0
    return d


HAC_WINDOW = 0.5
"""(s) Lag window of the residuals' autocovariance in the standard errors (:func:`_hac_covariance`)."""


def _hac_covariance(prob: _Problem, r: np.ndarray, J: np.ndarray, dof: int) -> np.ndarray:
    """The estimates' covariance, robust to residuals correlated in time (Newey-West).

    ``cov = H^-1 S H^-1`` with ``H = J^T J`` and ``S = sum_l w_l sum_t (g_t g_{t-l}^T + g_{t-l} g_t^T) / (1 + [l=0])``
    over the lags ``l`` up to :data:`HAC_WINDOW`, ``w_l = 1 - l / (L + 1)`` (Bartlett), ``g_t`` the score of the
    sample at ``t`` (its rows' ``J^T r``, every signal, within one move). Quantisation and slow model error make
    neighbouring residuals alike; the usual ``s^2 H^-1`` would then give intervals that are too narrow. The
    delay's row and column are kept: it is estimated with the parameters. Scaled by ``n / dof``.
    """
    Hinv = np.linalg.pinv(J.T @ J)
    S = np.zeros_like(Hinv)
    start = 0
    for mv in prob.moves:
        width = 2 * len(mv.measured(prob.model))
        rows = slice(start, start + mv.t.size * width)
        start += mv.t.size * width
        g = (J[rows] * r[rows, None]).reshape(mv.t.size, width, -1).sum(axis=1)  # (M, n_z)
        period = float(np.median(np.diff(mv.t))) if mv.t.size > 1 else 1.0
        L = min(mv.t.size - 1, max(1, int(round(HAC_WINDOW / period))))
        S += g.T @ g
        for lag in range(1, L + 1):
            c = g[lag:].T @ g[:-lag]
            S += (1 - lag / (L + 1)) * (c + c.T)
    return np.asarray(Hinv @ S @ Hinv * r.size / max(dof, 1))


def _bounds(model: Model, names: Sequence[str], moves: int) -> tuple[np.ndarray, np.ndarray]:
    """Bounds of ``z``: the parameters' declared domains, the delay's range, free starts."""
    lo, hi = [], []
    for nm in names:
        sym = model.param(nm)
        lo.append(1e-9 if (sym.is_positive or sym.is_nonnegative) else -np.inf)
        hi.append(-1e-9 if sym.is_negative else np.inf)
    free = [np.inf] * (model.n * moves)
    return np.array(lo + [0.0] + [-v for v in free]), np.array(hi + [MAX_DELAY] + free)


def _solve(prob: _Problem, z0: np.ndarray) -> Any:
    from scipy.optimize import least_squares

    cache: dict[bytes, tuple[np.ndarray, np.ndarray]] = {}

    def both(z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        key = z.tobytes()
        if key not in cache:
            cache.clear()
            cache[key] = prob.residuals(z)
        return cache[key]

    lo, hi = _bounds(prob.model, prob.names, len(prob.moves))
    return least_squares(lambda z: both(z)[0], np.clip(z0, lo, hi), jac=lambda z: both(z)[1], bounds=(lo, hi),
                         x_scale="jac", method="trf", xtol=1e-12, ftol=1e-12, gtol=1e-12, max_nfev=100)


def _check_identifiable(prob: _Problem, J: np.ndarray, z: np.ndarray) -> float:
    """The condition number of the parameters' Jacobian scaled by their values; :class:`IdentifyError`
    naming the parameters when the data cannot identify them:

    * a parameter a 100 % change of which moves the weighted fit by less than one noise standard deviation
      in all (``||J_i theta_i|| < 1``): the moves do not excite it;
    * two parameters whose estimates correlate beyond :data:`MAX_CORRELATION`: only a combination of them
      is seen (a rank-deficient or badly conditioned Jacobian, condition above :data:`MAX_CONDITION` too).
    """
    k = len(prob.names)
    scaled = J[:, :k] * np.maximum(np.abs(z[:k]), 1e-12)[None, :]
    weak = [nm for nm, col in zip(prob.names, scaled.T) if float(np.linalg.norm(col)) < 1.0]
    if weak:
        size = min(float(np.linalg.norm(scaled[:, prob.names.index(w)])) for w in weak)
        raise IdentifyError(f"cannot identify {', '.join(prob.names)}: {' and '.join(weak)} "
                            f"{'is' if len(weak) == 1 else 'are'} not excited by these moves (a 100 % change moves "
                            f"the fit by {size:.2g} noise standard deviations); fix "
                            f"{'it' if len(weak) == 1 else 'them'} (drop from --param) or record moves that excite "
                            f"{'it' if len(weak) == 1 else 'them'}")
    sv = np.linalg.svd(scaled, compute_uv=False)
    cond = float(sv[0] / sv[-1]) if sv[-1] > 0 else math.inf
    C = np.linalg.pinv(scaled.T @ scaled)
    d = np.sqrt(np.maximum(np.diag(C), 1e-300))
    corr = C / np.outer(d, d)
    pairs = [(abs(float(corr[i, j])), prob.names[i], prob.names[j]) for i in range(len(d)) for j in range(i)]
    worst = max(pairs, default=(0.0, "", ""))
    if worst[0] > MAX_CORRELATION or cond > MAX_CONDITION:
        raise IdentifyError(f"cannot identify {', '.join(prob.names)}: these moves cannot tell {worst[2]} and "
                            f"{worst[1]} apart (their estimates correlate at {worst[0]:.5f}, condition number "
                            f"{cond:.3g}); fix one of them (drop it from --param) or record moves that separate them")
    return cond


def identify(model: Model, moves: Sequence[MoveData], names: Sequence[str], parameters: dict[str, float] | None = None,
             coverage: float = 0.99) -> Identification:
    """Fit the parameters ``names`` of ``model`` to ``moves`` (see the module doc), from ``parameters``
    (default: nominal; the others stay at these values). Raises :class:`IdentifyError` (one line)."""
    from scipy.stats import norm

    t0 = time.perf_counter()
    values = model.parameter_values(parameters)
    base = np.array([values[nm] for nm in model.param_names])
    index = np.array([model.param_names.index(nm) for nm in names])
    n_sig = 2 * len(model.joints)
    prob = _Problem(model, list(moves), tuple(names), base, index, np.ones(n_sig))
    # the first pass weighs each signal by its range, the next ones by its residual RMS at the fit before
    spans = np.maximum(_per_signal(prob, [np.hstack([m.q, m.v]) for m in moves], np.ptp), 1e-12)
    prob.sigma = spans
    z = np.concatenate([base[index], [0.0], np.zeros(model.n * len(moves))])
    for _ in range(MAX_REWEIGHTS):  # until the weights settle (each signal's own residual RMS)
        sol = _solve(prob, z)
        z = sol.x
        r, _ = prob.residuals(z)
        ratio = _per_signal(prob, _blocks(prob, r), _rms)
        floor = RESOLUTION * spans  # the simulation and the time stamps are no better than this
        new = np.maximum(prob.sigma * ratio, floor)
        settled = np.all(np.abs(np.log(new / prob.sigma)) < math.log(1.1))
        prob.sigma = new
        if settled:
            break
    r, J = prob.residuals(z)
    cond = _check_identifiable(prob, J, z)
    blocks = _blocks(prob, r)
    cov = _hac_covariance(prob, r, J, r.size - z.size)
    se = np.sqrt(np.maximum(np.diag(cov), 0.0))
    zq = float(norm.ppf(0.5 + coverage / 2))
    est = tuple(Estimate(nm, float(z[i]), float(se[i]), float(z[i] - zq * se[i]), float(z[i] + zq * se[i]), coverage)
                for i, nm in enumerate(names))
    rms_all = prob.sigma * _per_signal(prob, blocks, _rms)
    nj = len(model.joints)
    measured = {i for mv in moves for i in mv.measured(model)}
    rms = {}
    for k, j in enumerate(model.joints):
        if k in measured:
            rms[f"{j.name}.position"] = float(rms_all[k])
            rms[f"{j.name}.velocity"] = float(rms_all[nj + k])
    return Identification(est, float(z[len(names)]), rms, cond, sum(m.t.size for m in moves), time.perf_counter() - t0,
                          _fits(prob, z), f"{sol.nfev} evaluations, {sol.message}")


def _rms(x: np.ndarray, axis: int = 0) -> np.ndarray:
    return np.asarray(np.sqrt(np.mean(x**2, axis=axis)))


def _blocks(prob: _Problem, r: np.ndarray) -> list[np.ndarray]:
    """The residual vector split by move, each (M, signals of that move)."""
    out, start = [], 0
    for mv in prob.moves:
        width = 2 * len(mv.measured(prob.model))
        out.append(r[start:start + mv.t.size * width].reshape(mv.t.size, width))
        start += mv.t.size * width
    return out


def _per_signal(prob: _Problem, blocks: Sequence[np.ndarray], stat: Any) -> np.ndarray:
    """``stat`` of each signal over every move measuring it (1 for a signal none measures)."""
    out = np.ones(2 * len(prob.model.joints))
    for k in range(out.size):
        parts = [b[:, list(prob.signals(mv)[2]).index(k)] for mv, b in zip(prob.moves, blocks)
                 if k in prob.signals(mv)[2]]
        if parts:
            out[k] = float(stat(np.concatenate(parts)))
    return out


def _fits(prob: _Problem, z: np.ndarray) -> list[tuple[str, np.ndarray, np.ndarray, np.ndarray, list[str]]]:
    k, n = len(prob.names), prob.model.n
    p = prob.base.copy()
    p[prob.index] = z[:k]
    out = []
    for m, mv in enumerate(prob.moves):
        pos = [prob.model.state_index(prob.model.joints[i].position) for i in mv.measured(prob.model)]
        tg, X, _, _ = simulate(prob.model, mv, p, z[k + 1 + m * n:k + 1 + (m + 1) * n])
        out.append((mv.label, mv.t, mv.q, _at(tg, X[:, pos], mv.t - z[k]),
                    [prob.model.joints[i].name for i in mv.measured(prob.model)]))
    return out
