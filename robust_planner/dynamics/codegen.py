"""Turn sympy expressions into vectorised numpy functions.

``sympy.lambdify`` returns nested lists for matrices and mixes scalars with
arrays when an entry is constant. The planner needs dense arrays of a fixed
shape, evaluated on a whole mesh at once, so this module writes the function
source itself: common subexpressions are eliminated once, then each non-zero
entry is assigned into a pre-allocated array.
"""
from __future__ import annotations

import itertools
from typing import Callable, Sequence

import numpy as np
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
    expr : sympy.Matrix, shape (r, c)
        Entries may use any symbol of any group.
    name : str
        Name given to the generated function (shown in tracebacks).
    matrix : bool
        Keep the column axis even when ``c == 1`` (for Jacobians).
    defs : sequence of (sympy.Symbol, sympy.Expr)
        Intermediate quantities computed first, in order, from the arguments (and earlier ones): ``expr``
        may use their symbols (e.g. the optimal input ``u*(y)`` inside the dynamics), so they are
        neither substituted nor differentiated symbolically.

    Returns
    -------
    fun : callable
        ``fun(*args)`` returns an array of shape ``(r,) + M`` when ``c == 1``
        and not ``matrix``, else ``(r, c) + M``, where ``M = args[0].shape[1:]``.
    """
    expr = sp.Matrix(expr)
    rows, cols = expr.shape
    entries = [(i, j, expr[i, j]) for i in range(rows) for j in range(cols) if expr[i, j] != 0]
    printer = NumPyPrinter({"fully_qualified_modules": True, "inline": True})
    argnames = [f"_a{g}" for g in range(len(groups))]
    lines = [f"def {name}({', '.join(argnames)}):"]
    lines.append(f"    _shape = numpy.shape({argnames[0]})[1:]")
    for g, group in enumerate(groups):
        for i, sym in enumerate(group):
            lines.append(f"    {printer.doprint(sym)} = {argnames[g]}[{i}]")
    if defs:
        def_reps, def_reduced = sp.cse([e for _, e in defs], symbols=sp.numbered_symbols("_d"))
        for sym, sub in def_reps:
            lines.append(f"    {printer.doprint(sym)} = {printer.doprint(sub)}")
        for (sym, _), red in zip(defs, def_reduced):
            lines.append(f"    {printer.doprint(sym)} = {printer.doprint(red)}")
    replacements, reduced = sp.cse([e for _, _, e in entries], symbols=sp.numbered_symbols("_c"))
    for sym, sub in replacements:
        lines.append(f"    {printer.doprint(sym)} = {printer.doprint(sub)}")
    flat = cols == 1 and not matrix
    shape = f"({rows},)" if flat else f"({rows}, {cols})"
    lines.append(f"    _out = numpy.zeros({shape} + _shape)")
    for (i, j, _), red in zip(entries, reduced):
        index = f"{i}" if flat else f"{i}, {j}"
        lines.append(f"    _out[{index}] = {printer.doprint(red)}")
    lines.append("    return _out")
    return compile_source("\n".join(lines), name, expr.shape)


def source_of(fun: Callable[..., np.ndarray]) -> str:
    """The Python source a function of :func:`vectorize` was compiled from."""
    return str(fun.source)  # type: ignore[attr-defined]


def compile_source(source: str, name: str, shape: tuple[int, int]) -> Callable[..., np.ndarray]:
    """Compile the source made by :func:`vectorize` (also when read back from the derived-code cache)."""
    namespace: dict[str, object] = {"numpy": np}
    with timing.phase("compilation"):
        code = compile(source, f"<robust_planner.dynamics.codegen {name} #{next(_counter)}>", "exec")
        exec(code, namespace)  # noqa: S102 - source generated from sympy above
    fun = namespace[name]
    fun.__doc__ = f"Generated from sympy; output shape {shape} + mesh shape."
    fun.source = source  # type: ignore[attr-defined]  # kept on the function, for debugging
    return fun  # type: ignore[return-value]  # a function exec() made from the source above
