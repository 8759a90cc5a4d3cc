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

import math
from dataclasses import dataclass
from typing import Mapping, Sequence, Union

import numpy as np
import scipy.linalg as sla

from .pmp import ModelFunctions, PMPSystem

__all__ = ["Linearization", "linearize", "gramian", "lq_solution", "min_peak_effort", "min_peak_input"]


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


def linearize(system: "PMPSystem | ModelFunctions", z_e: np.ndarray, p: np.ndarray) -> Linearization:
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


Efforts = Union[int, Sequence[int], Mapping[int, float]]
"""The effort inputs of :func:`min_peak_input`: one index, several, or a mapping of each index to its share."""


def min_peak_effort(lin: Linearization, z0: np.ndarray, z_target: np.ndarray, keep: np.ndarray, tf: float,
                    effort_index: Efforts, intervals: int = 200) -> float:
    """Smallest ``max |u_e| / share_e`` of the linear problem in ``tf``: :func:`min_peak_input`'s ``gamma_min``."""
    return min_peak_input(lin, z0, z_target, keep, tf, effort_index, intervals)[0]


def min_peak_input(lin: Linearization, z0: np.ndarray, z_target: np.ndarray, keep: np.ndarray, tf: float,
                   effort_index: Efforts, intervals: int = 200) -> tuple[float, np.ndarray | None]:
    """Smallest ``max_e max |u_e| / share_e`` (over the effort inputs ``effort_index``: one index or several, each
    with share 1, or a mapping of each index to its share in (0, 1]) with which the *linear* problem meets its
    kept end conditions in ``tf``: with bounds ``gamma_e = reference * share_e`` they can be met when
    ``gamma_min <= reference`` (:mod:`robust_planner.methods.effort`).

    The input is piecewise linear on ``intervals`` equal intervals (first-order hold, exact
    discretisation by the block exponential of ``[[M, G, 0, d], [0, 0, I, 0], 0, 0]``), so that the
    end state is affine in the knots, ``z(tf)[keep] = A U + b``, and

    .. math:: \\gamma_{min} = \\min_U \\max_{k, e} |U_{k, e}| / s_e \\quad\\text{s.t.}\\quad A U = z_f[keep] - b

    is a linear program (HiGHS). The other inputs are free. Near rest the nonlinear plant is close
    to this one, so a limit well below ``gamma_min`` cannot be met: a fast infeasibility answer and
    a lower bound of the minimum time.

    Returns
    -------
    gamma_min : float
        ``inf`` when the conditions cannot be met at all (0 when none is kept).
    U : ndarray, shape (intervals + 1, n_u), or None
        The input's knots at ``linspace(0, tf, intervals + 1)`` (None with ``gamma_min`` inf or 0). At the
        minimum time of a limit the optimal input is bang-bang: its signs give the switching structure
        :mod:`robust_planner.methods.mintime` starts from.
    """
    from scipy.optimize import linprog

    nu = lin.G.shape[1]
    A, b = _end_map(lin, z0, tf, intervals)
    rows = np.flatnonzero(keep)
    if rows.size == 0:
        return 0.0, None
    Aeq, beq = A[rows], z_target[rows] - b[rows]
    scale = np.maximum(np.abs(Aeq).max(axis=1), 1e-300)
    Aeq, beq = Aeq / scale[:, None], beq / scale
    nU = A.shape[1]
    c = np.zeros(nU + 1)
    c[-1] = 1.0
    shares = effort_index if isinstance(effort_index, Mapping) else dict.fromkeys(np.atleast_1d(effort_index), 1.0)
    idx, share = np.array(list(shares), dtype=int), np.array(list(shares.values()), dtype=float)
    e_cols = np.concatenate([np.arange(e, nU, nu) for e in idx])
    e_share = np.repeat(share, e_cols.size // idx.size)  # |U_ke| <= s * share_e
    ub_rows = np.zeros((2 * e_cols.size, nU + 1))
    ub_rows[np.arange(e_cols.size), e_cols] = 1.0
    ub_rows[e_cols.size + np.arange(e_cols.size), e_cols] = -1.0
    ub_rows[:, -1] = -np.concatenate([e_share, e_share])
    res = linprog(c, A_ub=ub_rows, b_ub=np.zeros(2 * e_cols.size), A_eq=np.hstack([Aeq, np.zeros((rows.size, 1))]),
                  b_eq=beq, bounds=[(None, None)] * nU + [(0, None)], method="highs")
    if res.status != 0:
        return math.inf, None
    return float(res.x[-1]), np.asarray(res.x[:-1], dtype=float).reshape(intervals + 1, nu)


def _end_map(lin: Linearization, z0: np.ndarray, tf: float, intervals: int) -> tuple[np.ndarray, np.ndarray]:
    """``(A, b)`` with ``z(tf) = A U + b`` for the first-order-hold input with knots ``U`` (flattened, shape
    ((intervals + 1) n_u,)) on ``intervals`` equal intervals: the exact discretisation
    ``z_{k+1} = Phi z_k + Gam0 u_k + Gam1 (u_{k+1} - u_k) + delta`` by the block exponential."""
    M, G, d = lin.M, lin.G, lin.d
    N, nu = M.shape[0], G.shape[1]
    h = tf / intervals
    blk = np.zeros((N + 2 * nu + 1, N + 2 * nu + 1))
    blk[:N, :N], blk[:N, N:N + nu], blk[:N, -1] = M, G, d
    blk[N:N + nu, N + nu:N + 2 * nu] = np.eye(nu)
    E = sla.expm(blk * h)
    Phi, Gam0, Gam1, delta = E[:N, :N], E[:N, N:N + nu], E[:N, N + nu:N + 2 * nu] / h, E[:N, -1]
    A = np.zeros((N, (intervals + 1) * nu))
    P = np.eye(N)  # Phi^(intervals - 1 - k), built from the last interval back
    for k in range(intervals - 1, -1, -1):
        A[:, k * nu:(k + 1) * nu] += P @ (Gam0 - Gam1)
        A[:, (k + 1) * nu:(k + 2) * nu] += P @ Gam1
        P = P @ Phi
    b = P @ z0  # Phi^intervals z0
    Q = np.eye(N)
    drift = np.zeros(N)
    for _ in range(intervals):
        drift = drift + Q @ delta
        Q = Q @ Phi
    return A, b + drift
