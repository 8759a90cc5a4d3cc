"""The drive: the input that makes a control-affine plant do what is asked, one implementation.

Every model here is control affine, ``f(x, u, p) = a(x, p) + G(x, p) u`` with ``a = f(x, 0, p)``
(shape (n,)) and ``G = df/du`` (shape (n, n_u)). Two questions are asked of it:

* **hold** (torque drive at rest): the constant ``u`` that keeps ``x`` still, the least-squares
  solution of ``G u = -a`` over all states (:func:`hold`);
* **position drive**: the ``u`` that gives the actuated joints the accelerations ``acc``, the
  least-squares solution of ``G_v u = acc - a_v`` over the actuated joints' velocity rows ``v``
  (:func:`position_input`; exact when ``G_v`` is square and regular, as for one motor).

Used by the rest-state checks (:mod:`robust_planner.dynamics.rest`), the evaluation's position mode
(:mod:`robust_planner.methods.evaluation`) and the comparison's retargeting of position-drive plans
(:mod:`robust_planner.analysis.compare`).
"""
from __future__ import annotations

import numpy as np

from ..models.base import Model
from .pmp import nominal

__all__ = ["affine_parts", "hold", "position_input", "velocity_rows"]


def affine_parts(model: Model, x: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``a(x, p)`` (shape (n,)) and ``G(x, p)`` (shape (n, n_u)) of ``f = a + G u``; ``p`` by model order."""
    dyn = nominal(model)
    u0 = np.zeros(len(model.inputs))
    with np.errstate(all="ignore"):
        a = np.asarray(dyn.F(x, u0, p), dtype=float).reshape(-1)
        G = np.asarray(dyn.F_u(x, u0, p), dtype=float).reshape(model.n, len(model.inputs))
    return a, G


def _solve(G: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Least-squares (exact when square and regular) ``u`` of ``G u = b``."""
    if G.shape[0] == G.shape[1]:
        try:
            return np.linalg.solve(G, b)
        except np.linalg.LinAlgError:
            pass
    return np.asarray(np.linalg.lstsq(G, b, rcond=None)[0], dtype=float)


def hold(a: np.ndarray, G: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(u, a + G u)``: the least-squares ``u`` of ``G u = -a`` and what it leaves (NaN where not finite)."""
    if not (np.all(np.isfinite(a)) and np.all(np.isfinite(G))):
        return np.full(G.shape[1], np.nan), np.full(a.shape, np.nan)
    u = np.linalg.lstsq(G, -a, rcond=None)[0]
    return u, a + G @ u


def velocity_rows(model: Model) -> list[int]:
    """State indices of the actuated joints' velocities (the rows a position drive prescribes)."""
    return [model.state_index(j.velocity) for j in model.actuated_joints]


def position_input(model: Model, x: np.ndarray, acc: np.ndarray, p: np.ndarray) -> np.ndarray:
    """The input (shape (n_u,)) giving the actuated joints the accelerations ``acc`` (shape (n_act,)) at ``x``."""
    a, G = affine_parts(model, np.asarray(x, dtype=float), p)
    rows = velocity_rows(model)
    return _solve(G[rows], np.asarray(acc, dtype=float) - a[rows])
