"""Time profile of a plan: what gets executed, saved, sampled and evaluated.

A :class:`Profile` is the executable part of a plan, independent of how it
was computed: the planned states and inputs on a time grid (and, in
process, the exact input function of the collocation solution).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from ..models.base import Model
from .pmp import nominal
from .rest import holding_input

__all__ = ["Profile", "Samples", "sample", "hold_input"]


@dataclass
class Profile:
    """Planned motion on ``[0, tf]``.

    Attributes
    ----------
    model : Model
    parameters : dict of str to float
        Model parameters the plan assumed.
    start, goal : ndarray, shape (n,)
    duration : float
        ``tf`` (s).
    t : ndarray, shape (M,)
        Sample times, ``t[0] = 0``, ``t[-1] = tf``.
    states : ndarray, shape (M, n)
    inputs : ndarray, shape (M, n_u)
    input_fn : callable, optional
        Exact inputs ``u(t)`` for an array of times, shape (len(t), n_u), when
        the plan is in process; otherwise inputs are interpolated monotonically
        (PCHIP) between samples.
    state_fn : callable, optional
        Exact states ``x(t)`` for an array of times, shape (len(t), n).
    accel_fn : callable, optional
        Joint accelerations ``a(t)`` for an array of times, shape (len(t), n_joints),
        overriding those derived from states and inputs (shaped position commands).
    breakpoints : tuple of float
        Times (s) inside ``(0, tf)`` where the input jumps (a bang-bang plan's switches): integrators
        restart there.
    """

    model: Model
    parameters: dict[str, float]
    start: np.ndarray
    goal: np.ndarray
    duration: float
    t: np.ndarray
    states: np.ndarray
    inputs: np.ndarray
    input_fn: Callable[[np.ndarray], np.ndarray] | None = None
    state_fn: Callable[[np.ndarray], np.ndarray] | None = None
    accel_fn: Callable[[np.ndarray], np.ndarray] | None = None
    breakpoints: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        # interpolants of the samples, built when first needed (an in-process plan has exact functions)
        self._interp: Any = None
        self._xinterp: Any = None
        self._ainterp: Any = None

    def _pchip(self, values: np.ndarray, extrapolate: bool = True) -> Any:
        from scipy.interpolate import PchipInterpolator

        return PchipInterpolator(self.t, values, axis=0, extrapolate=extrapolate)

    def acceleration_fn(self) -> Callable[[float], np.ndarray]:
        """``a(t)``: planned joint accelerations (zero outside ``[0, tf]``), shape (n_joints,)."""
        if self.accel_fn is not None:
            fn = self.accel_fn
            return lambda t: fn(np.array([t]))[0]
        if self.state_fn is not None and self.input_fn is not None:
            return lambda t: self.accelerations(np.array([t]))[0]
        if self._ainterp is None:
            self._ainterp = self._pchip(self.accelerations(self.t))
        interp, tf = self._ainterp, self.duration
        return lambda t: interp(t) if 0.0 <= t <= tf else np.zeros(len(self.model.joints))

    def u(self, t: float) -> np.ndarray:
        """Planned input at ``t`` (s) inside ``[0, tf]``, shape (n_u,)."""
        return np.asarray(self.u_many(np.array([t]))[0], dtype=float)

    def u_many(self, t: np.ndarray) -> np.ndarray:
        """Planned inputs at the times ``t`` (clamped to ``[0, tf]``), shape (len(t), n_u)."""
        t = np.minimum(np.maximum(np.atleast_1d(np.asarray(t, dtype=float)), 0.0), self.duration)  # clip, faster
        if self.input_fn is not None:
            return self.input_fn(t)
        if self._interp is None:
            self._interp = self._pchip(self.inputs)
        return np.asarray(self._interp(t), dtype=float)

    def x(self, t: np.ndarray) -> np.ndarray:
        """Planned states at ``t`` (clamped to ``[0, tf]``), shape (len(t), n)."""
        t = np.clip(np.atleast_1d(np.asarray(t, dtype=float)), 0.0, self.duration)
        if self.state_fn is not None:
            return self.state_fn(t)
        if self._xinterp is None:
            self._xinterp = self._pchip(self.states)
        return np.asarray(self._xinterp(t), dtype=float)

    def accelerations(self, t: np.ndarray) -> np.ndarray:
        """Planned accelerations of every joint, shape (len(t), n_joints); zero outside ``[0, tf]``."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        if self.accel_fn is not None:
            acc = np.array(self.accel_fn(t), dtype=float)
            acc[(t > self.duration) | (t < 0)] = 0.0
            return acc
        dyn = nominal(self.model)
        x = self.x(t).T
        u = self.u_many(t).T
        p = np.array(list(self.parameters.values()))
        xdot = dyn.F(x, u, p)
        acc = np.array([xdot[self.model.state_index(j.velocity)] for j in self.model.joints]).T
        acc[(t > self.duration) | (t < 0)] = 0.0
        return acc

    def velocities_at(self, t: np.ndarray) -> np.ndarray:
        t = np.atleast_1d(t)
        x = self.x(t)
        return np.array([x[:, self.model.state_index(j.velocity)] for j in self.model.joints]).T


def hold_input(model: Model, x: np.ndarray, parameters: dict[str, float]) -> np.ndarray:
    """Constant input that keeps ``x`` at rest: least-squares solution of ``f(x, u) = 0``, shape (n_u,)."""

    return holding_input(model, x, parameters)[0]


@dataclass
class Samples:
    """A plan sampled at a fixed period for controllers and PLCs.

    The duration is snapped up to a whole number of periods; samples past
    ``tf``, and always the last one (also when ``tf`` is a whole number of
    periods), hold the goal at rest: goal position, zero velocity and
    acceleration, and the model's holding effort at the goal (0 for the
    built-in models). A controller that holds the last point after the end
    (ros2_control's JTC does) then applies exactly what the joint needs.

    Attributes
    ----------
    t : ndarray, shape (K,)
        ``k * period``.
    joint_names : list of str
    positions, velocities, accelerations : ndarray, shape (K, n_joints)
    effort : ndarray, shape (K,)
        The (first) effort input: the one of a single-axis model.
    joint_efforts : ndarray, shape (K, n_joints)
        Each joint's effort (its driving input for an actuated joint, 0 for the others).
    """

    t: np.ndarray
    joint_names: list[str]
    positions: np.ndarray
    velocities: np.ndarray
    accelerations: np.ndarray
    effort: np.ndarray
    joint_efforts: np.ndarray


END_STEP = 1e-6
"""(s) With ``exact_end``, the rest point follows the point at ``tf`` by this much."""


def sample(profile: Profile, period: float, joint_names: list[str] | None = None,
           exact_end: bool = False) -> Samples:
    """Sample ``profile`` every ``period`` s.

    Without ``exact_end`` the grid is uniform (``k * period``), the duration snapped up to whole
    periods: for a PLC that holds each sample (zero-order hold). With ``exact_end`` (for a controller
    that interpolates linearly between points, as JTC does its effort): the grid points before ``tf``,
    a point at ``tf`` with the plan's end values (the effort just before the end, ``u(tf-)``), and the
    rest point ``END_STEP`` later, so that interpolation keeps the plan's impulse to the very end.
    """
    if not (math.isfinite(period) and period > 0):
        raise ValueError(f"sample period must be > 0 s, got {period!r}")
    model = profile.model
    count = int(math.ceil(profile.duration / period - 1e-9))
    if exact_end:
        inner = np.arange(count) * period
        t = np.concatenate([inner[inner < profile.duration - 1e-9], [profile.duration, profile.duration + END_STEP]])
    else:
        t = np.arange(count + 1) * period
    x = profile.x(t)
    pos = np.array([x[:, model.state_index(j.position)] for j in model.joints]).T
    vel = np.array([x[:, model.state_index(j.velocity)] for j in model.joints]).T
    acc = profile.accelerations(t)
    per_joint = model.joint_efforts(profile.u_many(t))
    after = t > profile.duration
    after[-1] = True  # the last point is the rest state a controller holds, whatever tf is against the period
    per_joint[after] = model.joint_efforts(hold_input(model, profile.goal, profile.parameters))[0]
    eff = per_joint[:, model.joints.index(model.actuated_joints[0])].copy()
    goal_pos = np.array([profile.goal[model.state_index(j.position)] for j in model.joints])
    pos[after] = goal_pos
    vel[after] = 0.0
    acc[after] = 0.0
    names = joint_names or [j.name for j in model.joints]
    return Samples(t, list(names), pos, vel, acc, eff, per_joint)


def knot_input(knots: np.ndarray, u: np.ndarray) -> Callable[[np.ndarray], np.ndarray]:
    """The piecewise-linear input through ``(knots, u)`` as ``u(t)``, shape (len(t), n_u).

    ``knots`` (shape (K,), non-decreasing; a time given twice is a jump) and ``u`` (shape (K, n_u));
    ``t`` is clamped to ``[knots[0], knots[-1]]``.
    """
    knots = np.asarray(knots, dtype=float)
    u = np.asarray(u, dtype=float)

    def fn(t: np.ndarray) -> np.ndarray:
        tt = np.clip(np.atleast_1d(np.asarray(t, dtype=float)), knots[0], knots[-1])
        return np.stack([np.interp(tt, knots, u[:, j]) for j in range(u.shape[1])], axis=1)

    return fn


def jumps(knots: np.ndarray) -> tuple[float, ...]:
    """The times given twice in a non-decreasing knot sequence (where a piecewise-linear input jumps)."""
    k = np.asarray(knots, dtype=float)
    return tuple(float(v) for v in k[1:][np.diff(k) == 0.0])
