"""The shipped example models against oracles that do not share their code: the XY gantry crane's closed-form
accelerations against the Euler-Lagrange equations of its Lagrangian (derived here, symbolically, and solved
numerically), its two pendulum modes against their closed form."""
import importlib.util
from pathlib import Path

import numpy as np
import pytest
import sympy as sp

from robust_planner.dynamics import modal

EXAMPLES = Path(__file__).resolve().parents[3] / "examples"


def _load(name):
    spec = importlib.util.spec_from_file_location(f"example_{name}", EXAMPLES / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.MODEL


@pytest.fixture(scope="module")
def xy():
    return _load("xy_crane")


@pytest.fixture(scope="module")
def lagrangian_accelerations(xy):
    """``qdd(q, qd, F, p)`` from ``T - V`` written from the geometry alone (the load's position), by sympy's
    Euler-Lagrange equations and a numerical linear solve."""
    t = sp.Symbol("t")
    Mx, My, m, L, g = xy.params
    Fx, Fy = xy.inputs
    q = [sp.Function(n)(t) for n in ("x", "y", "a", "b")]
    x, y, a, b = q
    load = sp.Matrix([x + L * sp.sin(a) * sp.cos(b), y + L * sp.sin(b), -L * sp.cos(a) * sp.cos(b)])
    vel = load.diff(t)
    T = (Mx * x.diff(t) ** 2 + My * y.diff(t) ** 2 + m * (vel.T * vel)[0]) / 2
    V = m * g * load[2]
    Lag = T - V
    forces = [Fx, Fy, 0, 0]
    eqs = [sp.diff(Lag.diff(qi.diff(t)), t) - Lag.diff(qi) - Qi for qi, Qi in zip(q, forces)]
    qd = [qi.diff(t) for qi in q]
    qdd = [qi.diff(t, 2) for qi in q]
    sq, sqd, sqdd = sp.symbols("q0:4"), sp.symbols("qd0:4"), sp.symbols("qdd0:4")
    subs = {**dict(zip(qdd, sqdd)), **dict(zip(qd, sqd)), **dict(zip(q, sq))}
    eqs = [e.subs(subs) for e in eqs]  # second derivatives first, then velocities, then positions
    A = sp.Matrix(eqs).jacobian(sqdd)
    rhs = -sp.Matrix(eqs).subs({s: 0 for s in sqdd})
    fA = sp.lambdify((sq, sqd, xy.inputs, xy.params), A, "numpy")
    fb = sp.lambdify((sq, sqd, xy.inputs, xy.params), rhs, "numpy")

    def accel(qv, qdv, u, p):
        return np.linalg.solve(np.asarray(fA(qv, qdv, u, p), float), np.asarray(fb(qv, qdv, u, p), float).ravel())

    return accel


@pytest.mark.slow
def test_xy_crane_accelerations_are_the_lagrangians(xy, lagrangian_accelerations):
    f = sp.lambdify((xy.states, xy.inputs, xy.params), xy.f, "numpy")
    rng = np.random.default_rng(7)
    for _ in range(20):
        qv = np.concatenate([rng.uniform(-1, 1, 2), rng.uniform(-0.7, 0.7, 2)])
        qdv = rng.uniform(-1.5, 1.5, 4)
        u = rng.uniform(-3, 3, 2)
        p = np.array([rng.uniform(0.5, 2), rng.uniform(1, 3), rng.uniform(0.1, 1), rng.uniform(0.5, 1.5), 9.81])
        got = np.asarray(f(np.concatenate([qv, qdv]), u, p), float).ravel()
        np.testing.assert_allclose(got[:4], qdv, rtol=0, atol=0)
        np.testing.assert_allclose(got[4:], lagrangian_accelerations(qv, qdv, u, p), rtol=1e-10, atol=1e-10)


def test_xy_crane_declares_two_driven_carts(xy):
    assert xy.effort_inputs == ("Fx", "Fy")
    assert [j.name for j in xy.actuated_joints] == ["cart_x", "cart_y"]
    assert [xy.effort_of(j) for j in xy.actuated_joints] == [0, 1]
    np.testing.assert_array_equal(xy.joint_efforts(np.array([[1.5, -2.0]])), [[1.5, -2.0, 0.0, 0.0]])


@pytest.mark.parametrize("L", [0.8, 1.0, 1.2])
@pytest.mark.slow
def test_xy_crane_has_one_pendulum_mode_per_direction(xy, L):
    params = {**xy.parameter_values(), "L": L}
    got = sorted(mo.omega for mo in modal.modes(xy, xy.rest_state([0, 0, 0, 0]), params, "torque"))
    m, g = params["m"], params["g"]
    want = sorted(np.sqrt(g * (M + m) / (M * L)) for M in (params["Mx"], params["My"]))
    np.testing.assert_allclose(got, want, rtol=1e-9)
