"""Augmentation of the plant for robustness (paper eqs. 12-15, derived symbolically, and extensions).

A robust plan is asked for with a tuple of *terms*, each a string:

* ``"p"``: first-order sensitivity ``S = dx/dp`` (the paper's method), with

  .. math::  \\dot S = f_x S + f_p, \\qquad S(0) = 0,\\ S(t_f) = 0

  (the printed eq. 11 differentiates the wrong quantity; this is the correct
  variational equation);
* ``"p^2"``: second-order sensitivity ``S2 = d^2x/dp^2`` (implies ``"p"``).
  Differentiating ``dS/dt = G(x, S, p) = f_x S + f_p`` once more along the
  solution (``dx/dp = S``, ``dS/dp = S2``),

  .. math::  \\dot S_2 = G_x S + f_x S_2 + G_p, \\qquad S_2(0) = 0,\\ S_2(t_f) = 0;

* ``"p=lo:hi"``: the worst case over ``p`` in ``[lo, hi]`` (plant values): a minimax plan
  (:mod:`robust_planner.methods.minimax`, a direct method, not an augmentation), which minimises the
  largest residual energy over the range; two such terms make a box, and ``"exact"`` adds
  "the nominal plant ends exactly at the goal". These terms cannot be mixed with the others;
* ``"p@v"``: a copy of the plant whose parameter ``p`` is ``v`` (the others
  as planned), driven by the same input: ``x_c' = f(x_c, u, p=v)``,
  ``x_c(0) = x_0``, ``x_c(t_f) = x_f`` (multi-model robustness). Conditions
  the input cannot change (e.g. the copy's centre of mass, identical to the
  nominal one's) are found redundant by :mod:`robust_planner.dynamics.boundary`.

The augmented state is ``z = [x; blocks...]``: the first-order blocks in the
order asked (implied ones included), then the second-order blocks, then the
copies, ``n`` states each.
"""
from __future__ import annotations

import re
from dataclasses import dataclass
from functools import cached_property
from typing import Any, Sequence

import numpy as np
import sympy as sp

from ..errors import ModelError
from ..models.base import Model

__all__ = ["Term", "Block", "AugmentedSystem", "augment", "parse_terms", "worst_case_terms", "EXACT"]

_TERM = re.compile(r"^\s*([A-Za-z_][A-Za-z0-9_]*)\s*(?:(\^\s*2)|@\s*([^\s]+)|=\s*([^\s:]+)\s*:\s*([^\s:]+))?\s*$")
EXACT = "exact"
"""The term that makes a worst-case plan exact at the nominal plant."""


@dataclass(frozen=True)
class Term:
    """One robustness term: ``kind`` in ``first``, ``second``, ``copy``, ``range``, ``exact``.

    ``value`` is a copy's value or a range's low end, ``hi`` a range's high end.
    """

    kind: str
    param: str
    value: float | None = None
    hi: float | None = None

    @property
    def label(self) -> str:
        if self.kind == "copy":
            return f"{self.param}@{self.value:g}"
        if self.kind == "range":
            return f"{self.param}={self.value:g}:{self.hi:g}"
        if self.kind == "exact":
            return EXACT
        return self.param if self.kind == "first" else f"{self.param}^2"


MAX_AUGMENTED_STATES = 40
"""Largest augmented state (states x (1 + terms)); the canonical system has twice as many equations."""


def parse_terms(model: Model, robust: Sequence[str]) -> tuple[Term, ...]:
    """Robustness terms of ``robust`` in augmentation order; :class:`ModelError` for a bad one."""
    firsts: list[Term] = []
    seconds: list[Term] = []
    copies: list[Term] = []
    ranges: list[Term] = []
    seen: set[str] = set()
    for raw in robust:
        m = _TERM.match(str(raw))
        if not m:
            raise ModelError("robust term must be NAME, NAME^2, NAME@VALUE, NAME=LO:HI or exact (e.g. k, k^2, "
                             f"k@0.7, k=0.7:1.3), got {raw!r}")
        name = m.group(1)
        if name == EXACT and m.lastindex == 1 and EXACT not in model.param_names:
            if EXACT in seen:
                raise ModelError(f"robust terms repeat {EXACT!r}: {list(robust)}")
            seen.add(EXACT)
            continue
        model.param(name)
        if m.group(4) is not None:
            ranges.append(_range_term(model, str(raw), name, m.group(4), m.group(5)))
            if any(r.param == name for r in ranges[:-1]):
                raise ModelError(f"robust terms give {name} two ranges: {list(robust)}")
            continue
        if m.group(3) is not None:
            try:
                value = float(m.group(3))
            except ValueError:
                raise ModelError(f"robust term {raw!r}: {m.group(3)!r} is not a number") from None
            model.check_parameter(name, value, f"robust term {raw!r}: the copy's {name}")
            term = Term("copy", name, value)
        else:
            term = Term("second" if m.group(2) else "first", name)
        if term.label in seen:
            raise ModelError(f"robust terms repeat {term.label!r}: {list(robust)}")
        seen.add(term.label)
        {"first": firsts, "second": seconds, "copy": copies}[term.kind].append(term)
    if ranges or EXACT in seen:
        return _worst_case_terms(robust, ranges, EXACT in seen, bool(firsts or seconds or copies))
    for s in seconds:  # a second-order term needs the first-order one
        if s.param not in [f.param for f in firsts]:
            firsts.append(Term("first", s.param))
    terms = tuple(firsts + seconds + copies)
    size = model.n * (1 + len(terms))
    if size > MAX_AUGMENTED_STATES:
        raise ModelError(f"{len(terms)} robustness terms on {model.n} states make {size} augmented states, more "
                         f"than {MAX_AUGMENTED_STATES} (MAX_AUGMENTED_STATES): the solve would not end in useful "
                         "time or memory; use fewer terms")
    return terms


def _range_term(model: Model, raw: str, name: str, lo_text: str, hi_text: str) -> Term:
    try:
        lo, hi = float(lo_text), float(hi_text)
    except ValueError:
        raise ModelError(f"robust term {raw!r}: the range must be LO:HI numbers") from None
    for v in (lo, hi):
        model.check_parameter(name, v, f"robust term {raw!r}: the range's {name}")
    if not lo < hi:
        raise ModelError(f"robust term {raw!r}: the range needs LO < HI, got {lo:g}:{hi:g}")
    return Term("range", name, lo, hi)


def _worst_case_terms(robust: Sequence[str], ranges: list[Term], exact: bool, others: bool) -> tuple[Term, ...]:
    """The terms of a worst-case (minimax) plan: one or two ranges, then ``exact`` if asked."""
    if others:
        raise ModelError(f"worst-case terms (NAME=LO:HI, exact) cannot be combined with sensitivity or copy "
                         f"terms: {list(robust)}")
    if not ranges:
        raise ModelError(f"{EXACT!r} needs a range term NAME=LO:HI (e.g. k=0.7:1.3,exact), got {list(robust)}")
    if len(ranges) > 2:
        raise ModelError(f"worst-case plans take one or two ranges (a box), got {len(ranges)}: {list(robust)}")
    return tuple(ranges) + ((Term("exact", ""),) if exact else ())


def worst_case_terms(terms: Sequence[Term]) -> bool:
    """True when ``terms`` (from :func:`parse_terms`) ask for a worst-case (minimax) plan."""
    return any(t.kind in ("range", "exact") for t in terms)


@dataclass(frozen=True)
class Block:
    """``n`` consecutive augmented states ``z[start:start + n]`` belonging to one term."""

    term: Term
    start: int


@dataclass(frozen=True)
class AugmentedSystem:
    """The plant augmented for robustness.

    Attributes
    ----------
    model : Model
    robust : tuple of str
        The terms as asked.
    terms : tuple of Term
        In augmentation order (implied first-order terms included).
    blocks : tuple of Block
    z : tuple of sympy.Symbol, length N = n (1 + len(terms))
        ``x`` then the blocks; ``d x_i / d p`` is ``S_<x_i>_<p>``, ``d^2 x_i / d p^2``
        is ``S2_<x_i>_<p>``, a copy's state ``C<j>_<x_i>``.
    z_names : tuple of str, length N
        ``q1`` ..., ``d(q1)/d(k)``, ``d2(q1)/d(k)2``, ``q1[k=0.7]``.
    F : sympy.Matrix, shape (N, 1)
        Augmented right-hand side in ``z``, the model inputs and parameters (derived when first
        asked for: the layout above is all a plan needs once its compiled system is cached).
    """

    model: Model
    robust: tuple[str, ...]
    terms: tuple[Term, ...]
    blocks: tuple[Block, ...]
    z: tuple[sp.Symbol, ...]
    z_names: tuple[str, ...]

    @property
    def N(self) -> int:
        return len(self.z)

    @cached_property
    def F(self) -> sp.Matrix:
        """The augmented dynamics ``dz/dt`` (sympy, shape (N, 1)): differentiated in symengine, then brought back
        with the model's own symbols (sympy's Jacobians took 0.2-0.4 s of a crane's first plan)."""
        import symengine as se

        model = self.model
        if not self.blocks:  # the model alone: no Jacobian (0.4 s of sympy for an arm on the request path)
            return sp.Matrix(model.f)
        n = model.n
        xs = [se.Symbol(s.name) for s in model.states]
        f = [se.sympify(e) for e in model.f]
        A = [[e.diff(x) for x in xs] for e in f]

        def times(M: list[list[Any]], v: list[Any]) -> list[Any]:  # M v, skipping zeros
            return [sum((M[i][j] * v[j] for j in range(len(v)) if M[i][j] != 0), se.Integer(0))
                    for i in range(len(M))]

        rows: list[Any] = list(f)
        S_of: dict[str, list[Any]] = {}
        for b in self.blocks:
            term, zb = b.term, [se.Symbol(s.name) for s in self.z[b.start:b.start + n]]
            p = se.Symbol(model.param(term.param).name)
            if term.kind == "first":
                S_of[term.param] = zb
                rows += [a + e.diff(p) for a, e in zip(times(A, zb), f)]
            elif term.kind == "second":
                S = S_of[term.param]
                G = [a + e.diff(p) for a, e in zip(times(A, S), f)]
                G_x = [[g.diff(x) for x in xs] for g in G]
                rows += [a + c + g.diff(p) for a, c, g in zip(times(G_x, S), times(A, zb), G)]
            else:
                copy = {**{x: z for x, z in zip(xs, zb)}, p: se.RealDouble(term.value)}
                rows += [e.xreplace(copy) if hasattr(e, "xreplace") else e.subs(copy) for e in f]
        own = {sp.Symbol(s.name): s for s in (*self.z, *model.inputs, *model.params)}
        return sp.Matrix([sp.sympify(r).xreplace(own) for r in rows])

    def initial(self, x0: np.ndarray) -> np.ndarray:
        """``z(0)``: ``x0``, zero sensitivities, copies at ``x0``; shape (N,)."""
        return self._fill(np.asarray(x0, dtype=float))

    def target(self, xf: np.ndarray) -> np.ndarray:
        """``z(tf)`` asked for: ``xf``, zero sensitivities, copies at ``xf``; shape (N,)."""
        return self._fill(np.asarray(xf, dtype=float))

    def _fill(self, x: np.ndarray) -> np.ndarray:
        n = self.model.n
        z = np.zeros(self.N)
        z[:n] = x
        for b in self.blocks:
            if b.term.kind == "copy":
                z[b.start:b.start + n] = x
        return z

    def first_order(self) -> list[Block]:
        return [b for b in self.blocks if b.term.kind == "first"]


def augment(model: Model, robust: Sequence[str]) -> AugmentedSystem:
    """Augment ``model`` for the robustness terms ``robust`` (see the module doc).

    Raises
    ------
    ModelError
        For an unknown parameter, a malformed or repeated term.
    """
    robust = tuple(robust)
    terms = parse_terms(model, robust)
    if worst_case_terms(terms):
        raise ModelError(f"worst-case terms {list(robust)} are planned by the minimax method, not by augmentation")
    n = model.n
    z = list(model.states)
    names = list(model.state_names)
    blocks = []
    copies = 0
    for term in terms:
        blocks.append(Block(term, len(z)))
        if term.kind == "first":
            z.extend(sp.Symbol(f"S_{s}_{term.param}", real=True) for s in model.state_names)
            names.extend(f"d({s})/d({term.param})" for s in model.state_names)
        elif term.kind == "second":
            z.extend(sp.Symbol(f"S2_{s}_{term.param}", real=True) for s in model.state_names)
            names.extend(f"d2({s})/d({term.param})2" for s in model.state_names)
        else:
            copies += 1
            z.extend(sp.Symbol(f"C{copies}_{s}", real=True) for s in model.state_names)
            names.extend(f"{s}[{term.param}={term.value:g}]" for s in model.state_names)
    assert len(z) == n * (1 + len(terms))
    return AugmentedSystem(model, robust, terms, tuple(blocks), tuple(z), tuple(names))
