"""End conditions: which of ``z(tf) = z_f`` are independent and reachable.

Imposing ``x(tf) = goal`` and ``S(tf) = 0`` blindly can make the boundary
value problem ill posed. Some conditions follow from the others (for the
flexible joint with uncertain ``k``, the spring is an internal force, so the
sensitivities of momentum ``J1 S_w1 + J2 S_w2`` and of the centre of mass
``J1 S_q1 + J2 S_q2`` stay zero whatever the input); others can never be met
(with uncertain ``J2`` the centre-of-mass sensitivity is tied to the distance
travelled). In both cases the matching costate direction is undetermined and
the collocation Jacobian is singular.

The test uses the *sensitivity map* ``delta u -> delta z(tf)`` of the
linearised augmented system, whose range is that of the controllability
Gramian ``W`` (:func:`robust_planner.dynamics.linear.gramian`) of the
linearisation at the goal, where the conditions are imposed. (Where the
inertia depends on the configuration, ``M(q)``, a conserved momentum's
combination ``M(q_f) S_v + B S_w`` is the goal's: the two-link elastic arm
in a horizontal plane keeps its base's angular momentum ``d/dt (p_1 + B_1 w_1)
= tau_1`` whatever the stiffness. A Gramian summed with the start's, ``M(q_0)``,
would see every condition as independent and leave the Jacobian singular.)
Conditions are visited in
priority order (states first, then sensitivities): a condition is kept when
its row of an orthonormal basis of ``range(W)`` adds to the rank of the
rows already kept. A dropped condition ``i`` satisfies, for some kept
set ``K``, ``c^T delta z(tf) = 0`` for every input with ``c = e_i - sum_K a_j e_j``:
``c^T z(tf)`` is fixed by the free motion. It is

* **redundant** when the free motion already gives ``c^T (z(tf) - z_f) = 0``:
  it holds automatically once the kept conditions hold;
* **unreachable** otherwise: no input can meet it; the plan meets the rest.

Each dropped condition is replaced by the transversality condition
``lambda_i(tf) = 0`` (free end value), which keeps the problem square.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

__all__ = ["DroppedCondition", "ConditionReport", "analyse_conditions", "confirm_conditions"]


@dataclass(frozen=True)
class DroppedCondition:
    """An end condition ``z_i(tf) = target_i`` that is not imposed.

    Attributes
    ----------
    index : int
        Index ``i`` in the augmented state.
    name : str
        Readable name of ``z_i``, e.g. ``d(q2)/d(k)``.
    kind : str
        ``"redundant"`` or ``"unreachable"``.
    combination : dict of str to float
        The fixed combination ``c^T z`` (coefficient of ``z_i`` is 1).
    fixed_value : float
        ``c^T (z(tf) - z_f)`` predicted by the free motion (0 if redundant).
    reason : str
        One sentence for the user.
    """

    index: int
    name: str
    kind: str
    combination: dict[str, float]
    fixed_value: float
    reason: str


@dataclass(frozen=True)
class ConditionReport:
    """Outcome of :func:`analyse_conditions`.

    Attributes
    ----------
    keep : ndarray of bool, shape (N,)
        ``True`` where ``z_i(tf) = target_i`` is imposed.
    dropped : list of DroppedCondition
    singular_values : ndarray
        Singular values of the normalised sensitivity map (for diagnostics).
    """

    keep: np.ndarray
    dropped: list[DroppedCondition] = field(default_factory=list)
    singular_values: np.ndarray = field(default_factory=lambda: np.zeros(0))

    @property
    def redundant(self) -> list[DroppedCondition]:
        return [d for d in self.dropped if d.kind == "redundant"]

    @property
    def unreachable(self) -> list[DroppedCondition]:
        return [d for d in self.dropped if d.kind == "unreachable"]

    def summary(self) -> str:
        if not self.dropped:
            return "all end conditions imposed"
        parts = [f"{d.name}(tf) {d.kind}" + (f" (ends at {d.fixed_value:+.3g})" if d.kind == "unreachable" else "")
                 for d in self.dropped]
        return "dropped end conditions: " + "; ".join(parts)


def _format_combination(comb: dict[str, float]) -> str:
    terms = []
    for name, c in comb.items():
        # np.isclose's default test (|c -+ 1| <= 1e-8 + 1e-5), on floats: a plan formats hundreds of these
        coef = "" if abs(c - 1.0) <= 1.001e-5 else ("-" if abs(c + 1.0) <= 1.001e-5 else f"{c:.6g}*")
        terms.append(f"{coef}{name}")
    return " + ".join(terms).replace("+ -", "- ")


def analyse_conditions(
    gramians: Sequence[np.ndarray],
    z_free_end: np.ndarray,
    z_target: np.ndarray,
    names: Sequence[str],
    rank_tol: float = 1e-9,
    value_tol: float = 1e-9,
) -> ConditionReport:
    """Decide which end conditions to impose.

    Parameters
    ----------
    gramians : sequence of ndarray, shape (N, N)
        Controllability Gramians (summed after normalisation): the linearisation at the goal's.
    z_free_end : ndarray, shape (N,)
        ``z(tf)`` of the free motion (zero input) from the start state.
    z_target : ndarray, shape (N,)
        Required end values (goal, then zero sensitivities).
    names : sequence of str, length N
    rank_tol : float
        Relative threshold on the eigenvalues of the normalised Gramian.
    value_tol : float
        Absolute threshold on ``c^T (z_free(tf) - z_f)`` for "redundant".
    """
    N = len(names)
    R, dscale, evals = _range_factor(gramians, N, rank_tol)
    keep = np.zeros(N, dtype=bool)
    basis = np.zeros((0, R.shape[1]))
    dropped: list[DroppedCondition] = []
    for i in range(N):
        row = R[i]
        a = np.linalg.lstsq(basis.T, row, rcond=None)[0] if basis.shape[0] else np.zeros(0)
        if np.linalg.norm(row - basis.T @ a) > 1e-6:
            keep[i] = True
            basis = np.vstack([basis, row])
            continue
        # scaled rows: Rn_i = sum_j a_j Rn_j  ->  original rows: R_i = sum_j (d_i/d_j) a_j R_j
        kept_idx = np.flatnonzero(keep)
        a = a * dscale[i] / dscale[kept_idx] if kept_idx.size else a
        c = np.zeros(N)
        c[i] = 1.0
        c[kept_idx] -= a
        c[np.abs(c) < 1e-10] = 0.0
        dropped.append(_dropped(i, c, names, float(c @ (z_free_end - z_target)), (z_target[i], value_tol)))
    return ConditionReport(keep=keep, dropped=dropped, singular_values=evals)


def _range_factor(gramians: Sequence[np.ndarray], N: int, rank_tol: float
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(R, d, evals)``: rows of a square-root factor ``R`` (N, r) of the normalised sum of the Gramians on its
    range (``Wn ~ R R^T``: row i has norm 1 where ``z_i`` is reachable and ~0 where not), the diagonal scaling
    ``d`` that normalised it (the rank test does not depend on units) and its eigenvalues, largest first."""
    W = np.zeros((N, N))
    for g in gramians:
        scale = np.linalg.norm(g, 2)
        if scale > 0:
            W += g / scale
    dscale = np.sqrt(np.clip(np.diag(W), 0, None))
    dscale[dscale == 0] = 1.0
    Wn = W / np.outer(dscale, dscale)
    evals, evecs = np.linalg.eigh(Wn)
    order = np.argsort(evals)[::-1]
    evals, evecs = evals[order], evecs[:, order]
    top = max(evals[0], 0.0) if N else 0.0
    r = int(np.sum(evals > rank_tol * top)) if top > 0 else 0
    R = evecs[:, :r] * np.sqrt(np.clip(evals[:r], 0, None))
    return R, dscale, evals


def _dropped(i: int, c: np.ndarray, names: Sequence[str], value: float,
             target_tol: tuple[float, float]) -> DroppedCondition:
    """Condition ``i``, not imposed: redundant when the combination ``c`` (the input cannot change it) of the
    free motion's end already meets its target (``value`` within ``value_tol``), else unreachable."""
    target, value_tol = target_tol
    comb = {names[int(j)]: float(c[j]) for j in np.flatnonzero(c)}
    expr = _format_combination(comb)
    if abs(value) <= value_tol * max(1.0, np.abs(c).sum()):
        kind = "redundant"
        reason = (
            f"{names[i]}(tf) = {target:g} follows from the other conditions: "
            f"the input cannot change {expr}, which the free motion already brings to its target"
        )
    else:
        kind = "unreachable"
        reason = (
            f"{names[i]}(tf) = {target:g} cannot be met by any input: "
            f"{expr} is fixed by the motion and misses its target by {value:.6g}"
        )
    return DroppedCondition(i, names[i], kind, comb, value if kind == "unreachable" else 0.0, reason)


def confirm_conditions(report: ConditionReport, z_end: np.ndarray, z_target: np.ndarray,
                       tol: float = 1e-6, z_scale: np.ndarray | None = None,
                       rel_tol: float = 1e-3) -> ConditionReport:
    """Re-classify the dropped conditions with the values the solved plan reached.

    The prediction of :func:`analyse_conditions` is exact for the linearised
    plant; on the nonlinear plant a dropped condition is reported redundant
    when the plan meets it anyway: to ``tol``, or to ``rel_tol`` times
    ``z_scale[i]``, the largest ``|z_i(t)|`` during the move (shape (N,)), since
    a sensitivity that swings to 0.1 and ends at 1e-5 is met for every
    practical purpose. Only a condition missed beyond that is unreachable,
    with the value it reached.
    """
    out = []
    for d in report.dropped:
        miss = float(z_end[d.index] - z_target[d.index])
        expr = _format_combination(d.combination)
        limit = max(tol, rel_tol * float(z_scale[d.index])) if z_scale is not None else tol
        if abs(miss) <= limit:
            kind = "redundant"
            reason = (f"{d.name}(tf) = {z_target[d.index]:g} is implied by the other conditions "
                      f"({expr} cannot be changed by the input); the plan meets it to {abs(miss):.1e}")
        else:
            kind = "unreachable"
            reason = (f"{d.name}(tf) = {z_target[d.index]:g} is out of reach of the input "
                      f"({expr} is fixed by the motion); the plan ends at {miss:+.6g}")
        out.append(DroppedCondition(d.index, d.name, kind, d.combination, miss, reason))
    return ConditionReport(report.keep, out, report.singular_values)
