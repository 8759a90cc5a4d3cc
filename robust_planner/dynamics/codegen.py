"""Turn sympy expressions into vectorised numpy functions.

``sympy.lambdify`` returns nested lists for matrices and mixes scalars with
arrays when an entry is constant. The planner needs dense arrays of a fixed
shape, evaluated on a whole mesh at once, so this module writes the function
source itself: common subexpressions are eliminated once (by symengine), then
each non-zero entry is assigned into a pre-allocated array.
"""
from __future__ import annotations

import functools
import itertools
from typing import Any, Callable, Sequence

import numpy as np
import symengine as se
import sympy as sp
from sympy.printing.numpy import NumPyPrinter

from ..util import timing

__all__ = ["vectorize"]

_counter = itertools.count()


def vectorize(
    groups: Sequence[Sequence[sp.Symbol]],
    expr: sp.Matrix,
    name: str = "generated",
    matrix: bool = False,
    defs: Sequence[tuple[sp.Symbol, sp.Expr]] = (),
) -> Callable[..., np.ndarray]:
    """Compile ``expr`` into ``fun(*arrays) -> ndarray``.

    Parameters
    ----------
    groups : sequence of sequences of sympy.Symbol
        One group per positional argument. Argument ``g`` is indexed as
        ``g[i]`` for the ``i``-th symbol of its group, so an argument of shape
        ``(len(group), M)`` is evaluated at ``M`` points at once, and one of
        shape ``(len(group),)`` at a single point.
    expr : sympy.Matrix or symengine.DenseMatrix, shape (r, c)
        Entries may use any symbol of any group (symengine's symbols by name).
    name : str
        Name given to the generated function (shown in tracebacks).
    matrix : bool
        Keep the column axis even when ``c == 1`` (for Jacobians).
    defs : sequence of (sympy.Symbol, sympy.Expr or symengine expression)
        Intermediate quantities computed first, in order, from the arguments (and earlier ones): ``expr``
        may use their symbols (e.g. the optimal input ``u*(y)`` inside the dynamics), so they are
        neither substituted nor differentiated symbolically.

    Returns
    -------
    fun : callable
        ``fun(*args)`` returns an array of shape ``(r,) + M`` when ``c == 1``
        and not ``matrix``, else ``(r, c) + M``, where ``M = args[0].shape[1:]``.
    """
    rows, cols, entries = _entries(expr)
    printer = NumPyPrinter({"fully_qualified_modules": True, "inline": True})
    argnames = [f"_a{g}" for g in range(len(groups))]
    lines = [f"def {name}({', '.join(argnames)}):"]
    lines.append(f"    _shape = numpy.shape({argnames[0]})[1:]")
    for g, group in enumerate(groups):
        for i, sym in enumerate(group):
            lines.append(f"    {printer.doprint(sym)} = {argnames[g]}[{i}]")
    if defs:
        def_reps, def_reduced = _cse([se.sympify(e) for _, e in defs], "_d")
        for sym, sub in def_reps:
            lines.append(f"    {sym} = {sub}")
        for (sym, _), red in zip(defs, def_reduced):
            lines.append(f"    {printer.doprint(sp.sympify(sym))} = {red}")
    replacements, reduced = _cse([e for _, _, e in entries], "_c")
    for sym, sub in replacements:
        lines.append(f"    {sym} = {sub}")
    flat = cols == 1 and not matrix
    shape = f"({rows},)" if flat else f"({rows}, {cols})"
    lines.append(f"    _out = numpy.zeros({shape} + _shape)")
    for (i, j, _), red in zip(entries, reduced):
        index = f"{i}" if flat else f"{i}, {j}"
        lines.append(f"    _out[{index}] = {red}")
    lines.append("    return _out")
    return compile_source("\n".join(lines), name, (rows, cols))


def _entries(expr: Any) -> tuple[int, int, list[tuple[int, int, Any]]]:
    """``(rows, cols, [(i, j, entry)])`` of a sympy or symengine matrix, its non-zero entries in symengine."""
    if not isinstance(expr, se.DenseMatrix):
        expr = se.DenseMatrix(sp.Matrix(expr).tolist())
    rows, cols = expr.shape
    entries = [(i, j, expr[i, j]) for i in range(rows) for j in range(cols)]
    return rows, cols, [(i, j, e) for i, j, e in entries if e != 0]


def _cse(exprs: list[Any], prefix: str) -> tuple[list[tuple[str, str]], list[str]]:
    """Common subexpressions of ``exprs`` (symengine's ``cse``, in C++: seconds of sympy's for a crane's
    Jacobian), each named ``{prefix}{k}`` (names no model symbol has: they start with ``_``), printed as numpy
    source: ``([(name, source)], [source of each reduced expression])``."""
    replacements, reduced = se.cse(exprs) if exprs else ([], [])
    printer = _Printer({str(sym): f"{prefix}{k}" for k, (sym, _) in enumerate(replacements)})
    return ([(printer.names[str(sym)], printer(sub)) for sym, sub in replacements],
            [printer(e) for e in reduced])


_FUNCTIONS = {"sin": "sin", "cos": "cos", "tan": "tan", "log": "log", "sinh": "sinh", "cosh": "cosh",
              "tanh": "tanh", "asin": "arcsin", "acos": "arccos", "atan": "arctan", "atan2": "arctan2",
              "Abs": "abs", "sign": "sign", "asinh": "arcsinh", "acosh": "arccosh", "atanh": "arctanh"}
"""symengine functions and their numpy names."""


class _Printer:
    """numpy source of a symengine expression, as sympy's ``NumPyPrinter`` writes it (``numpy.sin``,
    ``numpy.sqrt`` for the powers 1/2, rationals as quotients of floats), every compound in parentheses; the
    symbols of ``names`` renamed; a node it does not know goes through sympy's printer."""

    def __init__(self, names: dict[str, str]) -> None:
        self.names = names
        self._sympy = _RenamingPrinter(names)

    def __call__(self, e: Any) -> str:
        if isinstance(e, se.Symbol):
            return self.names.get(str(e), str(e))
        if isinstance(e, se.Integer):
            return f"({int(e)})" if int(e) < 0 else str(int(e))
        if isinstance(e, se.Rational):
            return f"({e.p}/{e.q})"
        if isinstance(e, se.RealDouble):
            return f"({float(e)!r})" if float(e) < 0 else repr(float(e))
        if isinstance(e, se.Add):
            return "(" + " + ".join(self(a) for a in e.args) + ")"
        if isinstance(e, se.Mul):
            return self._mul(e.args)
        if isinstance(e, se.Pow):
            return self._pow(*e.args)
        name = type(e).__name__
        if name in _FUNCTIONS and isinstance(e, se.Function):
            return f"numpy.{_FUNCTIONS[name]}({', '.join(self(a) for a in e.args)})"
        if name == "Pi":
            return "numpy.pi"
        if name == "Exp1":
            return "numpy.e"
        return f"({self._sympy.doprint(sp.sympify(e))})"

    def _mul(self, args: Sequence[Any]) -> str:
        coeff, num, den = None, [], []
        for a in args:
            if isinstance(a, se.Number) and coeff is None:
                coeff = a
            elif isinstance(a, se.Pow) and isinstance(a.args[1], se.Number) and a.args[1] < 0:
                den.append(a.args[0] if a.args[1] == -1 else se.Pow(a.args[0], -a.args[1]))
            else:
                num.append(a)
        text = "*".join(self(a) for a in num) or "1"
        if den:
            text = f"{text}/({'*'.join(self(a) for a in den)})"
        if coeff is None or coeff == 1:
            return f"({text})"
        if coeff == -1:
            return f"(-{text})"
        return f"({self(coeff)}*{text})"

    def _pow(self, base: Any, exponent: Any) -> str:
        if type(base).__name__ == "Exp1":
            return f"numpy.exp({self(exponent)})"
        if exponent == se.Rational(1, 2):
            return f"numpy.sqrt({self(base)})"
        if exponent == se.Rational(-1, 2):
            return f"(1/numpy.sqrt({self(base)}))"
        if exponent == -1:
            return f"(1/{self(base)})"
        return f"({self(base)}**{self(exponent)})"


class _RenamingPrinter(NumPyPrinter):  # type: ignore[misc]  # sympy ships no types
    """sympy's numpy printer with some symbols renamed (the fallback of :class:`_Printer`)."""

    def __init__(self, names: dict[str, str]) -> None:
        super().__init__({"fully_qualified_modules": True, "inline": True})
        self.names = names

    def _print_Symbol(self, expr: sp.Symbol) -> str:
        return self.names.get(expr.name) or str(super()._print_Symbol(expr))


def source_of(fun: Callable[..., np.ndarray]) -> str:
    """The Python source a function of :func:`vectorize` was compiled from."""
    return str(fun.source)  # type: ignore[attr-defined]


def compile_source(source: str, name: str, shape: tuple[int, int]) -> Callable[..., np.ndarray]:
    """Compile the source made by :func:`vectorize` (also when read back from the derived-code cache)."""
    namespace: dict[str, object] = {"numpy": np, "functools": functools}  # sympy prints Max as functools.reduce
    with timing.phase("compilation"):
        code = compile(source, f"<robust_planner.dynamics.codegen {name} #{next(_counter)}>", "exec")
        exec(code, namespace)  # noqa: S102 - source generated from sympy above
    fun = namespace[name]
    fun.__doc__ = f"Generated from sympy; output shape {shape} + mesh shape."
    fun.source = source  # type: ignore[attr-defined]  # kept on the function, for debugging
    return fun  # type: ignore[return-value]  # a function exec() made from the source above
