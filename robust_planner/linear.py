"""Linearised (LTI) problem: reachability of the end conditions and the initial guess.

Around a rest point ``z_e`` (with ``u = 0``) the augmented dynamics are
approximated by ``dz/dt = M z + G u + d`` with ``M = dF/dz``, ``G = dF/du`` and
``d = F(z_e, 0) - M z_e``. Two things follow from it in closed form:

* the controllability Gramian ``W(tf) = int_0^tf e^{M s} G G^T e^{M^T s} ds``
  (Van Loan's block exponential), whose range is the set of end states the
  input can move: end conditions outside it are redundant or unreachable;
* the minimum-effort solution of the linear problem, ``u = -G^T lambda``,
  ``dlambda/dt = -M^T lambda``, used as the initial guess of the nonlinear
  boundary value problem. For a linear plant it *is* the exact solution.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from .pmp import PMPSystem

__all__ = ["Linearization", "linearize", "gramian", "lq_solution"]


@dataclass(frozen=True)
class Linearization:
    """``dz/dt = M z + G u + d`` about a rest point.

    Attributes
    ----------
    M : ndarray, shape (N, N)
    G : ndarray, shape (N, n_u)
    d : ndarray, shape (N,)
    """

    M: np.ndarray
    G: np.ndarray
    d: np.ndarray


def linearize(system: PMPSystem, z_e: np.ndarray, p: np.ndarray) -> Linearization:
    """Linearise the augmented dynamics of ``system`` about ``(z_e, u = 0)``."""
    z_e = np.asarray(z_e, dtype=float)
    u0 = np.zeros(len(system.aug.model.inputs))
    M = system.F_z(z_e, u0, p)
    G = system.F_u(z_e, u0, p)
    d = system.F(z_e, u0, p) - M @ z_e
    return Linearization(M, G, d)


def gramian(lin: Linearization, tf: float) -> np.ndarray:
    """Controllability Gramian over ``[0, tf]``, shape (N, N), symmetric PSD."""
    N = lin.M.shape[0]
    block = np.zeros((2 * N, 2 * N))
    block[:N, :N] = -lin.M
    block[:N, N:] = lin.G @ lin.G.T
    block[N:, N:] = lin.M.T
    E = sla.expm(block * tf)
    phi_T = E[N:, N:]  # = expm(M^T tf)
    W = phi_T.T @ E[:N, N:]
    return np.asarray((W + W.T) / 2, dtype=float)


def lq_solution(
    lin: Linearization,
    z0: np.ndarray,
    z_target: np.ndarray,
    keep: np.ndarray,
    tf: float,
    n_nodes: int,
) -> np.ndarray:
    """Minimum-effort solution of the linear problem on a uniform mesh.

    The end conditions are ``z(tf)[i] = z_target[i]`` for kept ``i`` and the
    transversality condition ``lambda(tf)[i] = 0`` for the others.

    Parameters
    ----------
    lin : Linearization
    z0, z_target : ndarray, shape (N,)
    keep : ndarray of bool, shape (N,)
    tf : float
        Duration (s).
    n_nodes : int
        Mesh size on ``[0, tf]``.

    Returns
    -------
    y : ndarray, shape (2N, n_nodes)
        ``[z; lambda]`` at ``t = linspace(0, tf, n_nodes)``. Where the
        conditions are inconsistent (an unreachable end condition kept by
        mistake) the least-squares solution is returned.
    """
    M, G, d = lin.M, lin.G, lin.d
    N = M.shape[0]
    H = np.zeros((2 * N + 1, 2 * N + 1))
    H[:N, :N] = M
    H[:N, N : 2 * N] = -G @ G.T
    H[:N, 2 * N] = d
    H[N : 2 * N, N : 2 * N] = -M.T
    step = sla.expm(H * (tf / (n_nodes - 1)))
    E = np.linalg.matrix_power(step, n_nodes - 1)
    # y(tf) = E [z0; lam0; 1]; unknown lam0
    base = E[:, :N] @ z0 + E[:, 2 * N]
    dlam = E[:, N : 2 * N]
    rows = np.concatenate([np.flatnonzero(keep), N + np.flatnonzero(~keep)])
    rhs = np.concatenate([z_target[keep], np.zeros((~keep).sum())]) - base[rows]
    lam0 = np.linalg.lstsq(dlam[rows], rhs, rcond=None)[0]
    w = np.concatenate([z0, lam0, [1.0]])
    out = np.empty((2 * N, n_nodes))
    for i in range(n_nodes):
        out[:, i] = w[: 2 * N]
        w = step @ w
    return out
