"""The banded collocation solver against scipy's solve_bvp (the same method: the same mesh and solution to
rounding) and against closed forms."""
import numpy as np
import pytest
from scipy.integrate import solve_bvp

from robust_planner.methods import abd, bvp


def _bratu(lam: float = 1.0):
    """y'' + lam e^y = 0, y(0) = y(1) = 0: (fun, jac) on y = [y, y'] (scipy's own example)."""
    def fun(y):
        return np.vstack([y[1], -lam * np.exp(y[0])])

    def jac(y):
        out = np.zeros((2, 2, y.shape[1]))
        out[0, 1] = 1.0
        out[1, 0] = -lam * np.exp(y[0])
        return out
    return fun, jac


def _oscillator(w: float = 3.0):
    """y'' = -w^2 y, y(0) = 1, y'(1) = 0: closed form cos(w x) + tan(w) sin(w x)."""
    def fun(y):
        return np.vstack([y[1], -w ** 2 * y[0]])

    def jac(y):
        out = np.zeros((2, 2, y.shape[1]))
        out[0, 1] = 1.0
        out[1, 0] = -w ** 2
        return out
    return fun, jac


def _bc(index_a: int, value_a: float, index_b: int, value_b: float):
    def bc(ya, yb):
        return np.array([ya[index_a] - value_a, yb[index_b] - value_b])

    def bc_jac(ya, yb):
        a, b = np.zeros((2, 2)), np.zeros((2, 2))
        a[0, index_a] = b[1, index_b] = 1.0
        return a, b
    return bc, bc_jac


CASES = [
    ("bratu", _bratu(), _bc(0, 0.0, 0, 0.0), 1e-6),
    ("bratu, loose", _bratu(3.0), _bc(0, 0.0, 0, 0.0), 1e-3),
    ("oscillator", _oscillator(), _bc(0, 1.0, 1, 0.0), 1e-8),
]


@pytest.fixture(params=["blockwise", "band"])
def linear_algebra(request, monkeypatch):
    """The Newton matrix factored block by block (methods.abd, compiled) or as a band (dgbtrf)."""
    if request.param == "band":
        monkeypatch.setattr(abd, "_lib", [None])
    else:
        assert abd.available(), "gcc is on this machine: the blockwise LU must build"
    return request.param


@pytest.mark.parametrize("label, funcs, bcs, tol", CASES, ids=[c[0] for c in CASES])
def test_the_banded_solver_takes_solve_bvps_steps(label, funcs, bcs, tol, linear_algebra):
    fun, jac = funcs
    bc, bc_jac = bcs
    x = np.linspace(0.0, 1.0, 5)
    y = np.zeros((2, x.size))
    ours = bvp.solve(bvp.BVPFunctions(fun, jac, bc, bc_jac, n_a=1), x, y, tol=tol, max_nodes=10000, bc_tol=tol)
    ref = solve_bvp(lambda _x, yy: fun(yy), lambda ya, yb: bc(ya, yb), x, y, fun_jac=lambda _x, yy: jac(yy),
                    bc_jac=bc_jac, tol=tol, max_nodes=10000, bc_tol=tol)
    assert ours.success and ref.success, (ours.message, ref.message)
    assert ours.niter == ref.niter
    np.testing.assert_array_equal(ours.x, ref.x)
    np.testing.assert_allclose(ours.y, ref.y, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(ours.rms_residuals, ref.rms_residuals, rtol=1e-6, atol=1e-14)


def test_the_oscillator_meets_its_closed_form(linear_algebra):
    w = 3.0
    fun, jac = _oscillator(w)
    bc, bc_jac = _bc(0, 1.0, 1, 0.0)
    x = np.linspace(0.0, 1.0, 11)
    res = bvp.solve(bvp.BVPFunctions(fun, jac, bc, bc_jac, n_a=1), x, np.zeros((2, 11)), tol=1e-8,
                    max_nodes=10000, bc_tol=1e-8)
    xs = np.linspace(0.0, 1.0, 101)
    exact = np.cos(w * xs) + np.tan(w) * np.sin(w * xs)
    np.testing.assert_allclose(res.sol(xs)[0], exact, rtol=0, atol=1e-7)


@pytest.mark.parametrize("n_a, bc_a_row, match", [
    (1, 1, "separated boundary conditions expected"),
    (3, 0, "0 <= n_a <= 2 expected"),
])
def test_conditions_not_separated_as_declared_are_refused(n_a, bc_a_row, match):
    fun, jac = _bratu()

    def bc_jac(ya, yb):
        a, b = np.zeros((2, 2)), np.zeros((2, 2))
        a[bc_a_row, 0] = b[1, 0] = 1.0
        return a, b
    with pytest.raises(ValueError, match=match):
        bvp.solve(bvp.BVPFunctions(fun, jac, lambda ya, yb: np.array([ya[0], yb[0]]), bc_jac, n_a=n_a),
                  np.linspace(0, 1, 5), np.zeros((2, 5)), tol=1e-6, max_nodes=100, bc_tol=1e-6)


def test_too_many_nodes_is_status_1_as_in_solve_bvp():
    fun, jac = _bratu()
    bc, bc_jac = _bc(0, 0.0, 0, 0.0)
    res = bvp.solve(bvp.BVPFunctions(fun, jac, bc, bc_jac, n_a=1), np.linspace(0, 1, 5), np.zeros((2, 5)),
                    tol=1e-12, max_nodes=20, bc_tol=1e-12)
    assert res.status == 1 and not res.success
    assert res.message == "The maximum number of mesh nodes is exceeded."


def test_a_guess_that_solves_the_system_takes_no_newton_step(monkeypatch):
    """A converged solution as the guess (a warm start from the same request): returned as it is, unfactored."""
    from robust_planner.methods import bvp as bvp_module

    fun, jac = _oscillator()
    bc, bc_jac = _bc(0, 1.0, 1, 0.0)
    fns = bvp_module.BVPFunctions(fun, jac, bc, bc_jac, n_a=1)
    first = bvp_module.solve(fns, np.linspace(0.0, 1.0, 11), np.zeros((2, 11)), tol=1e-6, max_nodes=1000, bc_tol=1e-6)
    assert first.success
    factored = []
    real = bvp_module._factor
    monkeypatch.setattr(bvp_module, "_factor", lambda *a: factored.append(1) or real(*a))
    again = bvp_module.solve(fns, first.x, first.y, tol=1e-6, max_nodes=1000, bc_tol=1e-6)
    assert again.success and factored == []
    np.testing.assert_array_equal(again.y, first.y)
