"""Rest states of a model: the holding input, and whether a state can be held still.

A state ``x`` is a rest state when every joint velocity is zero and some
constant input holds it there:

.. math:: f(x, u_h, p) = a(x, p) + G(x, p)\\, u_h = 0,

with ``u_h`` the least-squares solution of ``G u = -a`` (shape (n_u,)). A goal
must be a rest state, and its holding effort must lie within the effort
limit; a start need not be (a deflected spring is physically possible).
"""
from __future__ import annotations

from typing import Mapping, Sequence

import numpy as np
import numpy.typing as npt

from ..models.base import Model
from .drive import affine_parts, hold
from .pmp import nominal

__all__ = ["holding_input", "rest_violation", "coast", "rest_goal", "equilibrium", "rest_from_positions"]

REST_TOL = 1e-9
"""Relative tolerance on ``|f(x, u_h)|`` (scaled by ``1 + |a(x)|``)."""


def _rate(unit: str) -> str:
    """Unit of the time derivative: ``m/s`` -> ``m/s^2``."""
    return unit[:-2] + "/s^2" if unit.endswith("/s") else f"{unit}/s"


def _affine_parts(model: Model, x: np.ndarray, parameters: Mapping[str, float]) -> tuple[np.ndarray, np.ndarray]:
    """``a(x, p)`` and ``G(x, p)`` of ``f = a + G u`` (:func:`robust_planner.dynamics.drive.affine_parts`), by name."""
    return affine_parts(model, x, np.array([parameters[n] for n in model.param_names]))


def holding_input(model: Model, x: npt.ArrayLike, parameters: Mapping[str, float]) -> tuple[np.ndarray, np.ndarray]:
    """``(u_h, r)``: the input that best holds ``x`` still (shape (n_u,)) and ``r = f(x, u_h)`` (shape (n,)).

    Both are NaN where the dynamics are not finite at ``x``.
    """
    return hold(*_affine_parts(model, np.asarray(x, dtype=float), parameters))


def rest_violation(model: Model, x: Sequence[float], parameters: Mapping[str, float],
                   effort_limit: float | Sequence[float] | None = None) -> str | None:
    """None when ``x`` is a rest state held within ``effort_limit`` (one bound, or one per effort input);
    otherwise the reason, naming joints."""
    xx = np.asarray(x, dtype=float)
    moving = [j.name for j in model.joints if xx[model.state_index(j.velocity)] != 0.0]
    if moving:
        return f"joint(s) {', '.join(moving)} not at rest (velocity is not 0)"
    a, G = _affine_parts(model, xx, parameters)
    u, r = hold(a, G)
    if not np.all(np.isfinite(r)):
        return "the dynamics are not finite there"
    bad = np.flatnonzero(np.abs(r) > REST_TOL * (1.0 + float(np.max(np.abs(a)))))
    if bad.size:
        names = {model.state_index(j.velocity): j.name for j in model.joints}
        parts = [f"{names.get(int(i), model.state_names[int(i)])} would accelerate "
                 f"(d{model.state_names[int(i)]}/dt = {r[i]:.3g} {_rate(model.state_units[int(i)])})" for i in bad]
        return f"no {model.effort_label} holds it still: {', '.join(parts)}"
    if effort_limit is None:
        return None
    limits = np.broadcast_to(np.asarray(effort_limit, dtype=float), (len(model.effort_inputs),))
    for name, i, lim in zip(model.effort_inputs, model.effort_indices, limits):
        e = float(u[i])
        if abs(e) > lim:
            return f"holding it needs {name} = {e:.4g}, beyond the effort limit {lim:g}"
    return None


def rest_goal(model: Model, q_end: Sequence[float], parameters: Mapping[str, float]) -> np.ndarray:
    """The rest state (shape (n,)) with the actuated joints at ``q_end`` (one each, in the model's order): the
    goal a move to those positions is measured against when only they are known (a trajectory, a recording).

    With one actuated joint every joint at its position when that is a rest state (a spring relaxed, as the
    flexible joint and the belt rest); otherwise (a crane's rope angle, several carts) the actuated joints at
    theirs and the other joints at 0 (a load hanging still), as configs give the goals of cranes; when that is
    no rest state either, the other joints where the model rests (:func:`equilibrium`: an arm under gravity),
    and the guess as it is if none is found.
    """
    goal = np.zeros(model.n)
    if len(q_end) == 1:
        for j in model.joints:
            goal[model.state_index(j.position)] = float(q_end[0])
        if rest_violation(model, goal.tolist(), parameters) is None:
            return goal
        goal[:] = 0.0
    for j, q in zip(model.actuated_joints, q_end):
        goal[model.state_index(j.position)] = float(q)
    solved = equilibrium(model, goal, parameters)
    return solved if solved is not None else goal


def equilibrium(model: Model, guess: npt.ArrayLike, parameters: Mapping[str, float]) -> np.ndarray | None:
    """The rest state nearest ``guess`` (shape (n,)) with the actuated joints where ``guess`` has them: the
    positions of the other joints solved numerically so that some input holds the state still (a spring
    deflected by gravity, ``k (q - th) = G(th)``), velocities 0; ``guess`` itself when it rests. None when no
    rest state is found from ``guess`` (Levenberg-Marquardt on ``f(x, u_h)``, the residual no input cancels, to :data:`REST_TOL`).

    No symbolic work: each step evaluates the model's compiled ``a(x)`` and ``G(x)``.
    """
    from scipy.optimize import least_squares

    x = np.asarray(guess, dtype=float).copy()
    for j in model.joints:
        x[model.state_index(j.velocity)] = 0.0
    if rest_violation(model, x.tolist(), parameters) is None:  # a guess that rests is the answer
        return x
    free = [model.state_index(j.position) for j in model.joints if not j.actuated]
    if not free:
        return None

    def residual(v: np.ndarray) -> np.ndarray:
        y = x.copy()
        y[free] = v
        _, r = holding_input(model, y, parameters)
        out: np.ndarray = np.nan_to_num(r, nan=1e6)
        return out

    try:
        sol = least_squares(residual, x[free], method="lm", xtol=1e-14, ftol=1e-14, gtol=1e-14, max_nfev=200)
    except (ValueError, np.linalg.LinAlgError):
        return None
    x[free] = sol.x
    return x if rest_violation(model, x.tolist(), parameters) is None else None


def rest_from_positions(model: Model, positions: Sequence[float], parameters: Mapping[str, float]) -> list[float]:
    """The rest state a config's ``start_positions``/``goal_positions`` name (shape (n,)).

    One position per joint (or one for all): :meth:`Model.rest_state`, as given. One per *actuated* joint, in a
    model with joints that are not: those joints where the model rests with the actuated ones there
    (:func:`equilibrium`), e.g. an elastic arm under gravity, whose links hang below the motors by the springs'
    deflection. With a single actuated joint one position is both: every joint there when that is a rest
    state (a relaxed spring), else the rest with the actuated joint there. Raises :class:`~robust_planner.errors.ModelError` for another count, or when no rest state
    has the actuated joints there.
    """
    from ..errors import ModelError

    pos = list(positions)
    actuated = model.actuated_joints
    motors_only = len(pos) == len(actuated) < len(model.joints)
    if not motors_only:
        if len(pos) not in (1, len(model.joints)) and len(actuated) < len(model.joints):
            raise ModelError(f"model {model.name!r} has {len(model.joints)} joints "
                             f"({', '.join(j.name for j in model.joints)}) of which {len(actuated)} actuated "
                             f"({', '.join(j.name for j in actuated)}); got {len(pos)} positions")
        return model.rest_state(pos)
    if len(pos) == 1:
        model.rest_state(pos)  # one for all joints: their units must agree (ModelError names them otherwise)
    x = rest_goal(model, pos, parameters)  # the rest a recording of a move to these positions is measured about
    if rest_violation(model, x.tolist(), parameters) is None:
        return [float(v) for v in x]
    if len(pos) == 1:  # one for all, as given: the config's goal check says why it is no rest state
        return model.rest_state(pos)
    raise ModelError(f"model {model.name!r} has no rest state found with "
                     + ", ".join(f"{j.name} = {q:g}" for j, q in zip(actuated, pos)))


def coast(model: Model, x0: Sequence[float], parameters: Mapping[str, float], duration: float,
          u: Sequence[float] | None = None) -> np.ndarray:
    """``x(duration)`` from ``x0`` (shape (n,)) under the constant input ``u`` (shape (n_u,); default 0):
    what the plant does while a controller holds its last command and the next plan is computed.

    Used to predict a measured state forward to the planned start time.
    """
    from scipy.integrate import solve_ivp

    xx = np.asarray(x0, dtype=float)
    if duration <= 0:
        return xx.copy()
    uu = np.zeros(len(model.inputs)) if u is None else np.asarray(u, dtype=float)
    dyn = nominal(model)
    p = np.array([parameters[n] for n in model.param_names])
    sol = solve_ivp(lambda _t, x: dyn.F(x, uu, p), (0.0, float(duration)), xx, method="DOP853",
                    rtol=1e-10, atol=1e-12)
    return np.asarray(sol.y[:, -1], dtype=float)
