"""The collocation solver: solve_bvp's method, with the Newton matrix factored as a band.

Solves ``dy/dx = f(y)``, ``y`` of shape ``(n,)``, on ``[a, b]`` with separated boundary conditions

.. math::
    g_a(y(a)) = 0 \\ (n_a \\text{ equations}), \\qquad g_b(y(b)) = 0 \\ (n - n_a \\text{ equations})

by the method of :func:`scipy.integrate.solve_bvp` (Kierzenka & Shampine, ACM TOMS 27(3), 2001): a C1
cubic spline collocated at the interval midpoints (4th-order Lobatto IIIA), a damped Newton method with the
affine-invariant criterion ``|J^-1 r|^2`` (full and fixed-Jacobian steps, at most 4 factorisations and 8
iterations), the rms residual of each interval by 5-point Lobatto quadrature, and 1 or 2 nodes inserted
where it exceeds ``tol``. The residuals, iterates and stopping rules are solve_bvp's, so both give the
same solution to rounding.

What differs is the linear algebra. With the unknowns ordered node by node and the equations as
``[g_a; collocation residual of interval 0, 1, ...; g_b]``, the Newton matrix of ``m`` nodes
(``n m`` unknowns) is banded, with ``kl = n_a + n - 1`` sub- and ``ku = 2 n - 1 - n_a`` superdiagonals.
It is written straight into LAPACK's band storage and factored by ``dgbtrf`` (LU with partial pivoting):
for the 16-state robust flexible joint on 403 nodes, 4.4 ms against SuperLU's 11 ms plus the assembly of a
sparse matrix from coordinates (another 3 ms), and 0.2 ms against 1.2 ms on the 50 nodes of a first solve.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np
from scipy.interpolate import PPoly
from scipy.linalg.lapack import dgbtrf, dgbtrs

from . import abd

__all__ = ["BVPFunctions", "BVPResult", "solve", "newton_blocks"]

MESSAGES = {
    0: "The algorithm converged to the desired accuracy.",
    1: "The maximum number of mesh nodes is exceeded.",
    2: "A singular Jacobian encountered when solving the collocation system.",
    3: "The solver was unable to satisfy boundary conditions tolerance on iteration 10.",
}
"""solve_bvp's messages, by status."""
MAX_ITERATION = 10
"""Mesh passes before giving up on the boundary conditions (solve_bvp's)."""


@dataclass(frozen=True)
class BVPFunctions:
    """The problem's functions.

    Attributes
    ----------
    fun : callable
        ``fun(y) -> f``, ``y`` and ``f`` of shape ``(n, m)`` (autonomous: ``x`` is not an argument).
    jac : callable
        ``jac(y) -> df/dy``, shape ``(n, n, m)``.
    bc : callable
        ``bc(ya, yb) -> residuals``, shape ``(n,)``: the first ``n_a`` depend on ``ya`` only, the others on
        ``yb`` only.
    bc_jac : callable
        ``bc_jac(ya, yb) -> (dbc/dya, dbc/dyb)``, each of shape ``(n, n)``.
    n_a : int
        The number of conditions at ``a``.
    blocks : callable, optional
        ``blocks(y, y_middle, h) -> (d0, d1)``, the Newton matrix's interval blocks of
        :func:`newton_blocks` computed elsewhere (in compiled code); by default from ``jac``.
    """

    fun: Callable[[np.ndarray], np.ndarray]
    jac: Callable[[np.ndarray], np.ndarray]
    bc: Callable[[np.ndarray, np.ndarray], np.ndarray]
    bc_jac: Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]
    n_a: int
    blocks: Callable[[np.ndarray, np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]] | None = None


@dataclass(frozen=True)
class BVPResult:
    """solve_bvp's result fields: ``sol`` (the cubic spline, a PPoly), ``x`` (m,), ``y`` and ``yp`` (n, m),
    ``rms_residuals`` (m - 1,), ``niter``, ``status`` (0 converged, 1 too many nodes, 2 singular Jacobian,
    3 boundary conditions not met), ``message`` and ``success``."""

    sol: PPoly
    x: np.ndarray
    y: np.ndarray
    yp: np.ndarray
    rms_residuals: np.ndarray
    niter: int
    status: int

    @property
    def message(self) -> str:
        return MESSAGES[self.status]

    @property
    def success(self) -> bool:
        return self.status == 0


def solve(fns: BVPFunctions, x: np.ndarray, y: np.ndarray, tol: float, max_nodes: int,
          bc_tol: float) -> BVPResult:
    """Solve the boundary value problem from the guess ``y`` (shape (n, m)) on the mesh ``x`` (shape (m,)).

    ``tol`` bounds the rms relative residual ``|y' - f| / (1 + |f|)`` of every interval, ``bc_tol`` the
    boundary residuals, ``max_nodes`` the mesh. Raises :class:`ValueError` when the conditions are not
    separated as :class:`BVPFunctions` says.
    """
    x, y = np.asarray(x, dtype=float), np.array(y, dtype=float)
    _check_separated(fns, y)
    iteration = 0
    while True:
        h = np.diff(x)
        y, ev, singular = _newton(fns, h, y, tol, bc_tol)
        iteration += 1
        max_bc_res = float(np.max(np.abs(ev.bc_res)))
        f = ev.f
        sol = _spline(y, f, x, h)
        rms = _rms_residuals(fns.fun, sol, h, 1.5 * ev.col_res / h, ev.f_middle)
        if singular:
            return BVPResult(sol, x, y, f, rms, iteration, 2)
        insert_1 = np.flatnonzero((rms > tol) & (rms < 100 * tol))
        insert_2 = np.flatnonzero(rms >= 100 * tol)
        added = insert_1.size + 2 * insert_2.size
        if x.size + added > max_nodes:
            return BVPResult(sol, x, y, f, rms, iteration, 1)
        if added > 0:
            x = _refine(x, insert_1, insert_2)
            y = sol(x)
        elif max_bc_res <= bc_tol:
            return BVPResult(sol, x, y, f, rms, iteration, 0)
        elif iteration >= MAX_ITERATION:
            return BVPResult(sol, x, y, f, rms, iteration, 3)


def _check_separated(fns: BVPFunctions, y: np.ndarray) -> None:
    n = y.shape[0]
    bc_a, bc_b = fns.bc_jac(y[:, 0], y[:, -1])
    if not (0 <= fns.n_a <= n and bc_a.shape == bc_b.shape == (n, n)):
        raise ValueError(f"boundary Jacobians of shape ({n}, {n}) and 0 <= n_a <= {n} expected, got "
                         f"{bc_a.shape}, {bc_b.shape} and n_a = {fns.n_a}")
    if np.any(bc_a[fns.n_a:]) or np.any(bc_b[:fns.n_a]):
        raise ValueError(f"separated boundary conditions expected: the first {fns.n_a} on y(a) only, "
                         "the others on y(b) only")


@dataclass(frozen=True)
class _Evaluation:
    """The collocation system at one iterate: the residual vector in the band's equation order, the
    collocation residuals (n, m - 1), the spline at the midpoints, ``f`` at the nodes (n, m) and midpoints,
    the boundary residuals (n,). The Newton matrix and the mesh pass's residual estimate reuse it."""

    res: np.ndarray
    col_res: np.ndarray
    y_middle: np.ndarray
    f: np.ndarray
    f_middle: np.ndarray
    bc_res: np.ndarray


def _evaluate(fns: BVPFunctions, y: np.ndarray, h: np.ndarray) -> _Evaluation:
    """The collocation system at ``y`` (two evaluations of ``f``: at the nodes and the midpoints)."""
    f = fns.fun(y)
    y_middle = 0.5 * (y[:, 1:] + y[:, :-1]) - 0.125 * h * (f[:, 1:] - f[:, :-1])
    f_middle = fns.fun(y_middle)
    col_res = y[:, 1:] - y[:, :-1] - h / 6 * (f[:, :-1] + f[:, 1:] + 4 * f_middle)
    bc_res = fns.bc(y[:, 0], y[:, -1])
    res = np.concatenate([bc_res[:fns.n_a], col_res.ravel(order="F"), bc_res[fns.n_a:]])
    return _Evaluation(res, col_res, y_middle, f, f_middle, bc_res)


def _newton(fns: BVPFunctions, h: np.ndarray, y: np.ndarray, bvp_tol: float,
            bc_tol: float) -> tuple[np.ndarray, _Evaluation, bool]:
    """solve_bvp's damped Newton iteration on a fixed mesh; returns the iterate, the collocation system there
    and whether the matrix was singular."""
    n, m = y.shape
    tol_r = 2 / 3 * h * 5e-2 * bvp_tol  # the midpoint residual 1.5 orders below the tolerance
    sigma, tau, n_trial, max_njev, max_iter = 0.2, 0.5, 4, 4, 8
    ev = _evaluate(fns, y, h)

    def converged(ev: _Evaluation) -> bool:
        return bool(np.all(np.abs(ev.col_res) < tol_r * (1 + np.abs(ev.f_middle)))
                    and np.all(np.abs(ev.bc_res) < bc_tol))

    if converged(ev):  # a guess that already solves the system (a warm start from the same request): no step
        return y, ev, False
    njev, recompute, lu = 0, True, None
    step, cost = ev.res, 0.0
    for _ in range(max_iter):
        if recompute:
            lu = _factor(fns, y, ev, h)
            njev += 1
            if lu is None:
                return y, ev, True
            step = lu(ev.res)
            cost = float(step @ step)
        assert lu is not None
        y_step = step.reshape((n, m), order="F")
        alpha = 1.0
        for trial in range(n_trial + 1):
            y_new = y - alpha * y_step
            ev = _evaluate(fns, y_new, h)
            step_new = lu(ev.res)
            cost_new = float(step_new @ step_new)
            if cost_new < (1 - 2 * alpha * sigma) * cost:
                break
            if trial < n_trial:
                alpha *= tau
        y = y_new
        if njev == max_njev:
            break
        if converged(ev):
            break
        recompute = alpha != 1.0  # after a full step, continue with the same Jacobian (as BVP_SOLVER)
        if not recompute:
            step, cost = step_new, cost_new
    return y, ev, False


def _factor(fns: BVPFunctions, y: np.ndarray, ev: _Evaluation,
            h: np.ndarray) -> Callable[[np.ndarray], np.ndarray] | None:
    """The LU factors of the Newton matrix at ``y`` (``ev``, the collocation system there) as a solve
    function; None when it is singular. The almost-block-diagonal LU (:mod:`robust_planner.methods.abd`) when
    it can be had, else LAPACK's band LU."""
    n, m = y.shape
    if fns.blocks is not None:
        d0, d1 = fns.blocks(y, ev.y_middle, h)
    else:
        d0, d1 = newton_blocks(fns.jac(y), fns.jac(ev.y_middle), h)
    bc_a, bc_b = fns.bc_jac(y[:, 0], y[:, -1])
    blockwise = abd.factor(fns.n_a, d0, d1, bc_a, bc_b)
    if blockwise is False:
        return None
    if blockwise is not None:
        return blockwise
    kl, ku, ab = _band(n, m, fns.n_a, d0, d1, bc_a, bc_b)
    if not np.all(np.isfinite(ab)):
        return None
    lu, piv, info = dgbtrf(ab, kl, ku, overwrite_ab=True)
    if info != 0:
        return None

    def solve_with(rhs: np.ndarray) -> np.ndarray:
        out, _ = dgbtrs(lu, kl, ku, rhs, piv)
        return np.asarray(out)

    return solve_with


def newton_blocks(jac: np.ndarray, jac_middle: np.ndarray, h: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The derivatives of interval ``i``'s collocation residual
    ``y_{i+1} - y_i - h_i (f_i + 4 f(y_m) + f_{i+1}) / 6``, ``y_m = (y_i + y_{i+1}) / 2 - h_i (f_{i+1} - f_i) / 8``,
    by ``y_i`` and ``y_{i+1}``, each of shape (m - 1, n, n):

    .. math::
        D^0_i = -I - \\frac{h_i}{6} (J_i + 2 J_m) - \\frac{h_i^2}{12} J_m J_i, \\qquad
        D^1_i = I - \\frac{h_i}{6} (J_{i+1} + 2 J_m) + \\frac{h_i^2}{12} J_m J_{i+1}

    from ``df/dy`` at the nodes (``jac``, shape (n, n, m)) and midpoints (``jac_middle``, (n, n, m - 1))."""
    jac = np.moveaxis(jac, 2, 0)  # (m, n, n)
    jac_mid = np.moveaxis(jac_middle, 2, 0)
    hh = h[:, None, None]
    eye = np.identity(jac.shape[1])
    d0 = -eye - hh / 6 * (jac[:-1] + 2 * jac_mid) - hh ** 2 / 12 * (jac_mid @ jac[:-1])
    d1 = eye - hh / 6 * (jac[1:] + 2 * jac_mid) + hh ** 2 / 12 * (jac_mid @ jac[1:])
    return d0, d1


def _band(n: int, m: int, n_a: int, d0: np.ndarray, d1: np.ndarray, bc_a: np.ndarray,
          bc_b: np.ndarray) -> tuple[int, int, np.ndarray]:
    """``(kl, ku, ab)``: the Newton matrix in LAPACK band storage (``A[i, j]`` at ``ab[kl + ku + i - j, j]``).

    Row ``n_a + n i + r`` is component ``r`` of interval ``i``'s residual; its blocks ``d0[i]`` (on node
    ``i``, columns ``n i + c``) and ``d1[i]`` (on node ``i + 1``) lie on the band rows
    ``kl + ku + n_a + r - c`` and ``kl + ku + n_a + r - n - c`` for every interval alike.
    """
    kl, ku = n_a + n - 1, 2 * n - 1 - n_a
    off = kl + ku
    ab = np.zeros((2 * kl + ku + 1, n * m), order="F")
    r, c = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    on_left = ab[:, : n * (m - 1)].reshape((ab.shape[0], n, m - 1), order="F")  # [band, c, i] -> column n i + c
    on_right = ab[:, n:].reshape((ab.shape[0], n, m - 1), order="F")  # -> column n (i + 1) + c
    on_left[off + n_a + r - c, c, :] = np.moveaxis(d0, 0, 2)
    on_right[off + n_a + r - n - c, c, :] = np.moveaxis(d1, 0, 2)
    qa, ca = np.meshgrid(np.arange(n_a), np.arange(n), indexing="ij")
    ab[off + qa - ca, ca] = bc_a[:n_a]
    qb, cb = np.meshgrid(np.arange(n_a, n), np.arange(n), indexing="ij")
    ab[off + qb - cb, n * (m - 1) + cb] = bc_b[n_a:]
    return kl, ku, ab


def _spline(y: np.ndarray, yp: np.ndarray, x: np.ndarray, h: np.ndarray) -> PPoly:
    """The C1 cubic through the nodes' values ``y`` and slopes ``yp`` (shape (n, m)), as a PPoly on axis 1."""
    slope = (y[:, 1:] - y[:, :-1]) / h
    t = (yp[:, :-1] + yp[:, 1:] - 2 * slope) / h
    c = np.empty((4, y.shape[0], x.size - 1))
    c[0] = t / h
    c[1] = (slope - yp[:, :-1]) / h - t
    c[2] = yp[:, :-1]
    c[3] = y[:, :-1]
    return PPoly(np.moveaxis(c, 1, 0), x, extrapolate=True, axis=1)


def _rms_residuals(fun: Callable[[np.ndarray], np.ndarray], sol: PPoly, h: np.ndarray, r_middle: np.ndarray,
                   f_middle: np.ndarray) -> np.ndarray:
    """The rms relative residual of each interval (shape (m - 1,)) by 5-point Lobatto quadrature (zero at the
    nodes by construction; ``r_middle``, shape (n, m - 1), the residual at the midpoints).

    The spline and its slope at the two inner Lobatto points ``x_i + h_i (1 +- sqrt(3/7)) / 2`` of every
    interval come from its pieces' coefficients by Horner's rule (PPoly's ``__call__`` would look every
    point's interval up)."""
    total = 32 / 45 * np.sum((r_middle / (1 + np.abs(f_middle))) ** 2, axis=0)
    c0, c1, c2, c3 = sol.c  # each (m - 1, n): the cubic's coefficients, highest power first
    for theta in (0.5 * (1 + (3 / 7) ** 0.5), 0.5 * (1 - (3 / 7) ** 0.5)):
        d = (theta * h)[:, None]
        y = ((c0 * d + c1) * d + c2) * d + c3
        slope = (3 * c0 * d + 2 * c1) * d + c2
        f = fun(np.ascontiguousarray(y.T))
        total += 49 / 90 * np.sum(((slope.T - f) / (1 + np.abs(f))) ** 2, axis=0)
    return np.asarray((0.5 * total) ** 0.5)


def _refine(x: np.ndarray, insert_1: np.ndarray, insert_2: np.ndarray) -> np.ndarray:
    """The mesh with one node in the middle of the ``insert_1`` intervals, two (thirds) in the ``insert_2`` ones."""
    return np.sort(np.concatenate([x, 0.5 * (x[insert_1] + x[insert_1 + 1]),
                                   (2 * x[insert_2] + x[insert_2 + 1]) / 3,
                                   (x[insert_2] + 2 * x[insert_2 + 1]) / 3]))
