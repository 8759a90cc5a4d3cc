"""The residual metric, one implementation: residual energy at the goal, and residual swing.

``residual_energy(x) = E(x, u_h) - E(x_goal, u_h)`` with the model's energy ``E`` (paper eqs. 30-32:
kinetic plus elastic, and whatever the model declares) evaluated with the plant's parameters and the
goal's holding input ``u_h`` (:func:`robust_planner.dynamics.rest.holding_input`; 0 for the built-in models).
It is zero exactly when the plant rests at the goal and, for a conservative plant after the move,
constant in time: the energy left to vibrate.

Used by the offline evaluation (:mod:`robust_planner.methods.evaluation`), the plant node's simulator
(:mod:`robust_planner.analysis.plant`) and the bag report (:mod:`robust_planner.analysis.report`).
"""
from __future__ import annotations

import weakref
from typing import Any, Callable, Mapping

import numpy as np
import numpy.typing as npt
import sympy as sp

from .codegen import vectorize
from ..models.base import Model
from .rest import holding_input

__all__ = ["energy_function", "residual_energy", "peak_to_peak", "energy_violation"]

_cache: dict[int, tuple[weakref.ref[Model], Callable[..., Any]]] = {}


def energy_function(model: Model) -> Callable[..., Any]:
    """``E(x, u, p)`` compiled once per model (x shape (n,) or (n, K); returns shape (1,) or (1, K)).

    Cached by identity: an entry is used only while its model is alive and is that very model
    (an ``id`` can be reused after a model is freed).
    """
    hit = _cache.get(id(model))
    if hit is not None and hit[0]() is model:
        return hit[1]
    fn = vectorize((model.states, model.inputs, model.params), sp.Matrix([model.energy]), "energy")
    _cache[id(model)] = (weakref.ref(model), fn)
    return fn


def residual_energy(model: Model, x: npt.ArrayLike, goal: npt.ArrayLike,
                    parameters: Mapping[str, float]) -> np.ndarray:
    """``E(x, u_h) - E(goal, u_h)``, shape (K,) for ``x`` of shape (n, K), or () for shape (n,).

    Parameters
    ----------
    model : Model
    x : ndarray, shape (n,) or (n, K)
        Plant states.
    goal : sequence of float, shape (n,)
        The goal (rest) state.
    parameters : mapping of str to float
        All the plant's parameters, by name.
    """
    fn = energy_function(model)
    p = np.array([float(parameters[n]) for n in model.param_names])
    g = np.asarray(goal, dtype=float)
    u_h = np.nan_to_num(holding_input(model, g, parameters)[0])
    xx = np.asarray(x, dtype=float)
    e_goal = float(np.asarray(fn(g, u_h, p)).ravel()[0])
    if xx.ndim == 1:
        return np.asarray(float(np.asarray(fn(xx, u_h, p)).ravel()[0]) - e_goal)
    u = np.repeat(u_h[:, None], xx.shape[1], axis=1)
    return np.asarray(fn(xx, u, p)).ravel() - e_goal


def energy_violation(model: Model, goal: npt.ArrayLike, parameters: Mapping[str, float]) -> str:
    """Why the model's energy is no residual metric around the rest state ``goal`` (shape (n,)), or "".

    The residual ``E(x, u_h) - E(goal, u_h)`` must be >= 0 near the goal and grow with a vibration. On the
    linearisation: the gradient of ``E`` in the states at the goal is zero, and its Hessian there is positive
    semidefinite (a rigid-body motion, which E does not see, leaves zero directions) and not zero.
    """
    g = np.asarray(goal, dtype=float)
    u_h = np.nan_to_num(holding_input(model, g, parameters)[0])
    p = np.array([float(parameters[n]) for n in model.param_names])
    grad_fn, hess_fn = _energy_derivatives(model)
    try:
        with np.errstate(all="ignore"):
            grad = np.asarray(grad_fn(g, u_h, p), dtype=float).ravel()
            hess = np.asarray(hess_fn(g, u_h, p), dtype=float)
    except (TypeError, ValueError, ZeroDivisionError):
        return f"its energy {_expr(model)} does not evaluate to a number at the goal"
    if not (np.isfinite(grad).all() and np.isfinite(hess).all()):
        return f"its energy {_expr(model)} is not finite at the goal"
    eig = np.linalg.eigvalsh((hess + hess.T) / 2)
    scale = float(np.max(np.abs(eig)))
    if scale <= 1e-12:
        return f"its energy {_expr(model)} does not grow away from the goal (zero on the linearisation)"
    if eig.min() < -1e-9 * scale:
        return (f"its energy {_expr(model)} falls below its value at the goal in some direction (Hessian "
                f"eigenvalue {eig.min():.3g}): it cannot measure a residual")
    if np.linalg.norm(grad) > 1e-8 * max(1.0, scale):
        return f"its energy {_expr(model)} is not at a minimum at the goal (gradient {np.linalg.norm(grad):.3g})"
    return ""


_derivatives: dict[int, tuple[weakref.ref[Model], tuple[Callable[..., Any], Callable[..., Any]]]] = {}


def _energy_derivatives(model: Model) -> tuple[Callable[..., Any], Callable[..., Any]]:
    """``dE/dx`` (shape (n,)) and ``d2E/dx2`` (shape (n, n)) compiled once per model (as :func:`energy_function`)."""
    hit = _derivatives.get(id(model))
    if hit is not None and hit[0]() is model:
        return hit[1]
    import symengine as se

    args = (model.states, model.inputs, model.params)
    energy, xs = se.sympify(model.energy), [se.Symbol(s.name) for s in model.states]  # symengine: sympy's
    grad = [energy.diff(v) for v in xs]                                                 # took 0.3 s of an arm
    fns = (vectorize(args, se.DenseMatrix([[g] for g in grad]), "energy_gradient"),
           vectorize(args, se.DenseMatrix([[g.diff(v) for v in xs] for g in grad]), "energy_hessian", matrix=True))
    _derivatives[id(model)] = (weakref.ref(model), fns)
    return fns


def _expr(model: Model) -> str:
    text = str(model.energy)
    return text if len(text) <= 80 else text[:77] + "..."


def peak_to_peak(model: Model, x: np.ndarray) -> dict[str, float]:
    """Peak-to-peak position of each joint over the states ``x`` (shape (n, K)), by joint name."""
    xx = np.asarray(x, dtype=float)
    return {j.name: float(np.ptp(xx[model.state_index(j.position)])) for j in model.joints}
