"""Input shapers (ZV, ZVD, EI) designed on the linearised plant, and the commands they shape.

Input shapers (Singer and Seering 1990; Vaughan, Yano and Singhose 2008), for an
undamped mode of frequency ``omega`` (rad/s), half period ``T/2 = pi / omega``:

* ZV:  amplitudes ``[1, 1] / 2`` at ``[0, T/2]``;
* ZVD: ``[1, 2, 1] / 4`` at ``[0, T/2, T]``;
* EI (tolerable vibration ``V``): ``[(1+V)/4, (1-V)/2, (1+V)/4]`` at ``[0, T/2, T]``.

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



SHAPERS = ("ZV", "ZVD", "EI")


def shaper(kind: str, omega: float, vtol: float = 0.05) -> tuple[np.ndarray, np.ndarray]:
    """Amplitudes and times (s) of an undamped ZV, ZVD or EI shaper; amplitudes sum to 1."""
    if not (math.isfinite(omega) and omega > 0):
        raise PlanInputError(f"shaper frequency must be > 0 rad/s, got {omega!r}")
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
