"""Direct minimum-effort plans for plant copies: the fallback where the boundary value problem fails.

Multi-model robustness (terms ``p@v``, :mod:`robust_planner.dynamics.sensitivity`) asks every copy of the plant
to end at rest at the goal under one input. Where the two-point boundary value problem cannot be
solved (short moves that need large, fast inputs: the copies' costates grow steeply and the
collocation mesh explodes), the same problem is solved directly:

.. math::
    \\min_w \\tfrac12 \\int_0^{t_f} u^T u\\,dt = \\tfrac12 w^T Q w \\quad\\text{s.t.}\\quad
    x_j(t_f; w) = x_f \\ \\text{for the nominal plant and every copy } j

with the input piecewise linear on ``N`` intervals (knots ``w``; ``Q`` is the exact Gram matrix of the
hat functions, ``h/6 [1 2 1]``), the end states by RK4 (CasADi, exact derivatives, the kernel of
:mod:`robust_planner.methods.minimax`). Gauss-Newton on the KKT system: each step solves the equality
constrained quadratic program of the linearised end states (least squares where end conditions are
redundant, e.g. the copies' common centre of mass), with a backtracking line search on the end-state
error. Without an effort limit only; the plan is validated by re-simulation (RK4 at 16 steps per
interval) like every other plan.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, replace
from typing import Any, Mapping, Sequence

import numpy as np
import numpy.typing as npt

from .minimax import (FINE_SUBSTEPS, Trajectory, _discretisation_for, _kernel, _simulate, _trajectory, mapped,
    effort_of)
from ..models.base import Model
from ..dynamics.rest import holding_input

__all__ = ["DirectOutcome", "copies_plan", "augmented_plan", "MAX_ITERATIONS", "AUGMENTED_ITERATIONS"]

MAX_ITERATIONS = 40
AUGMENTED_ITERATIONS = 150
"""Gauss-Newton steps allowed to the sensitivity conditions (:func:`augmented_plan`): from the nominal input
they need more than copies do (the two-link elastic arm robust to its payload: about 150)."""


@dataclass(frozen=True)
class DirectOutcome:
    """Result of :func:`copies_plan`.

    Attributes
    ----------
    success : bool
        Converged, and every plant ends at the goal to ``goal_tol`` when re-simulated.
    message : str
    trajectory : Trajectory or None
    goal_error : float
        Largest re-simulated end-state error over the nominal plant and the copies.
    cost : float
        ``J = 1/2 int u^T u dt`` (exact for the piecewise-linear input).
    peak_effort : float
    intervals : int
    iterations : int
    seconds : float
    """

    success: bool
    message: str
    trajectory: Trajectory | None
    goal_error: float
    cost: float
    peak_effort: float
    intervals: int
    iterations: int
    seconds: float


def copies_plan(model: Model, x0: npt.ArrayLike, xf: npt.ArrayLike, tf: float, params: Mapping[str, float],
                copies: Sequence[Mapping[str, float]], goal_tol: float = 1e-6) -> DirectOutcome:
    """The minimum-effort input bringing the nominal plant and the ``copies`` (full parameter sets) to ``xf``.

    Gauss-Newton on the KKT system of ``min 1/2 w^T Q w`` (``Q`` the exact Gram matrix of the piecewise-linear
    input) subject to every plant's RK4 end state at ``xf``, then a defect correction by the fine
    re-simulation; validated by re-simulation of every plant.
    """
    return _plants_plan(_Plants(model, x0, xf, tf, params, copies, goal_tol))


@dataclass(frozen=True)
class _Plants:
    """What :func:`copies_plan` is asked: the plants (the nominal one and the copies) and the goal."""

    model: Model
    x0: npt.ArrayLike
    xf: npt.ArrayLike
    tf: float
    params: Mapping[str, float]
    copies: Sequence[Mapping[str, float]]
    goal_tol: float


def _plants_plan(problem: _Plants, w0: np.ndarray | None = None, most: int = MAX_ITERATIONS) -> DirectOutcome:
    """:func:`copies_plan`, Gauss-Newton from the knots ``w0`` (default: rest) for at most ``most`` steps."""
    model, x0, xf, tf, params, copies, goal_tol = (problem.model, problem.x0, problem.xf, problem.tf,
                                                   problem.params, problem.copies, problem.goal_tol)
    t0 = time.perf_counter()
    x0a, xfa = np.asarray(x0, dtype=float), np.asarray(xf, dtype=float)
    plants = [dict(params)] + [dict(c) for c in copies]
    u_h = np.nan_to_num(holding_input(model, xfa, params)[0])
    N, substeps = _discretisation_for(model, xfa, u_h, plants, tf, per_period=40)
    grid = _Grid(model, x0a, xfa, N, tf / N, np.array([[pl[nm] for nm in model.param_names] for pl in plants]).T)
    Q = np.kron(_gram(N, grid.h), np.eye(len(model.inputs)))
    if w0 is not None and np.size(w0) != grid.nw:
        w0 = None  # another grid: start from rest
    w, A, iterations = _gauss_newton(grid, mapped(_kernel(model, N, substeps).lin, grid.M), Q, goal_tol, w0, most)
    w = _defect_corrected(grid, w, np.block([[Q, A.T], [A, np.zeros((A.shape[0], A.shape[0]))]]), goal_tol)
    knots = np.linspace(0.0, tf, N + 1)
    u = w.reshape(N + 1, len(model.inputs))
    XT = _simulate(model, x0a, knots, u, grid.P.T)
    goal_error = float(np.abs(XT - xfa[:, None]).max())
    ok = bool(np.isfinite(goal_error) and goal_error <= goal_tol)
    message = (f"solved by the direct method ({N} input intervals, {iterations} Gauss-Newton steps; re-simulated "
               f"with RK4 at {FINE_SUBSTEPS} steps per interval: every plant within {goal_error:.2g} of the goal)")
    if not ok:
        message = f"the direct method leaves a plant {goal_error:.3g} from the goal (tolerance {goal_tol:g})"
    traj = _trajectory(model, x0a, knots, u, params) if ok else None
    return DirectOutcome(ok, message, traj, goal_error, effort_of(u, grid.h, model.weights),
                         float(np.abs(u[:, list(model.effort_indices)]).max()), N, iterations, time.perf_counter() - t0)


@dataclass(frozen=True)
class _Grid:
    """The plants on the input grid: ``N`` intervals of ``h`` s, the parameter columns ``P`` (n_p, M)."""

    model: Model
    x0: np.ndarray
    xf: np.ndarray
    N: int
    h: float
    P: np.ndarray

    @property
    def M(self) -> int:
        return int(self.P.shape[1])

    @property
    def nw(self) -> int:
        return len(self.model.inputs) * (self.N + 1)


def _gram(N: int, h: float) -> np.ndarray:
    """The exact Gram matrix ``int phi_i phi_j dt`` of the hat functions of one input channel, (N+1, N+1)."""
    q = np.zeros((N + 1, N + 1))
    i = np.arange(N)
    q[i, i] += h / 3
    q[i + 1, i + 1] += h / 3
    q[i, i + 1] += h / 6
    q[i + 1, i] += h / 6
    return q


def _gauss_newton(g: _Grid, lin: Any, Q: np.ndarray, goal_tol: float, w0: np.ndarray | None = None,
                  most: int = MAX_ITERATIONS) -> tuple[np.ndarray, np.ndarray, int]:
    """Damped Gauss-Newton steps on the KKT system from ``w0`` (default 0), at most ``most``; returns ``w``,
    the end states' Jacobian there (M n, nw) and the steps taken."""
    n, nw = g.model.n, g.nw

    def residual(w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        xT, J = lin(w, g.P, g.h, g.x0)
        r = (np.asarray(xT) - g.xf[:, None]).T.reshape(-1)  # plant by plant
        A = np.asarray(J).reshape(n, g.M, nw).transpose(1, 0, 2).reshape(g.M * n, nw)
        return r, A

    w = np.zeros(nw) if w0 is None else np.asarray(w0, dtype=float).copy()
    r, A = residual(w)
    scale = max(float(np.abs(g.x0 - g.xf).max()), 1e-12)
    iterations = 0
    for iterations in range(1, most + 1):
        # KKT of min 1/2 (w + d)^T Q (w + d) s.t. A d = -r; lstsq absorbs redundant (dependent) rows
        K = np.block([[Q, A.T], [A, np.zeros((A.shape[0], A.shape[0]))]])
        d = np.linalg.lstsq(K, np.concatenate([-Q @ w, -r]), rcond=1e-12)[0][:nw]
        step, err0 = 1.0, float(np.abs(r).max())
        while True:
            r_new, A_new = residual(w + step * d)
            if float(np.abs(r_new).max()) <= max(err0, 1e-9 * scale) * (1 - 1e-4 * step) or step < 1e-3:
                break
            step *= 0.5
        w, r, A = w + step * d, r_new, A_new
        if float(np.abs(r).max()) <= 1e-3 * goal_tol and step == 1.0 and float(np.abs(d).max()) < 1e-8 * (
                1 + float(np.abs(w).max())):
            break
    return w, A, iterations


def _defect_corrected(g: _Grid, w: np.ndarray, K: np.ndarray, goal_tol: float) -> np.ndarray:
    """The end states of the fine re-simulation driven to the goal with the coarse KKT matrix ``K``."""
    fine = mapped(_kernel(g.model, g.N, FINE_SUBSTEPS).end, g.M)
    for _ in range(3):
        r_fine = (np.asarray(fine(w, g.P, g.h, g.x0)) - g.xf[:, None]).T.reshape(-1)
        if float(np.abs(r_fine).max()) <= 1e-3 * goal_tol:
            break
        w = w + np.linalg.lstsq(K, np.concatenate([np.zeros(g.nw), -r_fine]), rcond=1e-12)[0][:g.nw]
    return w


COSTLY = 30.0
"""A sensitivity plan whose effort exceeds this many times the nominal plan's says so in its message."""

_augmented: dict[tuple[int, tuple[str, ...]], tuple[Any, Model]] = {}


def _augmented_model(model: Model, robust: tuple[str, ...]) -> tuple[Any, Model]:
    """The augmented system of ``robust`` (:func:`robust_planner.dynamics.sensitivity.augment`) and the same
    as a plant of its own: states ``z = [x; S ...]``, the model's inputs and parameters (cached per model)."""
    from ..dynamics.sensitivity import augment

    key = (id(model), robust)
    hit = _augmented.get(key)
    if hit is not None and hit[0].model is model:  # an id is reused once its model is gone: check the model
        return hit
    aug = augment(model, robust)
    zm = Model(name=f"{model.name}_augmented", states=aug.z, state_units=("1",) * aug.N, inputs=model.inputs,
               input_units=model.input_units, params=model.params, nominal=model.nominal,
               param_units=model.param_units, f=aug.F, joints=model.joints, effort_input=model.effort_input,
               energy=model.energy, input_weights=model.input_weights)
    _augmented[key] = (aug, zm)
    return aug, zm


def augmented_plan(model: Model, robust: Sequence[str], x0: npt.ArrayLike, xf: npt.ArrayLike, tf: float,
                   params: Mapping[str, float], goal_tol: float = 1e-6) -> DirectOutcome:
    """The robustness end conditions of sensitivity terms (first, second order; copies) in the direct
    transcription: the augmented system ``z' = F(z, u)`` as one plant, ``z(0) = [x0; 0]`` and
    ``z(tf) = [xf; 0]`` (:func:`copies_plan` on it, from the nominal plan's input, then from rest, at most
    :data:`AUGMENTED_ITERATIONS` steps). The outcome's trajectory carries the model's states only; its message
    says when the plan costs more than :data:`COSTLY` times the nominal one."""
    aug, zm = _augmented_model(model, tuple(robust))
    x0a, xfa = np.asarray(x0, dtype=float), np.asarray(xf, dtype=float)
    start = copies_plan(model, x0a, xfa, tf, params, [], goal_tol)
    w0 = start.trajectory.u.reshape(-1) if start.success and start.trajectory is not None else None
    problem = _Plants(zm, aug.initial(x0a), aug.target(xfa), tf, params, [], goal_tol)
    out = _plants_plan(problem, w0, AUGMENTED_ITERATIONS)
    if not out.success and w0 is not None:  # the nominal input can lead Gauss-Newton astray: from rest
        out = _plants_plan(problem, None, AUGMENTED_ITERATIONS)
    if out.trajectory is None:
        return out
    n = model.n
    tr = out.trajectory
    message = out.message.replace("every plant", "the states and their sensitivities")
    if start.success and out.cost > COSTLY * start.cost:
        message += (f"; it needs {out.cost / start.cost:.0f} times the nominal plan's effort (peak "
                    f"{out.peak_effort:.3g} against {start.peak_effort:.3g}): a solution of the first-order "
                    "conditions far from the nominal plan, which can vibrate more than it away from the nominal "
                    "parameters; check it over the range (evaluate), or plan the worst case over a range (P=LO:HI)")
    return replace(out, trajectory=replace(tr, x=tr.x[:, :n], dx=tr.dx[:, :n]), message=message)
