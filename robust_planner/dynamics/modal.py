"""The oscillatory modes of the plant linearised at the goal: natural frequency and damping ratio of each.

About the goal (a rest point, ``u`` holding it) the plant is ``dx/dt = M x + G u``. In torque mode the
modes are those of ``M``; in position mode the actuated joints follow their command, so the modes are
those left when the actuated joints' accelerations are imposed, ``M - G (G_v)^-1 M_v`` (``v``: the rows
of the actuated joints' velocities).

The rigid-body modes come first and are removed, not thresholded: a joint that moves freely (the
actuated joints of a drive train, a cart) gives ``M`` a zero eigenvalue with a Jordan chain of length
two (position and velocity), which floating point returns as ``+-1e-8 i`` or so, indistinguishable from
a very slow mode by its imaginary part alone. The rigid-body subspace, the generalised null space of
``M``, is found with singular values instead (:func:`flexible_eigenvalues`), and the flexible eigenvalues
are those of ``M`` on the rest of the space. An eigenvalue
``lambda = -zeta omega + i omega sqrt(1 - zeta^2)`` with ``Im lambda > 0`` is an oscillatory mode:
natural frequency ``omega = |lambda|`` (rad/s) and damping ratio ``zeta = -Re lambda / |lambda|``.
Overdamped (real) eigenvalues are not modes a shaper could cancel.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from ..errors import PlanInputError
from .linear import linearize
from ..models.base import Model
from .pmp import nominal

__all__ = ["Mode", "modes", "matrix_modes", "mode_samples", "plant_matrix", "flexible_eigenvalues"]

RIGID_RTOL = 1e-12
"""Singular values below this fraction of ``||M||`` span the rigid-body subspace (rounding is ~1e-16)."""

OSCILLATORY_RTOL = 1e-6
"""Eigenvalues with ``Im lambda <= OSCILLATORY_RTOL |lambda|`` are not oscillatory."""

ZETA_ATOL = 1e-9
"""Damping ratios below it are the eigen-solver's rounding, not damping (an undamped model's are ~1e-16)."""


@dataclass(frozen=True)
class Mode:
    """One oscillatory mode of the linearised plant.

    Attributes
    ----------
    omega : float
        Natural (undamped) frequency ``|lambda|`` (rad/s).
    zeta : float
        Damping ratio ``-Re lambda / |lambda|``, in ``[0, 1)``.
    """

    omega: float
    zeta: float

    @property
    def damped(self) -> float:
        """(rad/s) Damped frequency ``omega sqrt(1 - zeta^2)``: the ringing's."""
        return self.omega * math.sqrt(1.0 - self.zeta**2)

    def text(self) -> str:
        """``10.3280 rad/s`` or ``10.3280 rad/s, zeta 0.031``."""
        return f"{self.omega:.4f} rad/s" + (f", zeta {self.zeta:.3g}" if self.zeta > 0 else "")


def plant_matrix(model: Model, goal: Sequence[float] | np.ndarray, parameters: dict[str, float], mode: str) -> np.ndarray:
    """``M`` of the plant linearised at ``goal`` in ``mode`` (torque, or position: actuated joints imposed).

    Returns
    -------
    M : ndarray, shape (n, n)
    """
    system = nominal(model)
    p = np.array([parameters[n] for n in model.param_names])
    lin = linearize(system, np.asarray(goal, dtype=float), p)
    M = lin.M
    if mode == "position":
        v = [model.state_index(j.velocity) for j in model.actuated_joints]
        G = lin.G[:, [model.effort_index]] if len(v) == 1 else lin.G
        try:
            M = M - G @ np.linalg.solve(G[v], M[v])
        except np.linalg.LinAlgError:
            raise PlanInputError(f"{model.name} in position mode: the input does not drive the actuated joints' "
                                 "velocities at the goal (singular), so they cannot be imposed") from None
    return M


def flexible_eigenvalues(M: np.ndarray) -> np.ndarray:
    """Eigenvalues of ``M`` without its rigid-body (zero) eigenvalues (see the module doc), shape (r,).

    The rigid-body subspace ``R`` is the generalised null space of ``M``, grown one Jordan level at a time:
    ``R_1 = null(M)``, ``R_{k+1} = null((I - R_k R_k^T) M)`` (the vectors that ``M`` maps into ``R_k``), each
    rank decided on the singular values of a matrix of ``M``'s own scale (never of ``M^2``, whose square
    would swamp a slow mode beside a stiff one). ``R`` is invariant, so in an orthonormal basis
    ``[R, Q]`` ``M`` is block triangular and the other eigenvalues are those of ``Q^T M Q``.
    """
    M = np.asarray(M, dtype=float)
    if not np.isfinite(M).all():
        raise PlanInputError("the linearised plant has non-finite entries: check the model at the goal")
    n = M.shape[0]
    scale = float(np.linalg.norm(M, 2)) if n else 0.0
    if scale == 0.0:
        return np.zeros(0, dtype=complex)
    R = np.zeros((n, 0))
    while R.shape[1] < n:
        _, s, Vt = np.linalg.svd((np.eye(n) - R @ R.T) @ M)
        null = Vt[s <= RIGID_RTOL * scale].T
        grown = np.linalg.svd(np.hstack([R, null]), full_matrices=False)
        basis = grown[0][:, grown[1] > 0.5]  # R and null overlap in R itself: keep independent directions
        if basis.shape[1] <= R.shape[1]:
            break
        R = basis
    Q = np.linalg.svd(R, full_matrices=True)[0][:, R.shape[1]:] if R.shape[1] else np.eye(n)
    return np.linalg.eigvals(Q.T @ M @ Q)


def _ratio(z: complex) -> float:
    """Damping ratio ``-Re z / |z|`` of an eigenvalue, rounding noise (below ZETA_ATOL) counted as none."""
    zeta = -z.real / abs(z)
    return 0.0 if zeta < ZETA_ATOL else float(min(zeta, 1.0 - 1e-12))


def matrix_modes(M: np.ndarray) -> list[Mode]:
    """The oscillatory modes of ``dx/dt = M x``, rigid bodies removed, slowest first (none: an empty list)."""
    lam = flexible_eigenvalues(M)
    return sorted((Mode(float(abs(z)), _ratio(z)) for z in lam if z.imag > OSCILLATORY_RTOL * abs(z)),
                  key=lambda m: m.omega)


def modes(model: Model, goal: Sequence[float] | np.ndarray, parameters: dict[str, float], mode: str) -> list[Mode]:
    """The oscillatory modes of the plant linearised at ``goal`` in ``mode``, slowest first.

    Raises
    ------
    PlanInputError
        When the linearisation has no oscillatory mode.
    """
    found = matrix_modes(plant_matrix(model, goal, parameters, mode))
    if not found:
        raise PlanInputError(f"the linearised {model.name} has no oscillatory mode in {mode} mode")
    return found


def mode_samples(model: Model, goal: Sequence[float] | np.ndarray, parameters: dict[str, float], mode: str,
                 span: tuple[str, float, float], count: int = 60) -> list[list[Mode]]:
    """Each mode's frequency and damping over a parameter's range, ``span = (name, low, high)`` (``count`` values).

    Modes are matched by their order (slowest first). Returns one list per mode of the nominal plant,
    each of ``count`` :class:`Mode` (the values where that mode exists).
    """
    param, lo, hi = span
    nominal = modes(model, goal, parameters, mode)
    out: list[list[Mode]] = [[] for _ in nominal]
    for v in np.linspace(lo, hi, count):
        try:
            here = modes(model, goal, {**parameters, param: float(v)}, mode)
        except PlanInputError:
            continue
        for i, m in enumerate(here[: len(nominal)]):
            out[i].append(m)
    return out
