"""Input shapers designed on the linearised plant, for every mode and its damping, and the commands they shape.

A mode of natural frequency ``omega`` (rad/s) and damping ratio ``zeta`` rings at the damped
frequency ``omega_d = omega sqrt(1 - zeta^2)``, period ``T_d = 2 pi / omega_d``. With
``K = exp(-zeta pi / sqrt(1 - zeta^2))`` (the decay over half a damped period), the classic shapers
(Singer and Seering 1990; Singhose, Seering and Singer 1994; Vaughan, Yano and Singhose 2008) are,
before their amplitudes are scaled to sum to 1:

* ZV:  ``[1, K]`` at ``[0, T_d/2]``;
* ZVD: ``[1, 2K, K^2]`` at ``[0, T_d/2, T_d]``;
* MZV (impulses 3/8 of a period apart, ``K_m = exp(-0.75 zeta pi / sqrt(1 - zeta^2))``):
  ``[1 - 1/sqrt 2, (sqrt 2 - 1) K_m, (1 - 1/sqrt 2) K_m^2]`` at ``[0, 3 T_d/8, 3 T_d/4]``;
* EI (tolerable vibration ``V``): ``[(1+V)/4, (1-V) K/2, (1+V) K^2/4]`` at ``[0, T_d/2, T_d]``;
* 2-hump EI: ``X = (V^2 (sqrt(1 - V^2) + 1))^(1/3)``, ``a_1 = (3X^2 + 2X + 3V^2) / (16 X)``:
  ``[a_1, (1/2 - a_1) K, (1/2 - a_1) K^2, a_1 K^3]`` at ``[0, T_d/2, T_d, 3 T_d/2]``;
* 3-hump EI: ``a_1 = (1 + 3V + 2 sqrt(2V (V + 1))) / 16``:
  ``[a_1, (1-V) K/4, ((1+V)/2 - 2 a_1) K^2, (1-V) K^3/4, a_1 K^4]`` at ``[0, T_d/2, ..., 2 T_d]``;
* SI, specified insensitivity (Singhose, Seering and Singer 1997): the shortest positive shaper whose
  residual vibration stays at most ``V`` over the modes a parameter range implies (their frequencies
  and damping ratios, :func:`robust_planner.dynamics.modal.mode_samples`). Designed by linear programming (:func:`si_shaper`):
  impulses on a fine grid of times ``t_i`` in ``[0, T]``, amplitudes ``A_i >= 0`` summing to 1, and for
  each sampled mode and 16 directions ``theta`` the projection
  ``sum_i A_i exp(-zeta omega (T - t_i)) cos(omega_d t_i - theta) <= V cos(pi / 16)``, which bounds the
  vibration ``|sum_i A_i exp(-zeta omega (T - t_i)) exp(j omega_d t_i)| <= V``; its duration is bisected
  to 0.5 % of the band's half period.

ZV, ZVD and MZV cancel the mode exactly at its design point, damped or not; the EI family's damped
forms are the usual approximation (exact at ``zeta = 0``), which :func:`residual_vibration` measures.
A plant with several modes gets the convolution of one shaper per mode (:func:`convolve`): its
impulses are the products of the amplitudes at the sums of the times.

A shaped command is the convolution of the shaper with a smooth nominal
command, here the nominal minimum-effort plan of duration ``T0``:
``u(t) = sum_i A_i u0(t - t_i)`` (torque mode) or, for a position drive,
``a(t) = sum_i A_i a0(t - t_i)`` for the actuated joint's acceleration. The
shaper is designed on the linearised plant at the goal (:mod:`robust_planner.dynamics.modal`): in torque mode the
modes of ``dx/dt = M x + G u``; in position mode the modes left when the
actuated joint is imposed, ``M - G M_v / G_v``.
"""
from __future__ import annotations

import math
from typing import Sequence

import numpy as np
import sympy as sp

from ..errors import InfeasibleError, PlanInputError
from ..models.base import A_REF, Q_REF, Model
from ..dynamics.drive import position_input
from ..dynamics.profile import Profile, hold_input
from .planning import PlanRequest, plan
from ..dynamics.modal import Mode, mode_samples, modes


SHAPERS = ("ZV", "ZVD", "MZV", "EI", "2-hump EI", "3-hump EI", "SI")
SI_VTOL = 0.05
"""Residual vibration an SI shaper allows over its band (5 %, as EI's)."""


def residual_vibration(amplitudes: np.ndarray, times: np.ndarray, omega: np.ndarray,
                       zeta: float | np.ndarray = 0.0) -> np.ndarray:
    """Vibration left by a shaper, relative to an unshaped impulse, shape of ``omega``.

    ``V = exp(-zeta omega t_N) |sum_i A_i exp(zeta omega t_i) exp(j omega_d t_i)|`` for a mode of natural
    frequency ``omega`` (rad/s) and damping ratio ``zeta`` (``t_N`` the last impulse's time): 1 for an
    unshaped command, 0 where the shaper cancels the mode. The yardstick is the vibration of an unshaped
    impulse applied at ``t_N`` (the usual convention, as in Singhose's and Klipper's estimates): the decay
    during the shaper's own delay is not counted as its merit.
    """
    w = np.atleast_1d(np.asarray(omega, dtype=float))
    z = np.broadcast_to(np.asarray(zeta, dtype=float), w.shape)
    wd = w * np.sqrt(1.0 - z**2)
    decay = np.exp(-np.outer(z * w, times[-1] - np.asarray(times)))
    return np.abs((decay * np.exp(1j * np.outer(wd, times))) @ amplitudes)


def si_shaper(w_lo: float, w_hi: float, vtol: float = SI_VTOL, impulses: int = 41,
              points: Sequence[Mode] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The shortest positive shaper with vibration ``<= vtol`` over a band (see the module doc).

    Parameters
    ----------
    w_lo, w_hi : float
        (rad/s) The band of natural frequencies; with ``points`` None, 60 undamped modes across it.
    vtol : float
        Tolerable vibration, in (0, 1).
    points : sequence of Mode, optional
        The modes to cover (frequencies and damping ratios); ``w_lo, w_hi`` then only scale the search.
    """
    from scipy.optimize import linprog

    if not (math.isfinite(w_lo) and math.isfinite(w_hi) and 0 < w_lo <= w_hi):
        raise PlanInputError(f"SI band must be 0 < w_lo <= w_hi rad/s, got {w_lo!r}, {w_hi!r}")
    if not 0 < vtol < 1:
        raise PlanInputError(f"SI tolerable vibration must be in (0, 1), got {vtol!r}")
    if points is None:
        points = [Mode(float(w), 0.0) for w in np.linspace(w_lo, w_hi, 60)]
    omegas = np.array([m.omega for m in points])
    zetas = np.array([m.zeta for m in points])
    damped = omegas * np.sqrt(1.0 - zetas**2)
    thetas = np.arange(16) * (2 * math.pi / 16)
    bound = vtol * math.cos(math.pi / 16)

    def design(T: float) -> np.ndarray | None:
        t = np.linspace(0.0, T, impulses)
        decay = np.exp(-np.outer(zetas * omegas, T - t))[:, None, :]
        rows = (decay * np.cos(np.outer(damped, t)[:, None, :] - thetas[None, :, None])).reshape(-1, impulses)
        res = linprog(np.zeros(impulses), A_ub=rows, b_ub=np.full(rows.shape[0], bound),
                      A_eq=np.ones((1, impulses)), b_eq=[1.0], bounds=[(0, None)] * impulses, method="highs")
        return res.x if res.status == 0 else None

    half = math.pi / w_hi
    lo, hi = 0.0, 2 * math.pi / w_lo
    while design(hi) is None:  # a band wider than one shaper of this length can cover: lengthen
        lo, hi = hi, hi * 1.5
        if hi > 200 * math.pi / w_lo:
            raise PlanInputError(f"no SI shaper keeps V <= {vtol:g} over [{w_lo:g}, {w_hi:g}] rad/s")
    while hi - lo > 5e-3 * half:
        mid = 0.5 * (lo + hi)
        if design(mid) is None:
            lo = mid
        else:
            hi = mid
    amplitudes = design(hi)
    assert amplitudes is not None
    keep = amplitudes > 1e-9
    times = np.linspace(0.0, hi, impulses)[keep]
    amplitudes = amplitudes[keep] / amplitudes[keep].sum()
    return amplitudes, times - times[0]


def band(model: Model, goal: Sequence[float], parameters: dict[str, float], mode: str, param: str,
         lo: float, hi: float) -> tuple[float, float]:
    """The lowest mode's natural frequency (rad/s) over ``param`` in ``[lo, hi]``: its least and largest value."""
    ws = [m.omega for m in mode_samples(model, goal, parameters, mode, (param, lo, hi), 5)[0]]
    return min(ws), max(ws)


def _damped_shaper(kind: str, zeta: float, vtol: float) -> tuple[list[float], list[float]]:
    """Amplitudes (unscaled) and times in damped periods of the closed-form shapers (module doc)."""
    df = math.sqrt(1.0 - zeta**2)
    K = math.exp(-zeta * math.pi / df)
    V = vtol
    if kind == "ZV":
        return [1.0, K], [0.0, 0.5]
    if kind == "ZVD":
        return [1.0, 2 * K, K**2], [0.0, 0.5, 1.0]
    if kind == "MZV":
        Km, a = math.exp(-0.75 * zeta * math.pi / df), 1 - 1 / math.sqrt(2)
        return [a, (math.sqrt(2) - 1) * Km, a * Km**2], [0.0, 0.375, 0.75]
    if kind == "EI":
        return [(1 + V) / 4, (1 - V) * K / 2, (1 + V) * K**2 / 4], [0.0, 0.5, 1.0]
    if kind == "2-hump EI":
        X = (V**2 * (math.sqrt(1 - V**2) + 1)) ** (1 / 3)
        a1 = (3 * X**2 + 2 * X + 3 * V**2) / (16 * X)
        return [a1, (0.5 - a1) * K, (0.5 - a1) * K**2, a1 * K**3], [0.0, 0.5, 1.0, 1.5]
    if kind == "3-hump EI":
        a1 = (1 + 3 * V + 2 * math.sqrt(2 * V * (V + 1))) / 16
        return ([a1, (1 - V) * K / 4, ((1 + V) / 2 - 2 * a1) * K**2, (1 - V) * K**3 / 4, a1 * K**4],
                [0.0, 0.5, 1.0, 1.5, 2.0])
    raise PlanInputError(f"shaper must be one of {', '.join(SHAPERS)}, got {kind!r}")


def shaper(kind: str, omega: float, vtol: float = 0.05, band: tuple[float, float] | None = None,
           zeta: float = 0.0, points: Sequence[Mode] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Amplitudes and times (s) of one of :data:`SHAPERS` for a mode; amplitudes sum to 1.

    Parameters
    ----------
    kind : str
    omega : float
        (rad/s) The mode's natural frequency.
    vtol : float
        Tolerable vibration of the EI family and SI.
    band : (float, float), optional
        (rad/s) SI's band (default ``omega`` +- 20 %).
    zeta : float
        The mode's damping ratio, in ``[0, 1)``.
    points : sequence of Mode, optional
        SI's modes to cover (see :func:`si_shaper`).
    """
    if not (math.isfinite(omega) and omega > 0):
        raise PlanInputError(f"shaper frequency must be > 0 rad/s, got {omega!r}")
    if not (math.isfinite(zeta) and 0 <= zeta < 1):
        raise PlanInputError(f"shaper damping ratio must be in [0, 1), got {zeta!r}")
    if kind == "SI":
        lo, hi = band if band is not None else (0.8 * omega, 1.2 * omega)
        return si_shaper(lo, hi, vtol=vtol, points=points)
    amplitudes, periods = _damped_shaper(kind, zeta, vtol)
    A = np.array(amplitudes)
    return A / A.sum(), np.array(periods) * (2 * math.pi / (omega * math.sqrt(1.0 - zeta**2)))


def convolve(shapers: Sequence[tuple[np.ndarray, np.ndarray]]) -> tuple[np.ndarray, np.ndarray]:
    """One shaper that applies each of ``shapers`` in turn: amplitudes multiplied, times added.

    Impulses that land within 1e-12 s of each other are merged. Returns amplitudes and times, sorted.
    """
    A, t = np.array([1.0]), np.array([0.0])
    for a, ts in shapers:
        A, t = np.outer(A, a).ravel(), np.add.outer(t, ts).ravel()
    order = np.argsort(t, kind="stable")
    A, t = A[order], t[order]
    keep = np.concatenate([[True], np.diff(t) > 1e-12])
    groups = np.cumsum(keep) - 1
    return np.bincount(groups, weights=A), t[keep]


def natural_frequency(model: Model, goal: Sequence[float], parameters: dict[str, float], mode: str) -> float:
    """(rad/s) Natural frequency of the slowest oscillatory mode of the plant linearised at ``goal``."""
    return modes(model, goal, parameters, mode)[0].omega


def rigid_profile(model: Model, start: np.ndarray, goal: np.ndarray, parameters: dict[str, float],
                  duration: float) -> Profile:
    """The smooth command a shaper is convolved with: a rigid-body minimum-effort move.

    Every joint follows the double integrator's minimum-effort path
    ``q_j(t) = q_j0 + (q_jg - q_j0) (3 s^2 - 2 s^3)``, ``s = t / T0``
    (acceleration linear in time); the effort is the model's
    :attr:`~Model.rigid_effort` along it, e.g. ``(J1 + J2) a(t)`` for the
    flexible joint (with several effort inputs, each along its own actuated
    joint's reference). Without ``rigid_effort`` the nominal minimum-effort plan
    of duration ``T0`` is used instead.
    """
    if model.rigid_effort is None:
        res = plan(PlanRequest(model, start, goal, duration, parameters=parameters))
        if not res.success:
            raise InfeasibleError(f"nominal base command of {duration:.3f} s failed: {res.message}")
        return res.profile()
    axes = [(model.state_index(j.position), model.effort_of(j), sp.lambdify((Q_REF, A_REF) + tuple(model.params),
                                                                           r, "numpy"))
            for j, r in zip(model.actuated_joints, model.rigid_efforts or ())]
    pos = [model.state_index(j.position) for j in model.joints]
    vel = [model.state_index(j.velocity) for j in model.joints]
    d = goal[pos] - start[pos]
    p = [parameters[n] for n in model.param_names]

    def shape(t: np.ndarray, order: int) -> np.ndarray:
        # the one derivative asked for (a simulation reads the input ~10^5 times); minimum/maximum, not clip:
        # the same values at a fifth of the overhead on the one-element arrays of those reads
        s = np.minimum(np.maximum(np.atleast_1d(np.asarray(t, dtype=float)) / duration, 0.0), 1.0)
        if order == 0:
            return 3 * s**2 - 2 * s**3
        return (6 * s - 6 * s**2) / duration if order == 1 else (6 - 12 * s) / duration**2

    def x_fn(t: np.ndarray) -> np.ndarray:
        x = np.tile(start, (np.atleast_1d(t).size, 1)).astype(float)
        x[:, pos] = start[pos] + np.outer(shape(t, 0), d)
        x[:, vel] = np.outer(shape(t, 1), d)
        return x

    def a_fn(t: np.ndarray) -> np.ndarray:
        return np.outer(shape(t, 2), d)

    def u_fn(t: np.ndarray) -> np.ndarray:
        u = np.zeros((np.atleast_1d(t).size, len(model.inputs)))
        for ia, iu, eff in axes:  # each actuated joint's rigid effort along its own reference
            u[:, iu] = eff(start[ia] + shape(t, 0) * (goal[ia] - start[ia]), shape(t, 2) * (goal[ia] - start[ia]), *p)
        return u

    t = np.linspace(0.0, duration, max(2, int(math.ceil(duration / 1e-3)) + 1))
    return Profile(model, dict(parameters), start, goal, duration, t, x_fn(t), u_fn(t), u_fn, x_fn, a_fn)


def shaped_profile(base: Profile, amplitudes: np.ndarray, times: np.ndarray) -> Profile:
    """Convolution of ``base`` (rest to rest on ``[0, T0]``) with impulses ``amplitudes`` at ``times``.

    Inputs, accelerations and states are superposed:
    ``u(t) = sum_i A_i u0(t - t_i)`` (before 0 and after ``T0``, ``u0`` is the
    input that holds the start and the goal at rest); the states are exact for a linear plant only,
    and serve as the planned reference.
    """
    T0 = base.duration
    tf = T0 + float(times[-1])
    u_start, u_goal = hold_input(base.model, base.start, base.parameters), hold_input(base.model, base.goal, base.parameters)

    delays = np.asarray(times, dtype=float)[None, :]

    def window(fn, t, before, after):
        t = np.atleast_1d(np.asarray(t, dtype=float))
        tt = (t[:, None] - delays).ravel()  # every impulse's time, one call
        shifted = np.array(fn(np.minimum(np.maximum(tt, 0), T0)), dtype=float)
        early, late = tt < 0, tt > T0  # outside the base command: the input that holds its start or goal
        if early.any():
            shifted[early] = before
        if late.any():
            shifted[late] = after
        shifted = shifted.reshape(t.size, len(times), -1)
        out = 0.0
        for i, a in enumerate(amplitudes):  # summed in impulse order, as the convolution's definition
            out = out + a * shifted[:, i]
        return out

    zero_a = np.zeros(len(base.model.joints))

    def u_fn(t):
        return window(base.u_many, t, u_start, u_goal)

    def a_fn(t):
        return window(base.accelerations, t, zero_a, zero_a)

    def x_fn(t):
        return window(base.x, t, base.start, base.goal)

    t = np.linspace(0.0, tf, max(2, int(math.ceil(tf / 1e-3)) + 1))
    return Profile(base.model, dict(base.parameters), base.start, base.goal, tf, t, x_fn(t), u_fn(t),
                   u_fn, x_fn, a_fn)


def retarget(profile: Profile, model: Model) -> Profile:
    """A plan of a position-drive model, expressed as a plan of ``model``.

    ``profile`` belongs to a model whose inputs are the actuated joints'
    accelerations (e.g. ``flexible_joint_position``); ``model`` has the same
    states and joints but a force or torque input (``flexible_joint``). The
    states and accelerations are kept; the inputs are those that make
    ``model``'s actuated joints follow the planned accelerations ``a`` on the
    nominal parameters, ``u = G^-1 (a - f_v(x, 0))`` with ``G = df_v/du``.
    """
    src = profile.model
    if src.state_names != model.state_names or [j.name for j in src.joints] != [j.name for j in model.joints]:
        raise PlanInputError(f"cannot express a {src.name} plan as a {model.name} plan: "
                             f"states {src.state_names} vs {model.state_names}")
    params = model.parameter_values({k: v for k, v in profile.parameters.items() if k in model.param_names})
    p = np.array([params[n] for n in model.param_names])
    jidx = [model.joints.index(j) for j in model.actuated_joints]

    def input_fn(t: np.ndarray) -> np.ndarray:
        t = np.atleast_1d(np.asarray(t, dtype=float))
        xs = profile.x(t)
        acc = profile.accelerations(t)[:, jidx]
        return np.array([position_input(model, x, a, p) for x, a in zip(xs, acc)]).reshape(t.size, -1)

    return Profile(model, params, profile.start, profile.goal, profile.duration, profile.t, profile.states,
                   input_fn(profile.t), input_fn, profile.x, profile.accelerations)
