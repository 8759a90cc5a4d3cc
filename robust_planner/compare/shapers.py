"""Input shapers (ZV, ZVD, EI) designed on the linearised plant, and the commands they shape.

Input shapers (Singer and Seering 1990; Vaughan, Yano and Singhose 2008), for an
undamped mode of frequency ``omega`` (rad/s), half period ``T/2 = pi / omega``:

* ZV:  amplitudes ``[1, 1] / 2`` at ``[0, T/2]``;
* ZVD: ``[1, 2, 1] / 4`` at ``[0, T/2, T]``;
* EI (tolerable vibration ``V``): ``[(1+V)/4, (1-V)/2, (1+V)/4]`` at ``[0, T/2, T]``;
* SI, specified insensitivity (Singhose, Seering and Singer 1997): the shortest positive shaper whose
  residual vibration stays at most ``V`` over a whole frequency band ``[w_lo, w_hi]`` (here: the band the
  requested parameter range implies). Designed by linear programming (:func:`si_shaper`): impulses on a
  fine grid of times, amplitudes ``A_i >= 0`` summing to 1, and for each of 60 frequencies of the band
  and 16 directions ``theta`` the projection ``sum_i A_i cos(w t_i - theta) <= V cos(pi / 16)``, which
  bounds ``|sum_i A_i exp(j w t_i)| <= V``; its duration is bisected to 0.5 % of the band's half
  period. It is at least as short as the classic SI shapers of the same ``V`` (which are positive
  shapers of that family) and widens as the band does (multi-hump EI shapers are among its feasible
  points).

A shaped command is the convolution of the shaper with a smooth nominal
command, here the nominal minimum-effort plan of duration ``T0``:
``u(t) = sum_i A_i u0(t - t_i)`` (torque mode) or, for a position drive,
``a(t) = sum_i A_i a0(t - t_i)`` for the actuated joint's acceleration. The
shaper is designed on the linearised plant at the goal: in torque mode the
mode of ``dx/dt = M x + G u``; in position mode the mode left when the
actuated joint is imposed, ``M - G M_v / G_v``.
"""
from __future__ import annotations

import math
from typing import Sequence

import numpy as np
import sympy as sp

from ..errors import InfeasibleError, PlanInputError
from ..linear import linearize
from ..models.base import A_REF, Q_REF, Model
from ..pmp import derive
from ..drive import position_input
from ..profile import Profile, hold_input
from ..solver import plan



SHAPERS = ("ZV", "ZVD", "EI", "SI")
SI_VTOL = 0.05
"""Residual vibration an SI shaper allows over its band (5 %, as EI's)."""


def residual_vibration(amplitudes: np.ndarray, times: np.ndarray, omega: np.ndarray) -> np.ndarray:
    """``V(w) = |sum_i A_i exp(j w t_i)|`` of an undamped mode (1 for an unshaped command), shape of ``omega``."""
    w = np.atleast_1d(np.asarray(omega, dtype=float))
    return np.abs(np.exp(1j * np.outer(w, times)) @ amplitudes)


def si_shaper(w_lo: float, w_hi: float, vtol: float = SI_VTOL, impulses: int = 41) -> tuple[np.ndarray, np.ndarray]:
    """The shortest positive shaper with ``V(w) <= vtol`` on ``[w_lo, w_hi]`` (see the module doc)."""
    from scipy.optimize import linprog

    if not (math.isfinite(w_lo) and math.isfinite(w_hi) and 0 < w_lo <= w_hi):
        raise PlanInputError(f"SI band must be 0 < w_lo <= w_hi rad/s, got {w_lo!r}, {w_hi!r}")
    if not 0 < vtol < 1:
        raise PlanInputError(f"SI tolerable vibration must be in (0, 1), got {vtol!r}")
    omegas = np.linspace(w_lo, w_hi, 60)
    thetas = np.arange(16) * (2 * math.pi / 16)
    bound = vtol * math.cos(math.pi / 16)

    def design(T: float) -> np.ndarray | None:
        t = np.linspace(0.0, T, impulses)
        rows = np.cos(np.outer(omegas, t)[:, None, :] - thetas[None, :, None]).reshape(-1, impulses)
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
    """The lowest modal frequency (rad/s) over ``param`` in ``[lo, hi]``: its least and largest value."""
    ws = [natural_frequency(model, goal, {**parameters, param: float(v)}, mode) for v in np.linspace(lo, hi, 5)]
    return min(ws), max(ws)


def shaper(kind: str, omega: float, vtol: float = 0.05,
           band: tuple[float, float] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Amplitudes and times (s) of an undamped ZV, ZVD, EI or SI shaper; amplitudes sum to 1.

    ZV, ZVD and EI are designed at ``omega``; SI over ``band`` (rad/s, default ``omega`` +- 20 %).
    """
    if not (math.isfinite(omega) and omega > 0):
        raise PlanInputError(f"shaper frequency must be > 0 rad/s, got {omega!r}")
    if kind == "SI":
        return si_shaper(*(band if band is not None else (0.8 * omega, 1.2 * omega)), vtol=vtol)
    half = math.pi / omega
    if kind == "ZV":
        return np.array([0.5, 0.5]), np.array([0.0, half])
    if kind == "ZVD":
        return np.array([0.25, 0.5, 0.25]), np.array([0.0, half, 2 * half])
    if kind == "EI":
        return np.array([(1 + vtol) / 4, (1 - vtol) / 2, (1 + vtol) / 4]), np.array([0.0, half, 2 * half])
    raise PlanInputError(f"shaper must be one of {', '.join(SHAPERS)}, got {kind!r}")


def natural_frequency(model: Model, goal: Sequence[float], parameters: dict[str, float], mode: str) -> float:
    """Lowest non-zero modal frequency (rad/s) of the plant linearised at ``goal``."""
    system = derive(model, (), False)
    p = np.array([parameters[n] for n in model.param_names])
    lin = linearize(system, np.asarray(goal, dtype=float), p)
    M = lin.M
    if mode == "position":
        v = model.state_index(model.actuated_joints[0].velocity)
        g = lin.G[:, model.effort_index]
        M = M - np.outer(g, M[v]) / g[v]
    freqs = np.abs(np.linalg.eigvals(M).imag)
    freqs = freqs[freqs > 1e-9]
    if freqs.size == 0:
        raise PlanInputError(f"the linearised {model.name} has no oscillatory mode in {mode} mode")
    return float(freqs.min())


def rigid_profile(model: Model, start: np.ndarray, goal: np.ndarray, parameters: dict[str, float],
                  duration: float) -> Profile:
    """The smooth command a shaper is convolved with: a rigid-body minimum-effort move.

    Every joint follows the double integrator's minimum-effort path
    ``q_j(t) = q_j0 + (q_jg - q_j0) (3 s^2 - 2 s^3)``, ``s = t / T0``
    (acceleration linear in time); the effort is the model's
    :attr:`~Model.rigid_effort` along it, e.g. ``(J1 + J2) a(t)`` for the
    flexible joint. Without ``rigid_effort`` the nominal minimum-effort plan
    of duration ``T0`` is used instead.
    """
    if model.rigid_effort is None:
        res = plan(model, start, goal, duration, (), None, parameters)
        if not res.success:
            raise InfeasibleError(f"nominal base command of {duration:.3f} s failed: {res.message}")
        return res.profile()
    act = model.actuated_joints[0]
    pos = [model.state_index(j.position) for j in model.joints]
    vel = [model.state_index(j.velocity) for j in model.joints]
    d = goal[pos] - start[pos]
    ia = model.state_index(act.position)
    eff = sp.lambdify((Q_REF, A_REF) + tuple(model.params), model.rigid_effort, "numpy")
    p = [parameters[n] for n in model.param_names]

    def shape(t: np.ndarray, order: int) -> np.ndarray:
        s = np.clip(np.atleast_1d(np.asarray(t, dtype=float)) / duration, 0.0, 1.0)
        return [3 * s**2 - 2 * s**3, (6 * s - 6 * s**2) / duration, (6 - 12 * s) / duration**2][order]

    def x_fn(t: np.ndarray) -> np.ndarray:
        x = np.tile(start, (np.atleast_1d(t).size, 1)).astype(float)
        x[:, pos] = start[pos] + np.outer(shape(t, 0), d)
        x[:, vel] = np.outer(shape(t, 1), d)
        return x

    def a_fn(t: np.ndarray) -> np.ndarray:
        return np.outer(shape(t, 2), d)

    def u_fn(t: np.ndarray) -> np.ndarray:
        u = np.zeros((np.atleast_1d(t).size, len(model.inputs)))
        u[:, model.effort_index] = eff(start[ia] + shape(t, 0) * (goal[ia] - start[ia]),
                                       shape(t, 2) * (goal[ia] - start[ia]), *p)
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

    def window(fn, t, before, after):
        t = np.atleast_1d(np.asarray(t, dtype=float))
        out = 0.0
        for a, ti in zip(amplitudes, times):
            tt = t - ti
            inside = ((tt >= 0) & (tt <= T0))[:, None]
            held = np.where((tt < 0)[:, None], before[None, :], after[None, :])
            out = out + a * np.where(inside, fn(np.clip(tt, 0, T0)), held)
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
