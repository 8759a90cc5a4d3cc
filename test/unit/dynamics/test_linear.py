"""The linearised problem: Gramian against its closed form, linearisation against finite differences."""
import numpy as np
import pytest

from robust_planner.dynamics.linear import Linearization, gramian, linearize
from robust_planner.models import get_model
from robust_planner.dynamics.pmp import derive


@pytest.mark.parametrize("T", [0.5, 1.0, 3.0])
def test_gramian_of_the_double_integrator_is_the_closed_form(T):
    """dx/dt = [[0, 1], [0, 0]] x + [0, 1] u: W(T) = [[T^3/3, T^2/2], [T^2/2, T]]."""
    lin = Linearization(np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [1.0]]), np.zeros(2))
    np.testing.assert_allclose(gramian(lin, T), [[T**3 / 3, T**2 / 2], [T**2 / 2, T]], rtol=1e-12, atol=1e-14)


def test_gramian_of_an_oscillator_matches_quadrature():
    w = 2.0
    M = np.array([[0.0, 1.0], [-w**2, 0.0]])
    G = np.array([[0.0], [1.0]])
    T = 1.7
    from scipy.integrate import quad_vec
    from scipy.linalg import expm

    W, _ = quad_vec(lambda t: expm(M * t) @ G @ G.T @ expm(M.T * t), 0.0, T, epsabs=1e-13, epsrel=1e-12)
    np.testing.assert_allclose(gramian(Linearization(M, G, np.zeros(2)), T), W, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("robust", [(), ("k",)])
def test_linearisation_matches_finite_differences(robust):
    model = get_model("flexible_joint")
    system = derive(model, robust, False)
    p = np.array([1.0, 1.0, 1.0])
    z = system.aug.initial([0.1, 0.05, 0.0, 0.0])
    lin = linearize(system, z, p)
    u0 = np.zeros(1)
    h = 1e-6
    fd = np.column_stack([(system.F(z + h * e, u0, p) - system.F(z - h * e, u0, p)) / (2 * h) for e in np.eye(z.size)])
    np.testing.assert_allclose(lin.M, fd, rtol=1e-6, atol=1e-8)
    np.testing.assert_allclose(lin.M @ z + lin.d, system.F(z, u0, p), rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize("T", [0.5, 1.0, 2.0])
def test_min_peak_effort_of_the_double_integrator_is_bang_bang(T):
    """Rest to rest over a distance 1 in T: the least peak is the bang-bang 4 / T^2 (piecewise-linear
    input on 400 intervals: within 1 %)."""
    from robust_planner.dynamics.linear import min_peak_effort

    lin = Linearization(np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [1.0]]), np.zeros(2))
    g = min_peak_effort(lin, np.array([1.0, 0.0]), np.zeros(2), np.array([True, True]), T, 0, intervals=400)
    assert 4 / T**2 <= g <= 4 / T**2 * 1.01


def test_min_peak_effort_without_reachable_conditions():
    from robust_planner.dynamics.linear import min_peak_effort

    lin = Linearization(np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [0.0]]), np.zeros(2))
    assert min_peak_effort(lin, np.array([1.0, 0.0]), np.zeros(2), np.array([True, True]), 1.0, 0) == np.inf
    assert min_peak_effort(lin, np.array([1.0, 0.0]), np.zeros(2), np.array([False, False]), 1.0, 0) == 0.0
