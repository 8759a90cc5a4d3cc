"""sympy -> numpy code generation; oracle: sympy's own evaluation at the same points."""
import numpy as np
import pytest
import sympy as sp

from robust_planner.dynamics.codegen import vectorize

x, y, a = sp.symbols("x y a", real=True)
EXPRS = [
    sp.Matrix([x * y + sp.sin(a * x), sp.sqrt(1 + x**2) * sp.exp(-y)]),
    sp.Matrix([[x, 0], [x * y, sp.cos(x) ** 3 + a]]),
    sp.Matrix([sp.Abs(x - y) + x**5 - 3 * y**2]),
    # what the printer of symengine's cse writes: rationals, negative and fractional powers, the constants
    sp.Matrix([sp.Rational(-3, 7) * x / (1 + y**2) ** 3 + sp.pi * (2 + x**2) ** sp.Rational(-1, 2),
               (3 + sp.sin(y) ** 2) ** sp.Rational(1, 3) - sp.E ** (x * a) / (a * (4 + x**2)),
               sp.atan2(y, 1 + x**2) + sp.tanh(x) * sp.sign(y) - 2.5 * sp.asin(x / 3) + sp.log(1 + y**2)]),
    # a node it does not print itself (through sympy's printer)
    sp.Matrix([sp.Max(x, y) * (x + y) + sp.Max(x, y) ** 2]),
]


@pytest.mark.parametrize("expr", EXPRS, ids=["vector", "matrix", "scalar", "printer", "fallback"])
def test_matches_sympy_at_many_points_at_once(expr):
    matrix = expr.shape[1] > 1
    fun = vectorize(([x, y], [a]), expr, "f", matrix=matrix)
    rng = np.random.default_rng(0)
    pts = rng.uniform(-2, 2, size=(2, 7))
    par = np.array([0.7])
    out = fun(pts, par)
    assert out.shape == ((expr.shape[0],) + ((expr.shape[1],) if matrix else ()) + (7,))
    for k in range(7):
        subs = {x: pts[0, k], y: pts[1, k], a: 0.7}
        want = np.array(expr.subs(subs).evalf(), dtype=float)
        got = out[..., k]
        np.testing.assert_allclose(got, want.reshape(got.shape), rtol=1e-12, atol=1e-14)


def test_single_point_and_source_kept():
    fun = vectorize(([x, y], [a]), EXPRS[0], "g")
    v = fun(np.array([0.3, -0.4]), np.array([2.0]))
    assert v.shape == (2,)
    np.testing.assert_allclose(v, [0.3 * -0.4 + np.sin(0.6), np.sqrt(1.09) * np.exp(0.4)], rtol=1e-13)
    assert "def g(" in fun.source


def test_intermediate_definitions_equal_the_substituted_expression():
    """``defs`` computes u = x y and w = u + a first; the result is the expression with both put in."""
    u, w = sp.symbols("u w", real=True)
    expr = sp.Matrix([u**2 + sp.sin(w), w * x])
    fun = vectorize(([x, y], [a]), expr, "h", defs=[(u, x * y), (w, u + a)])
    pts = np.random.default_rng(1).uniform(-2, 2, size=(2, 5))
    direct = vectorize(([x, y], [a]), expr.subs({w: u + a}).subs({u: x * y}), "h2")
    np.testing.assert_allclose(fun(pts, np.array([0.3])), direct(pts, np.array([0.3])), rtol=1e-14, atol=1e-15)
    assert "u = " in fun.source and "w = " in fun.source


def test_the_names_of_the_common_subexpressions_are_not_the_models():
    """symengine's cse names its subexpressions x0, x1, ...: a model with those symbols keeps its own."""
    x0, x1, x2 = sp.symbols("x0 x1 x2", real=True)
    expr = sp.Matrix([sp.sin(x0 + x1) ** 2 + sp.cos(x0 + x1) * x2, sp.exp(x1 + x2) + sp.exp(x1 + x2) ** 2])
    fun = vectorize(([x0, x1, x2],), expr, "h")
    v = np.array([0.3, -0.2, 0.9])
    np.testing.assert_allclose(fun(v), [np.sin(0.1) ** 2 + np.cos(0.1) * 0.9, np.exp(0.7) + np.exp(1.4)], rtol=1e-14)
    assert "_c0 = " in fun.source
