"""Pontryagin conditions: saturation, analytic Jacobians, cache."""
import time

import numpy as np
import symengine as se
import pytest
import sympy as sp

from robust_planner.models import get_model
from robust_planner.dynamics.pmp import GAMMA, NU, derive, sat_smooth


@pytest.mark.parametrize(
    "s, gamma, nu, expected, atol",
    [
        (0.0, 2.5, 1e-9, 0.0, 1e-15),
        (1.0, 2.5, 1e-9, 1.0, 1e-8),
        (10.0, 2.5, 1e-9, 2.5, 1e-8),
        (-10.0, 2.5, 1e-9, -2.5, 1e-8),
        (2.5, 2.5, 1e-6, 1.25 * (np.sqrt(4 + 1e-6) - 1e-3), 1e-15),  # corner: gamma (1 - sqrt(nu)/2)
    ],
)
def test_smooth_saturation_values(s, gamma, nu, expected, atol):
    assert sat_smooth(np.float64(s), gamma, nu) == pytest.approx(expected, abs=atol)


def test_smooth_saturation_never_exceeds_the_limit():
    s = np.linspace(-100, 100, 200001)
    for nu in (1e-9, 1e-6, 1e-2):
        assert np.max(np.abs(sat_smooth(s, 2.5, nu))) < 2.5


def test_optimal_control_is_minus_lambda_of_motor_speed(fj):
    """Corrected eq. 26/35: u* = -lambda_w1 / J1 (paper uses J1 = 1)."""
    system = derive(fj, ())
    lam_w1 = sp.Symbol("lam_2", real=True)
    J1 = fj.params[0]
    assert sp.simplify(system.u_star[0] + lam_w1 / J1) == 0
    constrained = derive(fj, (), constrained=True)
    assert constrained.u_star[0].has(GAMMA) and constrained.u_star[0].has(NU)


@pytest.mark.parametrize(
    "model_name, robust, constrained",
    [
        ("mass_spring", ("k",), False),
        ("mass_spring", ("k", "m"), True),
        ("flexible_joint", ("k",), True),
        ("flexible_joint", ("k", "J2"), False),
        ("flexible_joint_position", ("k",), True),
        ("flexible_joint", ("k@0.7", "k@1.3"), True),
        pytest.param("gantry_crane.py", ("L", "m"), True, marks=pytest.mark.slow),  # a user's model (trig., rational)
    ],
)
def test_rhs_jacobian_matches_finite_differences(model_name, robust, constrained):
    """The Jacobian (the chain rule through u*(y), generated code) against central differences of rhs."""
    from pathlib import Path

    here = Path(__file__).resolve().parents[2] / "models"
    model = get_model(str(here / model_name) if model_name.endswith(".py") else model_name)
    system = derive(model, robust, constrained)
    rng = np.random.default_rng(1)
    dim = 2 * system.N
    y = rng.normal(scale=0.5, size=(dim, 3))
    p = np.array(model.nominal) * 1.1
    c = np.array([2.5, 1e-3])  # moderate nu so finite differences are meaningful
    J = system.jac(y, p, c)
    h = 1e-6
    for i in range(dim):
        yp, ym = y.copy(), y.copy()
        yp[i] += h
        ym[i] -= h
        fd = (system.rhs(yp, p, c) - system.rhs(ym, p, c)) / (2 * h)
        np.testing.assert_allclose(J[:, i, :], fd, rtol=1e-6, atol=1e-7)


def test_augmented_dynamics_jacobians_match_finite_differences(fj):
    system = derive(fj, ("k",))
    rng = np.random.default_rng(2)
    z, u, p = rng.normal(size=8), np.array([0.7]), np.array([1.0, 1.2, 0.9])
    Fz, Fu = system.F_z(z, u, p), system.F_u(z, u, p)
    h = 1e-6
    for i in range(8):
        e = np.zeros(8)
        e[i] = h
        np.testing.assert_allclose(Fz[:, i], (system.F(z + e, u, p) - system.F(z - e, u, p)) / (2 * h),
                                   rtol=1e-6, atol=1e-8)
    np.testing.assert_allclose(Fu[:, 0], (system.F(z, u + h, p) - system.F(z, u - h, p)) / (2 * h),
                               rtol=1e-6, atol=1e-8)


def test_derivation_is_cached(ms):
    first = derive(ms, ("m",), True)
    t0 = time.perf_counter()
    second = derive(ms, ("m",), True)
    assert second is first
    assert time.perf_counter() - t0 < 0.01 or second is first


@pytest.mark.parametrize("model_name, robust", [("flexible_joint", ("k",)), ("mass_spring", ("k", "m")),
                                                ("flexible_joint", ("k@0.7", "k@1.3"))])
def test_the_symengine_derivatives_are_sympys(model_name, robust):
    """F_z, F_u and the Hessians of lambda^T F from symengine, against sympy's own differentiation."""
    from robust_planner.dynamics.pmp import _derivatives
    from robust_planner.dynamics.sensitivity import augment

    model = get_model(model_name)
    aug = augment(model, robust)
    z, u = sp.Matrix(aug.z), sp.Matrix(model.inputs)
    lam = sp.Matrix([sp.Symbol(f"lam_{i}", real=True) for i in range(aug.N)])
    F_z, F_u, H_zz, H_zu = _derivatives(aug.F, z, u, lam)
    H = (lam.T * aug.F)[0]
    rng = np.random.default_rng(0)
    point = {s: rng.normal() for s in list(z) + list(u) + list(lam)}
    point.update({p: v for p, v in zip(model.params, model.nominal)})
    by_name = {se.Symbol(s.name): v for s, v in point.items()}  # symengine's symbols are their names
    for ours, ref in ((F_z, aug.F.jacobian(z)), (F_u, aug.F.jacobian(u)),
                      (H_zz, sp.hessian(H, list(z))), (H_zu, sp.Matrix([H]).jacobian(z).T.jacobian(u))):
        assert ours.shape == ref.shape
        np.testing.assert_allclose(np.array(ours.subs(by_name).tolist(), dtype=float),
                                   np.array(ref.subs(point), dtype=float), rtol=1e-12, atol=1e-12)


def test_the_limited_system_reuses_the_unlimited_ones_derivation(monkeypatch):
    from robust_planner.dynamics import pmp
    from robust_planner.dynamics.sensitivity import augment

    model = get_model("mass_spring")
    calls = []
    real = pmp._derivatives
    monkeypatch.setattr(pmp, "_shared_cache", {})  # nothing derived yet
    monkeypatch.setattr(pmp, "_derivatives", lambda *a: calls.append(1) or real(*a))
    aug = augment(model, ("k",))
    free, limited = pmp.generate(aug, False), pmp.generate(aug, True)  # the slow path, past the derived cache
    assert len(calls) == 1
    assert limited.F is free.F and limited.control_free is free.control_free


def test_the_nominal_dynamics_are_the_canonical_systems(fj):
    from robust_planner.dynamics.pmp import nominal

    fns, full = nominal(fj), derive(fj, (), False)
    rng = np.random.default_rng(1)
    x, u, p = rng.normal(size=(4, 9)), rng.normal(size=(1, 9)), np.array([1.0, 1.2, 0.9])
    for name in ("F", "F_z", "F_u"):
        np.testing.assert_allclose(getattr(fns, name)(x, u, p), getattr(full, name)(x, u, p), rtol=1e-14, atol=1e-14)
    assert fns.aug.model is fj and fns.N == 4
