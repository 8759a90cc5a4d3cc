"""The two-link arm with a flexible forearm (test/models/flexible_forearm.py), the zoo's third model: its
equations against a Lagrangian derived here from the beam's points (an assumed mode, integrated over the
beam), and nominal plans judged by a simulator of those equations (scipy, nothing of the project's
integrators), among them the long move whose linearised guess fails and which is continued along the move."""
from pathlib import Path

import numpy as np
import pytest
import sympy as sp
from scipy.integrate import solve_ivp

from robust_planner.files.config import from_parameters
from robust_planner.models import get_model

FILE = Path(__file__).resolve().parents[2] / "models" / "flexible_forearm.py"
NAMES = ["shoulder", "elbow", "tip"]


@pytest.fixture(scope="module")
def model():
    return get_model(str(FILE))


@pytest.fixture(scope="module")
def lagrange():
    """``qdd(x, tau, p)`` from L = T - V: the upper arm a uniform rod about the shoulder, the hubs, every point
    ``x`` of the forearm at ``e + x t + (x / l2)^2 d n`` (t along the clamp, n normal to it) with mass ``m2 / l2``
    per length, the payload at ``x = l2``; the strain energy ``EI / 2 int (d^2 w / dx^2)^2 dx``. Euler-Lagrange
    for ``(th1, th2, d)``, solved for the accelerations."""
    t, x = sp.symbols("t x")
    a1, a2, dd = (sp.Function(n)(t) for n in ("a1", "a2", "dd"))
    J1, J2, m1, l1, m2, l2, mp, EI, u1, u2 = sp.symbols("J1 J2 m1 l1 m2 l2 mp EI u1 u2", positive=True)
    ab = a1 + a2
    elbow = sp.Matrix([l1 * sp.cos(a1), l1 * sp.sin(a1)])
    tang, norm = sp.Matrix([sp.cos(ab), sp.sin(ab)]), sp.Matrix([-sp.sin(ab), sp.cos(ab)])
    phi = (x / l2) ** 2

    def point(s, shape):
        return elbow + s * tang + shape * dd * norm

    v_beam = point(x, phi).diff(t)
    beam = sp.integrate(sp.expand((v_beam.T * v_beam)[0]), (x, 0, l2)) * m2 / l2 / 2
    v_tip = point(l2, 1).diff(t)
    T = (m1 * l1**2 / 3 + J1) * a1.diff(t) ** 2 / 2 + J2 * ab.diff(t) ** 2 / 2 + beam + mp * (v_tip.T * v_tip)[0] / 2
    V = EI / 2 * sp.integrate(phi.diff(x, 2) ** 2, (x, 0, l2)) * dd**2
    L = T - V
    coords, forces = [a1, a2, dd], [u1, u2, 0]
    eqs = [sp.diff(L.diff(c.diff(t)), t) - L.diff(c) - f for c, f in zip(coords, forces)]
    A, b = sp.linear_eq_to_matrix(eqs, [c.diff(t, 2) for c in coords])
    X = sp.symbols("x0:6")
    subs = {**{c.diff(t): X[3 + i] for i, c in enumerate(coords)}, **{c: X[i] for i, c in enumerate(coords)}}
    params = (J1, J2, m1, l1, m2, l2, mp, EI)
    A_of, b_of = (sp.lambdify((X, (u1, u2), params), m.subs(subs), "numpy") for m in (A, b))

    def qdd(state, u, p):
        return np.linalg.solve(np.array(A_of(state, u, p), dtype=float),
                               np.array(b_of(state, u, p), dtype=float).ravel())

    return qdd


def _p(model, **over):
    return {**dict(zip(model.param_names, model.nominal)), **over}


def test_the_equations_are_the_lagrangians(model, lagrange):
    """20 random states and torques, and two parameter sets: the model file's accelerations are the
    Lagrangian's to 1e-10 (relative)."""
    import sympy as sp_

    f = sp_.lambdify((model.states, model.inputs, model.params), list(model.f[3:]), "numpy")
    rng = np.random.default_rng(7)
    for over in ({}, {"mp": 0.5, "EI": 1.0, "l2": 0.7}):
        p = _p(model, **over)
        pv = tuple(p[n] for n in model.param_names)
        for _ in range(20):
            x = rng.uniform(-1, 1, 6) * np.array([np.pi, np.pi, 0.05, 2, 2, 0.5])
            u = rng.uniform(-2, 2, 2)
            np.testing.assert_allclose(np.asarray(f(x, u, pv), dtype=float), lagrange(x, u, pv), rtol=1e-10,
                                       atol=1e-10)


def _simulate(lagrange, plan, p):
    """The plan's input through the test's own equations (DOP853): the state at tf."""
    prof = plan.profile()
    pv = tuple(p[n] for n in plan.model.param_names)
    out = solve_ivp(lambda t, x: np.concatenate([x[3:], lagrange(x, prof.u(t), pv)]), (0.0, plan.duration),
                    plan.start, method="DOP853", rtol=1e-11, atol=1e-13)
    return out.y[:, -1]


@pytest.mark.parametrize("goal, tf, continued", [
    ((0.1, 0.1, 0.0), 2.0, False),
    ((0.5, 0.0, 0.0), 2.0, False),
    ((0.5, 0.3, 0.0), 2.0, True),   # the linearised guess fails: the plan is continued along the move
    ((0.5, 0.3, 0.0), 4.0, True),
])
def test_nominal_plans_end_at_rest_in_an_independent_simulation(model, lagrange, goal, tf, continued):
    cfg = from_parameters({"model": str(FILE), "joint_names": NAMES, "start_positions": [0.0] * 3,
                           "goal_positions": list(goal), "duration": tf}, "test")
    plan = cfg.plan(warm_start=False)
    assert plan.success, plan.message
    assert ("continued along the move" in plan.message) is continued
    end = _simulate(lagrange, plan, _p(model))
    np.testing.assert_allclose(end, [*goal, 0.0, 0.0, 0.0], atol=1e-4)
