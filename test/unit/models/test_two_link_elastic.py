"""The two-link elastic-joint arm (test/models/two_link_elastic.py), the textbook flexible robot whose inertia
depends on the configuration: its equations against a Lagrangian derived here from positions and energies,
plans judged by a simulator of those equations (scipy, nothing of the project's integrators), the rest state
under gravity, and first-order robust plans to a stiffness and to the payload: end state and, by finite
differences, end-state sensitivity."""
import math
from pathlib import Path

import numpy as np
import pytest
import sympy as sp
from scipy.integrate import solve_ivp

from robust_planner.files.config import from_parameters
from robust_planner.models import get_model

FILE = Path(__file__).resolve().parents[2] / "models" / "two_link_elastic.py"
NAMES = ["motor1", "motor2", "link1", "link2"]


@pytest.fixture(scope="module")
def model():
    return get_model(str(FILE))


@pytest.fixture(scope="module")
def lagrange():
    """``(qdd(x, tau, p), gravity's torques G(th, p))`` from L = T - V: the links' centres and the tip in
    Cartesian coordinates, each link's rotational inertia m l^2 / 12 about its centre, the rotors, the springs,
    gravity along -y (the arm hanging at zero angles); Euler-Lagrange for the four angles, solved for the accelerations."""
    t = sp.symbols("t")
    q1, q2, a1, a2 = (sp.Function(n)(t) for n in ("q1", "q2", "a1", "a2"))
    B1, B2, k1, k2, m1, m2, l1, l2, mp, g, u1, u2 = sp.symbols("B1 B2 k1 k2 m1 m2 l1 l2 mp g u1 u2")
    c1 = sp.Matrix([l1 / 2 * sp.sin(a1), -l1 / 2 * sp.cos(a1)])  # x right, y up; hanging down at a = 0
    e1 = sp.Matrix([l1 * sp.sin(a1), -l1 * sp.cos(a1)])
    c2 = e1 + sp.Matrix([l2 / 2 * sp.sin(a1 + a2), -l2 / 2 * sp.cos(a1 + a2)])
    tip = e1 + sp.Matrix([l2 * sp.sin(a1 + a2), -l2 * sp.cos(a1 + a2)])

    def kin(m, r):
        v = r.diff(t)
        return m * (v.T * v)[0] / 2

    T = (kin(m1, c1) + m1 * l1**2 / 24 * a1.diff(t) ** 2 + kin(m2, c2) + m2 * l2**2 / 24 * (a1 + a2).diff(t) ** 2
         + kin(mp, tip) + B1 * q1.diff(t) ** 2 / 2 + B2 * q2.diff(t) ** 2 / 2)
    Vg = g * (m1 * c1[1] + m2 * c2[1] + mp * tip[1])
    V = k1 * (q1 - a1) ** 2 / 2 + k2 * (q2 - a2) ** 2 / 2 + Vg
    L = T - V
    coords = [q1, q2, a1, a2]
    forces = [u1, u2, 0, 0]
    eqs = [sp.diff(L.diff(c.diff(t)), t) - L.diff(c) - f for c, f in zip(coords, forces)]
    acc = [c.diff(t, 2) for c in coords]
    A, b = sp.linear_eq_to_matrix(eqs, acc)  # the equations are linear in the accelerations: A qdd = b
    X = sp.symbols("x0:8")
    subs = {**{c.diff(t): X[4 + i] for i, c in enumerate(coords)}, **{c: X[i] for i, c in enumerate(coords)}}
    params = (B1, B2, k1, k2, m1, m2, l1, l2, mp, g)
    A_of, b_of = (sp.lambdify((X, (u1, u2), params), m.subs(subs), "numpy") for m in (A, b))

    def qdd(x, u, p):
        return np.linalg.solve(np.array(A_of(x, u, p), dtype=float), np.array(b_of(x, u, p), dtype=float).ravel())

    ang = sp.symbols("th1 th2")
    grad = [Vg.diff(a).subs({a1: ang[0], a2: ang[1]}) for a in (a1, a2)]
    G = sp.lambdify((ang, params), grad, "numpy")
    return qdd, G


def _p(model, **over):
    return {**dict(zip(model.param_names, model.nominal)), **over}


def test_the_equations_are_the_lagrangians(model, lagrange):
    qdd, _ = lagrange
    rng = np.random.default_rng(3)
    for _ in range(20):
        x, u = rng.normal(size=8), rng.normal(size=2)
        p = _p(model, g=float(rng.uniform(0, 9.81)), mp=float(rng.uniform(0, 1)))
        mine = np.array(model.f_numeric(x, u, p) if hasattr(model, "f_numeric") else
                        sp.lambdify((model.states, model.inputs, model.params), list(model.f))(x, u, list(p.values())),
                        dtype=float)
        theirs = np.array(qdd(x, u, tuple(p[n] for n in model.param_names)), dtype=float)
        np.testing.assert_allclose(mine[:4], x[4:], rtol=0, atol=0)
        np.testing.assert_allclose(mine[4:], theirs, rtol=1e-10, atol=1e-10)


def _config(model, goal, start=(0.0, 0.0, 0.0, 0.0), **extra):
    return from_parameters({"model": str(FILE), "joint_names": NAMES, "start_positions": list(start),
                            "goal_positions": list(goal), "duration": 2.5, **extra}, "test")


def _simulate(lagrange, plan, p):
    """The plan's input through the test's own equations (DOP853): the state at tf."""
    qdd, _ = lagrange
    prof = plan.profile()
    pv = tuple(p[n] for n in plan.model.param_names)
    out = solve_ivp(lambda t, x: np.concatenate([x[4:], qdd(x, prof.u(t), pv)]), (0.0, plan.duration),
                    plan.start, method="DOP853", rtol=1e-11, atol=1e-13)
    return out.y[:, -1]


def test_a_nominal_plan_ends_at_rest_in_an_independent_simulation(model, lagrange):
    plan = _config(model, (0.5, 0.3, 0.5, 0.3)).plan(warm_start=False)
    assert plan.success, plan.message
    end = _simulate(lagrange, plan, _p(model))
    np.testing.assert_allclose(end, [0.5, 0.3, 0.5, 0.3, 0, 0, 0, 0], atol=1e-4)


def test_under_gravity_the_rest_state_has_a_deflected_spring_and_a_holding_torque(model, lagrange):
    """Vertical plane: at rest the springs carry gravity, k (q - th) = G(th), and the motors hold tau = G(th)."""
    _, G = lagrange
    p = _p(model, g=9.81)
    pv = tuple(p[n] for n in model.param_names)

    def rest(th):
        hold = np.array(G(th, pv), dtype=float)
        return [th[0] + hold[0] / p["k1"], th[1] + hold[1] / p["k2"], th[0], th[1]], hold

    start, _ = rest((0.0, 0.0))
    goal, hold = rest((0.5, 0.3))
    assert abs(goal[0] - 0.5) > 1e-3  # the spring is deflected at the goal, not assumed straight
    cfg = _config(model, goal, start, model_parameters={"g": 9.81})
    plan = cfg.plan(warm_start=False)
    assert plan.success, plan.message
    end = _simulate(lagrange, plan, p)
    np.testing.assert_allclose(end, goal + [0.0] * 4, atol=1e-4)
    from robust_planner.dynamics.profile import sample

    s = sample(plan.profile(), 0.004, NAMES, exact_end=True)
    np.testing.assert_allclose(s.joint_efforts[-1, :2], hold, rtol=1e-8)  # the last point holds it there


def _oracle_rest(lagrange, p, q):
    """The links' rest angles under gravity with the motors at ``q``: k (q - th) = G(th), solved here (fsolve on
    the test's own Lagrangian gravity torques), and the motors' holding torques tau = k (q - th)."""
    from scipy.optimize import fsolve

    _, G = lagrange
    pv = tuple(p[n] for n in NAMES_P)
    k = np.array([p["k1"], p["k2"]])
    th = fsolve(lambda a: k * (np.asarray(q) - a) - np.array(G(a, pv), dtype=float), np.asarray(q, float), xtol=1e-12)
    return np.concatenate([q, th, np.zeros(4)]), k * (np.asarray(q) - th)


NAMES_P = ("B1", "B2", "k1", "k2", "m1", "m2", "l1", "l2", "mp", "g")


@pytest.mark.parametrize("q, g, mp", [((0.5, 0.3), 9.81, 0.5), ((-1.0, 2.0), 9.81, 1.0), ((0.2, -0.4), 0.0, 0.5)])
def test_a_goal_given_for_the_motors_rests_where_the_model_does(model, lagrange, q, g, mp):
    """goal_positions with one entry per motor: the links where the arm rests, the springs deflected by gravity
    (the test's own Lagrangian decides), and the holding torque that of the springs."""
    from robust_planner.dynamics.rest import holding_input, rest_goal

    cfg = _config(model, q, start=(0.0, 0.0), model_parameters={"g": g, "mp": mp})
    p = _p(model, g=g, mp=mp)
    want, hold = _oracle_rest(lagrange, p, q)
    np.testing.assert_allclose(cfg.goal_state, want, rtol=0, atol=1e-10)
    np.testing.assert_allclose(holding_input(model, cfg.goal_state, cfg.parameters)[0], hold, rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(rest_goal(model, list(q), cfg.parameters), want, rtol=0, atol=1e-10)  # a recording's
    if g:
        assert abs(cfg.goal_state[2] - q[0]) > 1e-3  # deflected, not assumed straight


@pytest.mark.parametrize("goal, match", [
    ((0.5, 0.3, 0.5), r"goal_positions must have 1 or 2 or 4 entries \(one for all, one per actuated joint"),
    ((0.5,), "not a rest state"),  # one for all: every joint at 0.5, which gravity does not hold
])
def test_goal_counts_that_name_no_rest_state_are_refused(model, goal, match):
    from robust_planner.errors import ConfigError

    with pytest.raises(ConfigError, match=match):
        _config(model, goal, start=(0.0, 0.0), model_parameters={"g": 9.81})


def test_a_vertical_plan_from_motor_positions_ends_at_rest_on_its_holding_torque(model, lagrange):
    """start and goal given for the motors only, under gravity: the plan ends where the test's own simulator and
    rest solve say, and the last sampled point carries the holding torque."""
    from robust_planner.dynamics.profile import sample

    cfg = _config(model, (0.5, 0.3), start=(0.0, 0.0), model_parameters={"g": 9.81})
    plan = cfg.plan(warm_start=False)
    assert plan.success, plan.message
    p = _p(model, g=9.81)
    want, hold = _oracle_rest(lagrange, p, (0.5, 0.3))
    np.testing.assert_allclose(_simulate(lagrange, plan, p), want, atol=1e-4)
    s = sample(plan.profile(), 0.004, NAMES, exact_end=True)
    np.testing.assert_allclose(s.joint_efforts[-1, :2], hold, rtol=1e-6)


def _inertia(th2, p):
    """The links' inertia matrix M(th) at the elbow angle ``th2``, from the test's own kinetic energy: the
    links' centres and the tip, each link's rotational inertia m l^2 / 12 (as in :func:`lagrange`)."""
    m1, m2, l1, l2, mp = (p[n] for n in ("m1", "m2", "l1", "l2", "mp"))
    a = m1 * l1**2 / 3 + m2 * (l1**2 + l2**2 / 3) + mp * (l1**2 + l2**2)
    b, d = m2 * l1 * l2 / 2 + mp * l1 * l2, m2 * l2**2 / 3 + mp * l2**2
    c = math.cos(th2)
    return np.array([[a + 2 * b * c, d + b * c], [d + b * c, d]])


@pytest.mark.parametrize("g, goal, dropped", [(0.0, (0.5, 0.3, 0.5, 0.3), 4), (9.81, (0.5, 0.3), 0)])
def test_the_end_condition_test_sees_the_momentum_at_the_goal(model, g, goal, dropped):
    """In a horizontal plane (g = 0) each motor's torque alone changes ``(M(th) v)_i + B_i w_i`` on the
    linearised plant, whatever ``k2``: the sensitivities ``(M(th_f) S_v)_i + B_i S_w_i`` at the goal (and their
    integrals) cannot be changed by the input. The rank test must find exactly those, with M from the test's own
    kinetic energy at the goal (not the start's: M(th) differs there). Under gravity nothing is dropped."""
    from robust_planner.methods.collocation import setup
    from robust_planner.methods.request import check

    cfg = _config(model, goal, start=(0.0,) * len(goal), robust_parameters="k2", model_parameters={"g": g})
    report = setup(check(cfg.request())).report
    assert len(report.dropped) == dropped
    if not dropped:
        return
    names = [f"d({s})/d(k2)" for s in ("q1", "q2", "th1", "th2", "w1", "w2", "v1", "v2")]
    velocity = [d for d in report.dropped if d.name.startswith("d(v")]
    span = np.array([[d.combination.get(nm, 0.0) for nm in names[4:]] for d in velocity])  # (2, [w1 w2 v1 v2])
    p = _p(model, g=g)
    M = _inertia(0.3, p)
    for i, B in enumerate((p["B1"], p["B2"])):
        m = np.concatenate([B * np.eye(2)[i], M[i]])
        coef = np.linalg.lstsq(span.T, m, rcond=None)[0]
        np.testing.assert_allclose(span.T @ coef, m, atol=1e-8 * np.abs(m).max())


# (robust, duration, goal, method): the stiffnesses by collocation; the payload, whose position-level
# sensitivity the linearised plant cannot change, by the direct method on the augmented system
ROBUST_TABLE = [
    ("k2", 2.5, (0.5, 0.3, 0.5, 0.3), "converged and validated"),
    ("k2", 2.0, (0.3, 0.3, 0.3, 0.3), "converged and validated"),
    ("k2", 6.0, (0.5, 0.3, 0.5, 0.3), "converged and validated"),
    ("k1", 4.0, (0.3, 0.3, 0.3, 0.3), "converged and validated"),
    pytest.param("mp", 2.5, (0.5, 0.3, 0.5, 0.3), "solved by the direct method", marks=pytest.mark.slow),
]


@pytest.mark.parametrize("robust, tf, goal, method", ROBUST_TABLE)
def test_first_order_robust_plans_of_the_arm(model, lagrange, robust, tf, goal, method):
    """Robust to a joint's stiffness and to the payload (which enters through M(th)^-1): the end state within
    1e-4 and the end-state sensitivity (central differences of the test's own simulator) below 1/100 of the
    nominal plan's; the plan says which method produced it."""
    def config(**extra):
        return from_parameters({"model": str(FILE), "joint_names": NAMES, "start_positions": [0.0] * 4,
                                "goal_positions": list(goal), "duration": tf, **extra}, "test")

    plan = config(robust_parameters=robust).plan(warm_start=False)
    assert plan.success, plan.message
    assert method in plan.message
    p = _p(model)
    np.testing.assert_allclose(_simulate(lagrange, plan, p), plan.goal, atol=1e-4)
    h = 1e-4 * p[robust]

    def sensitivity(pl):
        ends = [_simulate(lagrange, pl, {**p, robust: p[robust] + s * h}) for s in (-1, 1)]
        return float(np.abs((ends[1] - ends[0]) / (2 * h)).max())

    sens = sensitivity(plan)
    assert math.isfinite(sens)
    assert sens < sensitivity(config().plan(warm_start=False)) / 100
